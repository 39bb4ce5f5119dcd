"""Where a simulated camera is and what it sees: the pinhole model of the published calibration
(shared.messages.camera), the mounts of shared/frames.py and the vehicle's true pose (pure).

Conventions: NED world, FRD body, optical frame x right / y down / z along the view. A point's
pixel is ``K @ X_c / z_c`` with ``X_c = R_nc^T (X_ned - c_ned)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shared.frames import DEFAULT_MOUNTS, Mounts, rot_zyx
from shared.messages import CameraCalibration
from shared.messages.camera import intrinsics, optical_to_body, pinhole_calibration

NEAR_M = 0.01  # nothing closer than this to the lens is drawn
CAMERAS = ("top", "side")


@dataclass(frozen=True)
class CameraRig:
    """One camera on the vehicle: its calibration, mount (base_link, m) and orientation."""

    name: str
    calibration: CameraCalibration
    mount_m: tuple[float, float, float]
    pitch_rad: float
    K: np.ndarray = field(init=False, repr=False, compare=False)
    R_body_cam: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", intrinsics(self.calibration))
        object.__setattr__(self, "R_body_cam", optical_to_body(self.pitch_rad))

    @classmethod
    def of(
        cls, name: str, width: int, height: int, hfov_rad: float, mounts: Mounts = DEFAULT_MOUNTS
    ) -> CameraRig:
        """The ``top`` or ``side`` camera of shared/frames.py with an ideal pinhole lens."""
        if name not in CAMERAS:
            raise ValueError(f"unknown camera {name!r}: expected one of {', '.join(CAMERAS)}")
        mount = mounts.camera_top_m if name == "top" else mounts.camera_side_m
        pitch = mounts.camera_top_pitch_rad if name == "top" else mounts.camera_side_pitch_rad
        cal = pinhole_calibration(width, height, hfov_rad, f"camera_{name}")
        return cls(name, cal, tuple(float(v) for v in mount), float(pitch))

    @property
    def width(self) -> int:
        return self.calibration.width

    @property
    def height(self) -> int:
        return self.calibration.height

    @property
    def focal_px(self) -> float:
        return float(self.K[0, 0])

    def body_to_camera(self, points_body_m: np.ndarray) -> np.ndarray:
        """Points (..., 3) in base_link -> optical frame."""
        return (np.asarray(points_body_m, float) - np.asarray(self.mount_m)) @ self.R_body_cam

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Optical-frame points (..., 3) with z > 0 -> pixels (..., 2)."""
        p = np.asarray(points_cam, float)
        z = p[..., 2:3]
        return (p[..., :2] / z) * np.array([self.K[0, 0], self.K[1, 1]]) + self.K[:2, 2]

    def pixel_rays(self, step_px: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit rays (h, w, 3) in the optical frame through a grid of every ``step_px``-th
        pixel (covering the whole image), and the grid's pixel coordinates (u, v)."""
        u = np.arange(0, self.width + step_px, step_px, dtype=float)
        v = np.arange(0, self.height + step_px, step_px, dtype=float)
        uu, vv = np.meshgrid(u, v)
        d = np.stack(
            [
                (uu - self.K[0, 2]) / self.K[0, 0],
                (vv - self.K[1, 2]) / self.K[1, 1],
                np.ones_like(uu),
            ],
            -1,
        )
        return d / np.linalg.norm(d, axis=-1, keepdims=True), uu, vv


@dataclass(frozen=True)
class VehiclePose:
    """The vehicle's true pose: NED position (m), Euler angles (rad), and the seabed depth under
    it (m; None: the world's)."""

    north_m: float = 0.0
    east_m: float = 0.0
    depth_m: float = 9.55
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    seabed_depth_m: float | None = None

    def check(self) -> None:
        values = (
            self.north_m,
            self.east_m,
            self.depth_m,
            self.roll_rad,
            self.pitch_rad,
            self.yaw_rad,
        )
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"vehicle pose has a non-finite value: {values}")


