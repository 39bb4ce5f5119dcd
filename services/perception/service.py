"""The perception service: top-camera frames -> ``perception/targets`` (see __init__)."""

from __future__ import annotations

import math
import time
from collections import deque

import cv2
import msgspec
import numpy as np

from services.perception.detector import make_detector, seabed_m_per_px
from services.perception.grasp import GraspRules
from services.perception.judging import GraspJudge
from services.perception.localise import CameraModel, Pose, pixel_of_body_point, place_pixels
from services.perception.lookalike import LookalikeRules
from services.perception.selfmask import SelfMask
from services.perception.servoing import Servoing
from services.perception.tracks import FrameTracker
from shared.config import Config
from shared.frames import DEFAULT_MOUNTS
from shared.messages import (
    ArmState,
    CameraCalibration,
    CompressedImage,
    Detection,
    Targets,
    VehicleTelemetry,
)
from shared.messages.mission import visible_height_m
from shared.topics import topic

TARGETS = topic("perception/targets")
GRASP = topic("perception/grasp")
JUDGE = topic("perception/cmd/judge_grasp")
SERVO = topic("perception/servo")
SERVO_CMD = topic("perception/cmd/servo")


def position_time_ns(t: VehicleTelemetry) -> int:
    """When the telemetry's local position was measured (its stamp less the position's age)."""
    return t.stamp_ns - int((t.local_position_age_s or 0.0) * 1e9)


SEABED_MEMORY_S = 120.0


def _vec(values: list[float], name: str) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f"{name} needs 3 values (m), got {values!r}")
    return (float(values[0]), float(values[1]), float(values[2]))


