"""The intrinsics a camera service publishes (foxglove.CameraCalibration), for its output size.

- the simulator's own (``sim/camera/<name>/calibration``), scaled if the service resizes;
- a calibration file: OpenCV's YAML/JSON/XML (``camera_matrix``, ``distortion_coefficients``,
  ``image_width``, ``image_height``), as written by OpenCV's or ROS's calibration tools;
- else the ideal pinhole of the ``hfov_deg`` param (shared.messages.camera).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import msgspec
import numpy as np

from shared.messages import CameraCalibration, Time
from shared.messages.camera import pinhole_calibration


class CalibrationError(ValueError):
    """A calibration file that cannot be used."""


def scaled(cal: CameraCalibration, width: int, height: int) -> CameraCalibration:
    """The calibration for the same camera resized to width x height (K and P scale)."""
    if (cal.width, cal.height) == (width, height) or not cal.width or not cal.height:
        return cal
    sx, sy = width / cal.width, height / cal.height
    k = list(cal.K)
    p = list(cal.P)
    # fx, cx scale with x; fy, cy with y (pixel centres: c' = (c + 0.5) s - 0.5)
    k[0], k[2] = k[0] * sx, (k[2] + 0.5) * sx - 0.5
    k[4], k[5] = k[4] * sy, (k[5] + 0.5) * sy - 0.5
    p[0], p[2], p[3] = p[0] * sx, (p[2] + 0.5) * sx - 0.5, p[3] * sx
    p[5], p[6], p[7] = p[5] * sy, (p[6] + 0.5) * sy - 0.5, p[7] * sy
    return msgspec.structs.replace(cal, width=width, height=height, K=k, P=p)


def load_file(path: str, frame_id: str) -> CameraCalibration:
    """An OpenCV calibration file as a CameraCalibration (raises CalibrationError)."""
    if not Path(path).is_file():
        raise CalibrationError(f"calibration file {path}: no such file")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise CalibrationError(
                f"calibration file {path}: OpenCV cannot read it (YAML, JSON or XML)"
            )
        k = fs.getNode("camera_matrix").mat()
        d = fs.getNode("distortion_coefficients").mat()
        width = int(fs.getNode("image_width").real() or 0)
        height = int(fs.getNode("image_height").real() or 0)
    except cv2.error as exc:
        raise CalibrationError(f"calibration file {path}: {exc}") from None
    finally:
        fs.release()
    if k is None or k.shape != (3, 3) or not np.all(np.isfinite(k)) or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise CalibrationError(
            f"calibration file {path}: camera_matrix must be a 3x3 matrix with fx, fy > 0"
        )
    if width <= 0 or height <= 0:
        raise CalibrationError(f"calibration file {path}: image_width and image_height must be > 0")
    dist = [] if d is None else [float(v) for v in d.ravel()]
    if not all(np.isfinite(dist)):
        raise CalibrationError(f"calibration file {path}: distortion_coefficients must be finite")
    kk = [float(v) for v in k.ravel()]
    return CameraCalibration(
        timestamp=Time.from_ns(0),
        frame_id=frame_id,
        width=width,
        height=height,
        distortion_model="rational_polynomial" if len(dist) > 5 else "plumb_bob",
        D=dist,
        K=kk,
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[kk[0], 0.0, kk[2], 0.0, 0.0, kk[4], kk[5], 0.0, 0.0, 0.0, 1.0, 0.0],
    )


def for_output(
    width: int, height: int, frame_id: str, hfov_rad: float, base: CameraCalibration | None = None
) -> CameraCalibration:
    """``base`` (a file's or the simulator's) scaled to the output size, else the pinhole."""
    if base is not None:
        return msgspec.structs.replace(scaled(base, width, height), frame_id=frame_id)
    return pinhole_calibration(width, height, hfov_rad, frame_id)
