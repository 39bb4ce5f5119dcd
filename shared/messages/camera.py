"""Messages of the camera domain, and the pinhole model every camera user shares.

Frames are ``foxglove.CompressedImage`` and intrinsics ``foxglove.CameraCalibration`` (see
shared/messages/foxglove.py); this module adds the camera service's own command reply
(``CameraInfo``) and the one pinhole model that the camera service publishes, the simulated
camera renders with and the mission's perception projects with:

- ``pinhole_calibration(width, height, hfov_rad, frame_id)``: square pixels, principal point at
  the image centre in OpenCV's convention (pixel centres at integer coordinates, so
  ``cx = (width - 1) / 2``), no distortion.
- ``optical_to_body(pitch_rad)``: the rotation of a camera's optical frame (x right, y down,
  z along the view) into ``base_link`` (FRD) for a camera looking forward and pitched by
  ``pitch_rad`` (negative: down). At -pi/2 (the top camera) the view is body +z and the top of
  the image is the vehicle's forward direction.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import msgspec
import numpy as np

from shared.messages.base import Message, Time
from shared.messages.foxglove import CameraCalibration

__all__ = ["CameraInfo"]

SourceKind = Literal["sim", "device", "stream", "file", "folder"]


class CameraInfo(Message):
    """A camera service's answer to ``camera/<name>/info`` (``seapick camera list``)."""

    camera: str
    instance: str
    source: str
    source_kind: SourceKind
    connected: bool
    state: str = ""
    last_error: str = ""
    width: Annotated[int, msgspec.Meta(ge=0)] = 0
    height: Annotated[int, msgspec.Meta(ge=0)] = 0
    fps_target: Annotated[float, msgspec.Meta(ge=0)] = 0.0
    fps: Annotated[float, msgspec.Meta(ge=0)] = 0.0
    frames: Annotated[int, msgspec.Meta(ge=0)] = 0
    drops: Annotated[int, msgspec.Meta(ge=0)] = 0
    reconnects: Annotated[int, msgspec.Meta(ge=0)] = 0
    encode_ms: Annotated[float, msgspec.Meta(ge=0)] = 0.0


def focal_length_px(width: int, hfov_rad: float) -> float:
    """The focal length (px) that gives a horizontal field of view of ``hfov_rad``."""
    if width <= 0:
        raise ValueError(f"image width must be > 0 px, got {width}")
    if not 0.0 < hfov_rad < math.pi:
        raise ValueError(
            f"horizontal field of view must be in (0, 180) deg, got {math.degrees(hfov_rad):.1f}"
        )
    return (width / 2.0) / math.tan(hfov_rad / 2.0)


def pinhole_calibration(
    width: int, height: int, hfov_rad: float, frame_id: str, stamp_ns: int = 0
) -> CameraCalibration:
    """The ideal pinhole camera (no distortion) of this size and horizontal field of view."""
    if height <= 0:
        raise ValueError(f"image height must be > 0 px, got {height}")
    f = focal_length_px(width, hfov_rad)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    return CameraCalibration(
        timestamp=Time.from_ns(stamp_ns),
        frame_id=frame_id,
        width=width,
        height=height,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=[f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )


def intrinsics(calibration: CameraCalibration) -> np.ndarray:
    """K of a calibration as a 3 x 3 array."""
    return np.asarray(calibration.K, float).reshape(3, 3)


# optical (x right, y down, z forward) -> body FRD for a camera looking straight ahead
_FORWARD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def optical_to_body(pitch_rad: float) -> np.ndarray:
    """Rotation (3 x 3) of the optical frame into base_link; ``v_body = R @ v_optical``."""
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # nose up is positive
    return pitch @ _FORWARD
