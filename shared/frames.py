"""Named frames of the vehicle and where things are mounted (pure, no I/O).

Frames (right-handed, SI):
- ``ned``: the local world frame, x north, y east, z down (MAVLink LOCAL_POSITION_NED), origin at
  the dive start on the surface.
- ``base_link``: the vehicle body, FRD: x forward, y right, z down (MAVLink/ArduSub body frame),
  origin at the vehicle's centre.
- ``arm_mount``: the soft arm's frame (shared.kinematics): origin at the arm mount, z up, the arm
  hanging towards −z; x forward, y to port. So arm = R_x(π) · (body − mount).
- ``camera_top`` / ``camera_side``: optical frames (x right, y down, z along the view), as in
  foxglove.CameraCalibration / OpenCV.

The defaults describe the paper's ROV (600 × 500 × 300 mm) with the arm under its bow; configs
override them (``mount_*`` params) and the services publish them as foxglove.FrameTransforms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shared.config import Param, param

# body (FRD) -> arm_mount (z up, x forward, y port): a rotation of pi about x.
R_ARM_FROM_BODY = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Mounts:
    """Mount positions in ``base_link`` (m) and camera orientations."""

    arm_mount_m: tuple[float, float, float] = (0.20, 0.0, 0.15)
    # Downward echosounder (Ping) at the bottom of the frame: altitude is measured from here.
    rangefinder_m: tuple[float, float, float] = (0.0, 0.0, 0.15)
    # Top camera: ahead of the arm, looking straight down at the gripper's workspace.
    camera_top_m: tuple[float, float, float] = (0.30, 0.0, 0.12)
    camera_top_pitch_rad: float = -np.pi / 2  # optical axis = body +z (down)
    # Side camera: at the bow, looking forward and 30 degrees down, for guiding.
    camera_side_m: tuple[float, float, float] = (0.30, 0.0, 0.0)
    camera_side_pitch_rad: float = -np.pi / 6
    # Where the gripper opens over the basket (starboard bow) to drop an animal; the sequencer's
    # basket_m and the simulated world's Basket.drop_m.
    basket_drop_m: tuple[float, float, float] = (0.20, 0.16, 0.39)
    extra: dict[str, tuple[float, float, float]] = field(default_factory=dict)


DEFAULT_MOUNTS = Mounts()


def mount_params(
    prefix: str = "mount",
    default_m: tuple[float, float, float] = DEFAULT_MOUNTS.arm_mount_m,
    what: str = "arm mount",
    limit_m: float = 2.0,
) -> tuple[Param, ...]:
    """The params ``{prefix}_x_m``, ``{prefix}_y_m``, ``{prefix}_z_m`` of a mount in base_link
    (m, within ``limit_m``), defaulting to ``default_m`` (DEFAULT_MOUNTS')."""
    notes = ("x forward", "y right", "z down: its depth is the vehicle's plus this")
    return tuple(
        param(f"{prefix}_{note[0]}_m", float, float(v), unit="m", min=-limit_m, max=limit_m,
              help=f"{what} in base_link ({note})")
        for note, v in zip(notes, default_m, strict=True)
    )  # fmt: skip


def body_to_arm(points_body_m: np.ndarray, mount_m=DEFAULT_MOUNTS.arm_mount_m) -> np.ndarray:
    """Points (..., 3) in base_link -> arm_mount."""
    return (np.asarray(points_body_m, float) - np.asarray(mount_m)) @ R_ARM_FROM_BODY.T


def arm_to_body(points_arm_m: np.ndarray, mount_m=DEFAULT_MOUNTS.arm_mount_m) -> np.ndarray:
    """Points (..., 3) in arm_mount -> base_link."""
    return np.asarray(points_arm_m, float) @ R_ARM_FROM_BODY + np.asarray(mount_m)


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body -> NED rotation for ArduPilot's Euler angles (yaw, then pitch, then roll)."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return rot_z(yaw) @ ry @ rx


def body_to_ned(
    points_body_m: np.ndarray, position_ned_m, roll: float, pitch: float, yaw: float
) -> np.ndarray:
    return np.asarray(points_body_m, float) @ rot_zyx(roll, pitch, yaw).T + np.asarray(
        position_ned_m
    )


def ned_to_body(
    points_ned_m: np.ndarray, position_ned_m, roll: float, pitch: float, yaw: float
) -> np.ndarray:
    return (np.asarray(points_ned_m, float) - np.asarray(position_ned_m)) @ rot_zyx(
        roll, pitch, yaw
    )


def quaternion_from_matrix(r: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Foxglove's order)."""
    m = np.asarray(r, float)
    w = np.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    return float(x), float(y), float(z), float(w)
