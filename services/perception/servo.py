"""Visual servoing's measurement (pure): the arm's tip and the target in one top-camera frame,
and the target's offset from the tip.

The tip (the gripper's palm, where its fingers meet) is found by its fingers: orange, unlike
sand, animals and stones. The arm's model (``manipulator/state``'s backbone) says where the
fingers should show; the centroid of the finger-coloured pixels around there, less the
centroid of the model's fingers drawn the same way, is how far the real tip is from the
model's in the image (the perspective of fingers reaching down away from the camera cancels
out). That pixel is cut with the horizontal plane at the model palm's height: the tip in
base_link. The target is perception's seabed point of it (ned, seen from the frame's pose; or
base_link while the vehicle holds still), at its mid-height plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from services.perception.localise import CameraModel, pixel_of_body_point
from shared.frames import DEFAULT_MOUNTS, arm_to_body, ned_to_body

FINGERS = 3
FINGER_LENGTH_M = 0.06
FINGER_WIDTH_M = 0.014


@dataclass(frozen=True)
class FingerColour:
    """What a finger pixel looks like (BGR levels): much redder than blue, redder than green
    (the sand is green-grey, a scallop cream, an urchin purple), and lit; and orange, its blue
    under half its red whatever the light (a pink-orange scallop passes the differences, blue
    about 0.6 of red: its pixels pulled the measured tip 5-22 mm towards it)."""

    red_over_blue: int = 60
    red_over_green: int = 10
    min_red: int = 90
    max_blue_over_red: float = 0.5
    min_share: float = 0.3  # at least this part of the model's finger pixels must be found


@dataclass(frozen=True)
class TipSeen:
    tip_px: tuple[float, float]
    model_px: tuple[float, float]
    tip_body_m: np.ndarray  # the palm in base_link, as measured
    pixels: int


def open_fraction(gripper: str) -> float:
    """How far the gripper's fingers are spread for a manipulator/state gripper state."""
    return {"open": 1.0, "opening": 0.6, "closing": 0.4, "closed": 0.0}.get(gripper, 1.0)


def _fingers_body(palm: np.ndarray, end: np.ndarray, gripper_open: float) -> np.ndarray:
    """The fingers' tips (3, 3) in base_link, spread around the gripper's axis."""
    axis = end - palm
    axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
    side = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(side) < 1e-3:
        side = np.cross(axis, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    other = np.cross(axis, side)
    spread = math.radians(6 + 34 * gripper_open)
    tips = []
    for k in range(FINGERS):
        az = 2 * math.pi * k / FINGERS
        radial = side * math.cos(az) + other * math.sin(az)
        tips.append(palm + FINGER_LENGTH_M * (axis * math.cos(spread) + radial * math.sin(spread)))
    return np.array(tips)


def _centroid(mask: np.ndarray) -> tuple[float, float, int] | None:
    m = cv2.moments(mask, True)
    if m["m00"] <= 0:
        return None
    return m["m10"] / m["m00"], m["m01"] / m["m00"], int(m["m00"])


def find_tip(
    image_bgr: np.ndarray,
    camera: CameraModel,
    backbone_arm_m: np.ndarray,
    gripper_open: float = 1.0,
    window_m: float = 0.06,
    colour: FingerColour = FingerColour(),
    mount_m: tuple[float, float, float] = DEFAULT_MOUNTS.arm_mount_m,
) -> TipSeen | str:
    """The tip as the image shows it, or the reason it is not found. The search window is
    ``window_m`` around where the model puts the fingers (the real tip is no farther off)."""
    pts = arm_to_body(np.asarray(backbone_arm_m, float).reshape(-1, 3), mount_m)
    if len(pts) < 3:
        return "the arm's backbone has no gripper"
    palm, end = pts[-2], pts[-1]
    tips = _fingers_body(palm, end, gripper_open)
    cam_z = palm[2] - camera.position_body_m[2]
    if cam_z < 0.05:
        return "the gripper is too near the camera"
    uv = pixel_of_body_point(camera, np.vstack([palm, tips]))
    f = float(camera.k[0, 0])
    h, w = camera.height, camera.width
    r = window_m * f / cam_z
    x0, y0 = int(max(uv[:, 0].min() - r, 0)), int(max(uv[:, 1].min() - r, 0))
    x1, y1 = int(min(uv[:, 0].max() + r, w)), int(min(uv[:, 1].max() + r, h))
    if x1 - x0 < 4 or y1 - y0 < 4:
        return "the gripper is out of the image"
    # the model's fingers, drawn as the camera would see them
    model = np.zeros((y1 - y0, x1 - x0), np.uint8)
    shift = np.array([x0, y0])
    for k, tip in enumerate(tips):
        depth = max((palm[2] + tip[2]) / 2 - camera.position_body_m[2], 0.05)
        width = max(int(round(FINGER_WIDTH_M * f / depth)), 1)
        a = tuple(int(v) for v in np.round((uv[0] - shift) * 16))
        b = tuple(int(v) for v in np.round((uv[k + 1] - shift) * 16))
        cv2.line(model, a, b, 1, width, cv2.LINE_8, 4)
    expected = _centroid(model)
    if expected is None:
        return "the model's fingers are out of the image"
    roi = image_bgr[y0:y1, x0:x1].astype(np.int16)
    b_, g_, r_ = roi[..., 0], roi[..., 1], roi[..., 2]
    found = (
        (r_ - b_ > colour.red_over_blue)
        & (r_ - g_ > colour.red_over_green)
        & (r_ > colour.min_red)
        & (b_ <= colour.max_blue_over_red * r_)
    ).astype(np.uint8)
    found = cv2.morphologyEx(found, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    seen = _centroid(found)
    if seen is None or seen[2] < colour.min_share * expected[2]:
        n = 0 if seen is None else seen[2]
        return f"the gripper's fingers not found ({n} of ~{expected[2]} px)"
    du, dv = seen[0] - expected[0], seen[1] - expected[1]
    tip_px = (float(uv[0, 0] + du), float(uv[0, 1] + dv))
    # the palm: the ray through its pixel cut with the horizontal plane at the model's height
    ray = camera.rays_body(np.array([tip_px]))[0]
    t = cam_z / max(float(ray[2]), 1e-6)
    tip_body = np.asarray(camera.position_body_m, float) + ray * t
    return TipSeen(tip_px, (float(uv[0, 0]), float(uv[0, 1])), tip_body, seen[2])


def target_body(
    position_ned_m: tuple[float, float, float] | None,
    position_base_link_m: tuple[float, float, float] | None,
    vehicle_ned_m: tuple[float, float, float] | None,
    roll: float,
    pitch: float,
    yaw: float,
) -> np.ndarray | None:
    """The target's seabed point in base_link at the frame (ned seen from the frame's pose;
    else the base_link point as given)."""
    if position_ned_m is not None and vehicle_ned_m is not None:
        return ned_to_body(np.asarray(position_ned_m, float), vehicle_ned_m, roll, pitch, yaw)
    if position_base_link_m is not None:
        return np.asarray(position_base_link_m, float)
    return None