class Perception:
    """The service's state: the camera model and mask for the current calibration."""

    def __init__(self, config: Config, clock) -> None:
        self.config, self.clock = config, clock
        self.detector = make_detector(
            config.detector,
            LookalikeRules(
                urchin_min_halo=config.lookalike_min_halo,
                urchin_min_roughness=config.lookalike_min_roughness,
                shell_min_valve=config.lookalike_min_valve,
            ),
        )
        self.basket_mouth = _vec(config.basket_mouth_m, "basket_mouth_m")
        self.basket_size = _vec(config.basket_size_m, "basket_size_m")
        self.camera: CameraModel | None = None
        self.selfmask: SelfMask | None = None
        self.telemetry: VehicleTelemetry | None = None
        self.telemetry_at = 0.0
        self.history: deque[VehicleTelemetry] = deque(maxlen=64)
        self.seabed: tuple[float, int] | None = None  # last seabed depth seen, its stamp
        self.backbone: np.ndarray | None = None
        self.gripper_shut = False  # closing or closed: it may hold an animal
        self.gripper = "open"
        # the last decoded frame: its stamp, image and the pose it was taken at
        self.frame: tuple[int, np.ndarray, VehicleTelemetry | None] | None = None
        self._mask_key: tuple | None = None
        self._mask: np.ndarray | None = None
        self.tracker = FrameTracker(config.track_radius_m, config.track_timeout_s)
        self.recent: deque[Targets] = deque(maxlen=32)  # the newest outputs (grasp verdicts)
        self.rules = GraspRules(
            held_change=config.held_change,
            empty_change=config.empty_change,
            full_change=config.full_change,
            seen_again=config.seen_again,
            stone_max_chroma=config.stone_max_chroma,
        )

    def on_calibration(self, cal: CameraCalibration) -> None:
        if (
            self.camera is not None
            and self.camera.width == cal.width
            and self.camera.height == cal.height
            and np.allclose(self.camera.k.ravel(), cal.K)
        ):
            return
        self.camera = CameraModel.top(np.asarray(cal.K, float).reshape(3, 3), cal.width, cal.height)
        self.selfmask = SelfMask(
            self.camera.k,
            cal.width,
            cal.height,
            basket_mouth_m=self.basket_mouth,
            basket_size_m=self.basket_size,
        )
        self._mask_key = None

    def on_telemetry(self, msg: VehicleTelemetry) -> None:
        self.telemetry, self.telemetry_at = msg, self.clock.monotonic()
        self.history.append(msg)
        if msg.altitude_valid and msg.seabed_depth_m is not None:
            self.seabed = (msg.seabed_depth_m, msg.stamp_ns)

    def altitude(self, t: VehicleTelemetry) -> float | None:
        """The rangefinder's altitude; below its minimum range (0.3 m for a Ping, while the
        vehicle settles to pick) the last seabed depth it gave, less the depth now."""
        if t.altitude_valid and t.altitude_m:
            return t.altitude_m
        if self.seabed is None or t.depth_m is None:
            return None
        depth, stamp_ns = self.seabed
        if abs(t.stamp_ns - stamp_ns) > SEABED_MEMORY_S * 1e9:
            return None
        alt = depth - t.depth_m  # vehicle/telemetry's seabed_depth_m is depth + altitude
        return alt if alt > 0.05 else None

    def pose_at(self, stamp_ns: int) -> VehicleTelemetry | None:
        """The telemetry whose position was measured nearest a frame's stamp, its position
        carried to the frame's time at the DVL's velocity (the vehicle moves while frames and
        telemetry travel)."""
        if not self.history:
            return None
        t = min(self.history, key=lambda t: abs(position_time_ns(t) - stamp_ns))
        if t.position_ned_m is None or t.velocity_ned_m_s is None:
            return t
        dt = max(min((stamp_ns - position_time_ns(t)) / 1e9, 0.5), -0.5)
        moved = tuple(p + v * dt for p, v in zip(t.position_ned_m, t.velocity_ned_m_s, strict=True))
        return msgspec.structs.replace(t, position_ned_m=moved)

    def on_arm(self, state: ArmState) -> None:
        if len(state.backbone_m) >= 2:
            self.backbone = np.asarray(state.backbone_m, float)
        self.gripper_shut = state.gripper in ("closing", "closed")
        self.gripper = state.gripper

    def camera_pixel(self, point_body_m: np.ndarray) -> tuple[float, float]:
        uv = pixel_of_body_point(self.camera, point_body_m)[0]
        return float(uv[0]), float(uv[1])

    def mask(self) -> np.ndarray | None:
        if self.selfmask is None:
            return None
        # the measured backbone jitters: redraw the mask only when the arm moved a few mm
        key = (
            None
            if self.backbone is None
            else (self.gripper_shut, *np.round(self.backbone / 0.004).astype(int).ravel())
        )
        if key != self._mask_key or self._mask is None:
            self._mask = self.selfmask.mask(self.backbone, holding=self.gripper_shut)
            self._mask_key = key
        return self._mask

    def process(self, frame: CompressedImage) -> Targets | None:
        """Detect and place; None when the frame cannot be used (no calibration, bad JPEG)."""
        started = time.perf_counter()
        if self.camera is None:
            return None
        img = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError(f"frame {frame.sequence}: not a decodable {frame.format} image")
        if img.shape[1] != self.camera.width or img.shape[0] != self.camera.height:
            raise ValueError(
                f"frame {frame.sequence} is {img.shape[1]}x{img.shape[0]} px, the "
                f"calibration {self.camera.width}x{self.camera.height}"
            )
        t = self.pose_at(frame.stamp_ns)
        self.frame = (frame.stamp_ns, img, t)
        age_s = abs(t.stamp_ns - frame.stamp_ns) / 1e9 if t is not None else math.inf
        fresh = (
            age_s <= self.config.telemetry_max_age_s
            and self.clock.monotonic() - self.telemetry_at
            <= (self.config.telemetry_max_age_s / max(self.clock.speed, 1e-3) + 1.0)
        )
        altitude = self.altitude(t) if fresh and t is not None else None
        m_per_px = None
        if altitude is not None:
            height = altitude + DEFAULT_MOUNTS.rangefinder_m[2] - self.camera.position_body_m[2]
            m_per_px = seabed_m_per_px(self.camera.k, height)
        held = (
            self.selfmask.held_region(self.backbone)
            if self.selfmask is not None and self.gripper_shut
            else None
        )
        found = [
            d
            for d in self.detector.detect_all(img, m_per_px, self.mask())
            if d.confidence >= self.config.min_confidence and not _touches(d.box_px, held)
        ]
        detections = self._identify(
            frame.stamp_ns,
            [self._place(d, t, altitude, m_per_px) for d in found if d.rejected is None],
        )
        rejected = [
            msgspec.structs.replace(self._place(d, t, altitude, m_per_px), lookalike=d.rejected)
            for d in found
            if d.rejected is not None
        ]
        pose_ok = fresh and t is not None and t.local_position_valid
        out = Targets(
            stamp_ns=frame.stamp_ns,
            camera=self.config.camera,
            sequence=frame.sequence,
            detector=self.detector.name,
            altitude_m=altitude,
            detections=detections,
            rejected=rejected,
            vehicle_position_ned_m=t.position_ned_m if pose_ok else None,
            vehicle_yaw_rad=t.yaw_rad if pose_ok else None,
            gripper_patch=self.selfmask.gripper_patch(img, self.backbone),
            latency_ms=round((time.perf_counter() - started) * 1e3, 2),
        )
        self.recent.append(out)
        return out

    def _identify(self, stamp_ns: int, detections: list[Detection]) -> list[Detection]:
        """The detections with their track ids (tracks.py)."""
        ids = self.tracker.assign(
            stamp_ns / 1e9,
            [
                (
                    d.species,
                    None if d.position_ned_m is None else d.position_ned_m[:2],
                    None if d.position_base_link_m is None else d.position_base_link_m[:2],
                )
                for d in detections
            ],
        )
        return [
            msgspec.structs.replace(d, track_id=i) for d, i in zip(detections, ids, strict=True)
        ]

    def _place(
        self, d, t: VehicleTelemetry | None, altitude: float | None, m_per_px: float | None
    ) -> Detection:
        base = dict(
            species=d.species,
            confidence=d.confidence,
            box_px=d.box_px,
            center_px=(round(d.center_px[0], 2), round(d.center_px[1], 2)),
        )
        if altitude is None or t is None:
            return Detection(**base)
        position = t.position_ned_m if t.local_position_valid else None
        size = (
            None
            if m_per_px is None or not math.isfinite(m_per_px)
            else round(d.length_px * m_per_px, 4)
        )
        placed = place_pixels(
            self.camera,
            np.array([d.center_px]),
            Pose(altitude, t.roll_rad, t.pitch_rad, t.yaw_rad, position),
            plane_height_m=visible_height_m(d.species, size) / 2,
        )
        body = placed.base_link_m[0]
        if not np.isfinite(body).all():
            return Detection(**base)
        arm = placed.arm_m[0]
        ned = None if placed.ned_m is None else placed.ned_m[0]
        return Detection(
            **base,
            size_m=size,
            position_base_link_m=tuple(round(float(v), 4) for v in body),
            position_arm_m=tuple(round(float(v), 4) for v in arm),
            position_ned_m=None if ned is None else tuple(round(float(v), 4) for v in ned),
        )


