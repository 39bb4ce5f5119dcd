"""Target localisation (pure): pixel -> camera ray -> the seabed plane at the measured
altitude -> base_link -> arm_mount and ned.

The seabed is taken as a horizontal plane. The downward rangefinder measures along body +z
from its mount; with the vehicle's roll and pitch that fixes the plane's height in a level
frame (body axes rotated by roll and pitch only). Each pixel's ray from the camera is cut
with that plane. Vectorised over pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shared.frames import DEFAULT_MOUNTS, body_to_arm, body_to_ned, rot_zyx
from shared.messages.camera import optical_to_body


@dataclass(frozen=True)
class CameraModel:
    """A calibrated camera on the vehicle: intrinsics K and its mount in base_link."""

    k: np.ndarray  # 3 x 3
    position_body_m: tuple[float, float, float]
    rotation_body_optical: np.ndarray  # 3 x 3, v_body = R @ v_optical
    width: int
    height: int

    @classmethod
    def top(
        cls,
        k: np.ndarray,
        width: int,
        height: int,
        position_body_m: tuple[float, float, float] = DEFAULT_MOUNTS.camera_top_m,
        pitch_rad: float = DEFAULT_MOUNTS.camera_top_pitch_rad,
    ) -> CameraModel:
        k = np.asarray(k, float).reshape(3, 3)
        if not (np.isfinite(k).all() and k[0, 0] > 0 and k[1, 1] > 0):
            raise ValueError("camera intrinsics must be finite with positive focal lengths")
        return cls(k, tuple(position_body_m), optical_to_body(pitch_rad), int(width), int(height))

    def rays_body(self, pixels: np.ndarray) -> np.ndarray:
        """Unit rays (N, 3) in base_link through pixel coordinates (N, 2)."""
        uv = np.atleast_2d(np.asarray(pixels, float))
        ones = np.ones((uv.shape[0], 1))
        rays = np.linalg.solve(self.k, np.hstack([uv, ones]).T).T
        rays = rays @ self.rotation_body_optical.T
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)


@dataclass(frozen=True)
class Pose:
    """The vehicle's attitude and (optional) local position when the frame was taken."""

    altitude_m: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    position_ned_m: tuple[float, float, float] | None = None


def seabed_points_body(
    camera: CameraModel,
    pixels: np.ndarray,
    pose: Pose,
    rangefinder_body_m: tuple[float, float, float] = DEFAULT_MOUNTS.rangefinder_m,
    plane_height_m: float | np.ndarray = 0.0,
) -> np.ndarray:
    """Seabed points (N, 3) in base_link seen at ``pixels`` (N, 2); NaN rows for rays that
    do not reach the seabed (pointing at or above the horizon).

    ``plane_height_m`` (scalar or per pixel): cut the rays with the plane this high above the
    seabed (an object's mid-height, where its outline is) and return the seabed points
    vertically below those cuts.
    """
    if not (np.isfinite(pose.altitude_m) and pose.altitude_m > 0.0):
        raise ValueError(f"altitude must be > 0 m, got {pose.altitude_m!r}")
    level = rot_zyx(pose.roll_rad, pose.pitch_rad, 0.0)  # body -> level (z down)
    hit = np.asarray(rangefinder_body_m) + np.array([0.0, 0.0, pose.altitude_m])
    seabed_z = (level @ hit)[2]
    origin = level @ np.asarray(camera.position_body_m)
    rays = camera.rays_body(pixels) @ level.T
    down = rays[:, 2]
    lift = np.broadcast_to(np.asarray(plane_height_m, float), down.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (seabed_z - lift - origin[2]) / down
    t[(down <= 1e-6) | (t <= 0)] = np.nan
    points_level = origin + rays * t[:, None]
    points_level[:, 2] = seabed_z
    return points_level @ level  # level -> body (level is orthonormal)


@dataclass(frozen=True)
class Placed:
    """One placed pixel: seabed point in base_link, arm_mount and (when known) ned."""

    base_link_m: np.ndarray
    arm_m: np.ndarray
    ned_m: np.ndarray | None


def place_pixels(
    camera: CameraModel,
    pixels: np.ndarray,
    pose: Pose,
    arm_mount_m: tuple[float, float, float] = DEFAULT_MOUNTS.arm_mount_m,
    plane_height_m: float | np.ndarray = 0.0,
) -> Placed:
    """Seabed points under ``pixels`` (see ``seabed_points_body``) in every frame."""
    body = seabed_points_body(camera, pixels, pose, plane_height_m=plane_height_m)
    arm = body_to_arm(body, arm_mount_m)
    ned = None
    if pose.position_ned_m is not None:
        ned = body_to_ned(body, pose.position_ned_m, pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
    return Placed(body, arm, ned)


def pixel_of_body_point(camera: CameraModel, points_body_m: np.ndarray) -> np.ndarray:
    """The inverse: pixels (N, 2) of base_link points (N, 3) in front of the camera."""
    p = np.atleast_2d(np.asarray(points_body_m, float)) - np.asarray(camera.position_body_m)
    optical = p @ camera.rotation_body_optical  # body -> optical (R orthonormal)
    uvw = optical @ camera.k.T
    return uvw[:, :2] / uvw[:, 2:3]
