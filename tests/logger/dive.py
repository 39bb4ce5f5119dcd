"""A synthetic dive for the logger tests and benchmark: every domain's real message types at
their real rates, published on a real bus, counted per key.

Messages are built from the shared types (not ad-hoc JSON), camera frames are real JPEGs and the
MAVLink packets are real frames packed by pymavlink, so what the logger records is what the
stack publishes.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass

import cv2
import numpy as np
import zenoh
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from shared.bus import Bus
from shared.messages import (
    ArmState,
    CameraCalibration,
    CompressedImage,
    FrameTransform,
    FrameTransforms,
    Log,
    MavlinkPacket,
    MissionEvent,
    SceneUpdate,
    SequencerState,
    Time,
    VehicleTelemetry,
)
from shared.messages.foxglove import (
    Color,
    Duration,
    LinePrimitive,
    Point3,
    Quaternion,
    SceneEntity,
    SpherePrimitive,
    Vector3,
    identity_pose,
)
from shared.topics import LOG, topic

TELEMETRY = topic("vehicle/telemetry")
VEHICLE_TF = topic("vehicle/tf")
MAVLINK = topic("vehicle/mavlink")
IMAGE = topic("camera/{camera}/image")
CALIBRATION = topic("camera/{camera}/calibration")
ARM = topic("manipulator/state")
SCENE = topic("manipulator/scene")
STATE = topic("sequencer/state")
EVENT = topic("sequencer/event")

UNKNOWN_KEY = "test/unknown"  # JSON of a schema name seapick does not know
RAW_KEY = "test/raw"  # not JSON at all


def jpeg(width: int, height: int, n: int, quality: int = 80) -> bytes:
    """A camera-like frame (gradient, noise, a moving blob) as JPEG."""
    rng = np.random.default_rng(n)
    y, x = np.mgrid[0:height, 0:width]
    img = np.zeros((height, width, 3), np.uint8)
    img[..., 0] = (x * 255 // max(width - 1, 1)).astype(np.uint8)
    img[..., 1] = (y * 255 // max(height - 1, 1)).astype(np.uint8)
    img[..., 2] = 90
    img = cv2.add(img, rng.integers(0, 40, img.shape, dtype=np.uint8))
    cv2.circle(
        img,
        (int(width * (0.2 + 0.6 * ((n % 30) / 30))), height // 2),
        height // 8,
        (20, 200, 240),
        -1,
    )
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


class MavFrames:
    """Real MAVLink 2 frames, packed as the vehicle service would see them."""

    def __init__(self) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def frame(self, n: int, t_s: float) -> tuple[bytes, str, int]:
        if n % 4 == 0:
            msg = mavlink2.MAVLink_heartbeat_message(12, 3, 81, 19, 4, 3)
        elif n % 4 == 1:
            msg = mavlink2.MAVLink_attitude_message(
                int(t_s * 1000) & 0xFFFFFFFF, 0.01, -0.02, math.sin(t_s), 0.0, 0.0, 0.1
            )
        elif n % 4 == 2:
            msg = mavlink2.MAVLink_scaled_pressure2_message(
                int(t_s * 1000) & 0xFFFFFFFF, 1013.0 + 10 * t_s, 0.0, 1500, 0
            )
        else:
            msg = mavlink2.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0)
        data = msg.pack(self.mav)
        return data, msg.get_type(), msg.get_msgId()


@dataclass
class Rates:
    telemetry_hz: float = 20.0
    mavlink_hz: float = 40.0
    camera_hz: float = 10.0
    arm_hz: float = 25.0
    scene_hz: float = 5.0
    state_hz: float = 2.0
    cameras: tuple[str, ...] = ("top",)
    width: int = 320
    height: int = 240


class DivePublisher:
    """Publishes one synthetic dive step by step; ``counts`` are per full key."""

    def __init__(self, bus: Bus, rates: Rates | None = None) -> None:
        self.bus = bus
        self.rates = rates or Rates()
        self.counts: Counter[str] = Counter()
        self.mav = MavFrames()
        self.frames = {
            c: [jpeg(self.rates.width, self.rates.height, i) for i in range(8)]
            for c in self.rates.cameras
        }
        self._seq: Counter[str] = Counter()
        self._next: dict[str, float] = {}
        self.events: list[str] = []

    def _pub(self, t, msg, **params) -> None:
        self.bus.publish(t, msg, **params)
        self.counts[self.bus.key(t, **params)] += 1

    def _due(self, name: str, hz: float, now: float) -> bool:
        nxt = self._next.get(name, now)
        if now + 1e-9 < nxt:
            return False
        self._next[name] = max(nxt + 1.0 / hz, now)  # never burst to catch up
        return True

    def step(self, t_s: float, stamp_ns: int) -> None:
        r = self.rates
        depth = 2.0 + 3.0 * math.sin(t_s / 4.0) ** 2
        if self._due("telemetry", r.telemetry_hz, t_s):
            self._pub(
                TELEMETRY,
                VehicleTelemetry(
                    stamp_ns=stamp_ns,
                    link="connected",
                    armed=True,
                    mode="ALT_HOLD",
                    depth_m=depth,
                    depth_target_m=3.0,
                    heading_rad=(0.3 * t_s) % (2 * math.pi),
                    yaw_rad=0.1,
                    position_ned_m=(0.5 * t_s, 0.2 * t_s, depth),
                    altitude_m=1.5,
                    altitude_valid=True,
                    local_position_valid=True,
                    battery_voltage_v=15.8,
                ),
            )
            self._pub(
                VEHICLE_TF,
                FrameTransforms(
                    transforms=[
                        FrameTransform(
                            timestamp=Time.from_ns(stamp_ns),
                            parent_frame_id="ned",
                            child_frame_id="base_link",
                            translation=Vector3(0.5 * t_s, 0.2 * t_s, depth),
                            rotation=Quaternion(0.0, 0.0, 0.0, 1.0),
                        )
                    ]
                ),
            )
        if self._due("mavlink", r.mavlink_hz, t_s):
            n = self._seq["mavlink"]
            self._seq["mavlink"] += 1
            data, name, msgid = self.mav.frame(n, t_s)
            self._pub(
                MAVLINK,
                MavlinkPacket(
                    stamp_ns=stamp_ns,
                    direction="rx" if n % 4 != 3 else "tx",
                    data=data,
                    msgid=msgid,
                    name=name,
                    sysid=1,
                    compid=1,
                ),
            )
        for cam in r.cameras:
            if self._due(f"camera.{cam}", r.camera_hz, t_s):
                seq = self._seq[cam]
                self._seq[cam] += 1
                frames = self.frames[cam]
                self._pub(
                    IMAGE,
                    CompressedImage(
                        timestamp=Time.from_ns(stamp_ns),
                        frame_id=f"camera_{cam}",
                        data=frames[seq % len(frames)],
                        format="jpeg",
                        sequence=seq,
                    ),
                    camera=cam,
                )
            if self._due(f"calibration.{cam}", 1.0, t_s):
                f = r.width / 2.0
                self._pub(
                    CALIBRATION,
                    CameraCalibration(
                        timestamp=Time.from_ns(stamp_ns),
                        frame_id=f"camera_{cam}",
                        width=r.width,
                        height=r.height,
                        distortion_model="plumb_bob",
                        D=[0.0] * 5,
                        K=[f, 0, r.width / 2, 0, f, r.height / 2, 0, 0, 1],
                        R=[1, 0, 0, 0, 1, 0, 0, 0, 1],
                        P=[f, 0, r.width / 2, 0, 0, f, r.height / 2, 0, 0, 0, 1, 0],
                    ),
                    camera=cam,
                )
        if self._due("arm", r.arm_hz, t_s):
            tip = [0.01 * math.sin(t_s), 0.0, -0.2 - 0.01 * math.cos(t_s)]
            self._pub(
                ARM,
                ArmState(
                    stamp_ns=stamp_ns,
                    motion="moving",
                    target_m=[0.01, 0.0, -0.21],
                    setpoint_m=tip,
                    tip_estimate_m=[v + 0.001 for v in tip],
                    backbone_m=[[0.0, 0.0, 0.0], tip],
                    setpoints_pa=[20000.0 + 100 * t_s] * 5 + [0.0] * 5,
                    measured_pa=[19500.0 + 100 * t_s] * 5 + [0.0] * 5,
                    differential_pa=[1.0] * 5,
                    link="connected",
                    depth_m=depth,
                    depth_age_s=0.05,
                    motion_allowed=True,
                ),
            )
        if self._due("scene", r.scene_hz, t_s):
            pose = identity_pose()
            self._pub(
                SCENE,
                SceneUpdate(
                    entities=[
                        SceneEntity(
                            timestamp=Time.from_ns(stamp_ns),
                            frame_id="arm_mount",
                            id="manipulator",
                            lifetime=Duration(0, 500_000_000),
                            frame_locked=True,
                            lines=[
                                LinePrimitive(
                                    type=0,
                                    pose=pose,
                                    thickness=0.01,
                                    scale_invariant=False,
                                    points=[Point3(0, 0, 0), Point3(0.0, 0.0, -0.2)],
                                    color=Color(0.1, 0.1, 0.1, 0.9),
                                )
                            ],
                            spheres=[
                                SpherePrimitive(
                                    pose=pose,
                                    size=Vector3(0.02, 0.02, 0.02),
                                    color=Color(0.9, 0.1, 0.1, 1.0),
                                )
                            ],
                        )
                    ]
                ),
            )
        if self._due("state", r.state_hz, t_s):
            state = ("descend", "search", "approach", "pick", "place")[int(t_s) % 5]
            self._pub(
                STATE,
                SequencerState(stamp_ns=stamp_ns, state=state, mission="test.py", elapsed_s=t_s),
            )
            kind = {"pick": "pick_attempt", "place": "place"}.get(state, "state")
            self._pub(
                EVENT,
                MissionEvent(
                    stamp_ns=stamp_ns,
                    kind=kind,
                    state=state,
                    detail=f"at {t_s:.1f} s",
                    ok=True if kind == "place" else None,
                    position_ned_m=(0.5 * t_s, 0.2 * t_s, depth),
                ),
            )
            self.events.append(kind)
            self._pub(
                LOG,
                Log(
                    timestamp=Time.from_ns(stamp_ns),
                    level=2,
                    message=f"step {t_s:.1f}",
                    name="test",
                ),
                service="testpub",
            )
            # what a foreign publisher may send: recorded, flagged, never dropped
            key = f"seapick/{self.bus.vehicle}/{UNKNOWN_KEY}"
            self.bus.session.put(
                key,
                f'{{"stamp_ns": {stamp_ns}, "x": 1}}'.encode(),
                encoding=zenoh.Encoding("application/json;other.Thing"),
            )
            self.counts[key] += 1
            key = f"seapick/{self.bus.vehicle}/{RAW_KEY}"
            self.bus.session.put(
                key,
                bytes(range(16)),
                encoding=zenoh.Encoding("application/cdr;foxglove.CompressedVideo"),
            )
            self.counts[key] += 1

    def run(self, duration_s: float, tick_s: float = 0.005) -> Counter[str]:
        start = time.monotonic()
        next_t = start
        while True:
            now = time.monotonic()
            t = now - start
            if t >= duration_s:
                return self.counts
            self.step(t, time.time_ns())
            next_t += tick_s
            time.sleep(max(0.0, next_t - time.monotonic()))