async def run(config: Config, bus, clock, health) -> None:
    p = Perception(config, clock)

    def measure(frame: CompressedImage) -> None:
        try:
            out = p.process(frame)
        except ValueError as exc:
            health.count("bad_frames")
            health.degraded(str(exc))
            return
        if out is None:
            health.degraded(f"no calibration on camera/{config.camera}/calibration yet")
            return
        bus.publish(TARGETS, out)
        health.ok()
        health.count("frames")
        health.figures["latency_ms"] = out.latency_ms
        health.figures["detections"] = float(len(out.detections))
        health.figures["rejected"] = float(len(out.rejected))

    servo = Servoing(p)
    bus.serve(SERVO_CMD, servo.on_target)

    def on_frame(frame: CompressedImage) -> None:
        measure(frame)
        offset = servo.measure(frame)
        if offset is not None:
            bus.publish(SERVO, offset)

    judge = GraspJudge(clock, p.recent, p.rules, lambda v: bus.publish(GRASP, v))
    bus.serve(JUDGE, judge.handle)
    bus.subscribe(topic("vehicle/telemetry"), p.on_telemetry)
    bus.subscribe(topic("manipulator/state"), p.on_arm, latest=True)
    bus.subscribe(topic("camera/{camera}/calibration"), p.on_calibration, camera=config.camera)
    bus.subscribe(topic("camera/{camera}/image"), on_frame, latest=True, camera=config.camera)
    health.degraded("waiting for frames")
    while True:
        await clock.sleep(3600.0)


def _touches(box_px: tuple[int, int, int, int], disc: tuple[float, float, float] | None) -> bool:
    """Whether a detection's box (x, y, w, h) reaches into a disc (u, v, r) of the image."""
    if disc is None:
        return False
    u, v, r = disc
    x, y, w, h = box_px
    du = u - min(max(u, x), x + w)
    dv = v - min(max(v, y), y + h)
    return du * du + dv * dv < r * r