class View:
    """One camera at one vehicle pose: NED <-> pixels and the seabed plane's homography."""

    def __init__(self, rig: CameraRig, pose: VehiclePose) -> None:
        pose.check()
        self.rig, self.pose = rig, pose
        r_nb = rot_zyx(pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
        self.R_ned_cam = r_nb @ rig.R_body_cam
        self.R_ned_body = r_nb
        self.position_ned = np.array([pose.north_m, pose.east_m, pose.depth_m]) + r_nb @ np.asarray(
            rig.mount_m
        )
        self._plane: tuple[np.ndarray, np.ndarray] | None = None

    def ned_to_camera(self, points_ned: np.ndarray) -> np.ndarray:
        return (np.asarray(points_ned, float) - self.position_ned) @ self.R_ned_cam

    def body_to_ned(self, points_body: np.ndarray) -> np.ndarray:
        pose = self.pose
        return np.asarray(points_body, float) @ self.R_ned_body.T + np.array(
            [pose.north_m, pose.east_m, pose.depth_m]
        )

    def plane_homography(self, depth_m: float) -> np.ndarray:
        """H (3 x 3): (north, east, 1) on the horizontal plane at ``depth_m`` -> pixel (homog.)."""
        if self._plane is None:
            # H is linear in the depth: only its third column moves, along K R^T e_z
            rt = self.R_ned_cam.T
            self._plane = (
                self.rig.K @ np.column_stack([rt[:, 0], rt[:, 1], -rt @ self.position_ned]),
                self.rig.K @ rt[:, 2],
            )
        base, along = self._plane
        h = base.copy()
        h[:, 2] += depth_m * along
        return h

    def height_above(self, depth_m: float) -> float:
        """The camera's height above the horizontal plane at ``depth_m`` (m)."""
        return float(depth_m - self.position_ned[2])

    def plane_ranges(self, rays_cam: np.ndarray, depth_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Along unit optical rays (..., 3): the range (m) to the plane at ``depth_m`` (inf
        where the ray misses it) and the ray's NED down component."""
        down = rays_cam @ self.R_ned_cam.T[:, 2]  # the NED z of each ray
        h = self.height_above(depth_m)
        with np.errstate(divide="ignore", invalid="ignore"):
            rng = np.where(down > 1e-6, h / down, np.inf)
        return np.where(rng > 0, rng, np.inf), down

    def ground_sampling_m(self, depth_m: float, v_fraction: float = 0.5) -> float:
        """Metres of seabed per pixel at the image centre column, ``v_fraction`` down the image."""
        rig = self.rig
        u, v = (rig.width - 1) / 2, v_fraction * (rig.height - 1)
        d = np.array([(u - rig.K[0, 2]) / rig.K[0, 0], (v - rig.K[1, 2]) / rig.K[1, 1], 1.0])
        d /= np.linalg.norm(d)
        rng, down = self.plane_ranges(d[None, :], depth_m)
        r = float(rng[0])
        if not math.isfinite(r):
            return math.inf
        # one pixel spans r / f across the ray; on the seabed that stretches by 1 / |down|
        return r / rig.focal_px / max(float(down[0]), 0.05) ** 0.5


def object_plane_depth(seabed_depth_m: float, height_m: float) -> float:
    """Objects are drawn as decals on the horizontal plane through their mid-height, so the
    drawn size matches what a camera sees of a body ``height_m`` tall (and ground truth
    uses the same plane)."""
    return seabed_depth_m - 0.5 * height_m


def sprite_to_plane(
    a_m: float, b_m: float, yaw_rad: float, m_per_px: float, size_px: tuple[int, int]
) -> np.ndarray:
    """A (3 x 3): sprite pixel (col, row, 1) -> plane coordinates (a, b, 1) of an object at
    (a_m, b_m) whose x axis points at ``yaw_rad`` from the plane's a axis (north)."""
    h, w = size_px
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ox, oy = (w - 1) / 2, (h - 1) / 2
    g = m_per_px
    return np.array(
        [
            [g * c, -g * s, a_m - g * (c * ox - s * oy)],
            [g * s, g * c, b_m - g * (s * ox + c * oy)],
            [0.0, 0.0, 1.0],
        ]
    )


def apply_homography(h: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 2) -> pixels (k, 2) and their homogeneous w (w <= 0: behind the camera)."""
    p = np.asarray(points, float) @ h[:, :2].T + h[:, 2]
    w = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return p[:, :2] / w[:, None], w


def pose_framing(
    rig: CameraRig,
    north_m: float,
    east_m: float,
    seabed_depth_m: float,
    altitude_m: float = 0.5,
    yaw_rad: float = 0.0,
) -> VehiclePose:
    """The level vehicle pose (base_link ``altitude_m`` above the seabed, heading ``yaw_rad``)
    whose camera's optical axis meets the seabed at (north_m, east_m)."""
    depth = seabed_depth_m - altitude_m
    mount = np.asarray(rig.mount_m, float)
    axis = rig.R_body_cam[:, 2]  # the view direction in base_link
    height = altitude_m - mount[2]  # camera above the seabed (body z is down)
    if axis[2] <= 1e-6:
        raise ValueError(
            f"the {rig.name} camera does not look down: it cannot frame a seabed point"
        )
    ahead = mount[:2] + axis[:2] * height / axis[2]  # where the axis meets the seabed, body x/y
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    dn, de = c * ahead[0] - s * ahead[1], s * ahead[0] + c * ahead[1]
    return VehiclePose(
        north_m=float(north_m - dn),
        east_m=float(east_m - de),
        depth_m=float(depth),
        yaw_rad=float(yaw_rad),
        seabed_depth_m=float(seabed_depth_m),
    )
