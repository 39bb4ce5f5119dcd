"""What the surface page shows, gathered from the bus: vehicle, arm, mission, lease, stations,
cameras and alerts. Pure: messages and times in, one JSON-ready snapshot out.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from shared.messages import Health, Log
from shared.messages.arm import ArmState
from shared.messages.mission import SequencerState
from shared.messages.teleop import LeaseState, TeleopStatus
from shared.messages.vehicle import StatusText, VehicleTelemetry

TELEMETRY_STALE_S = 1.0
STATION_STALE_S = 3.0
VIDEO_STALE_S = 3.0  # a camera with no H.264 unit this long is shown as JPEG (MJPEG)
_LOG_LEVELS = {3: "warning", 4: "error", 5: "error"}


@dataclass
class Alert:
    level: str  # info, warning, error
    text: str
    source: str
    stamp_ns: int

    def as_dict(self) -> dict[str, Any]:
        return {
            "level": self.level,
            "text": self.text,
            "source": self.source,
            "stamp_ns": self.stamp_ns,
        }


def _round(v: float | None, digits: int = 2) -> float | None:
    return None if v is None or not math.isfinite(v) else round(v, digits)


def _vec(v: Any, digits: int = 4) -> list[float] | None:
    return [round(float(x), digits) for x in v] if v is not None and len(v) else None


class Hud:
    def __init__(self, station: str, cameras: list[str], max_alerts: int = 30) -> None:
        self.station = station
        self.cameras = list(cameras)
        self.alerts: deque[Alert] = deque(maxlen=max_alerts)
        self.version = 0
        self.vehicle: VehicleTelemetry | None = None
        self.vehicle_t: float | None = None
        self.arm: ArmState | None = None
        self.arm_t: float | None = None
        self.mission: SequencerState | None = None
        self.mission_t: float | None = None
        self.lease = LeaseState()
        self.me: TeleopStatus | None = None
        self.stations: dict[str, tuple[TeleopStatus, float]] = {}
        self.frames: dict[str, dict[str, float]] = {}  # camera -> sequence, t, fps
        self.video_t: dict[str, float] = {}  # camera -> when its last H.264 unit came
        self._health: dict[str, str] = {}
        self._failsafes: set[str] = set()
        self._telemetry_lost = False

    def _touch(self) -> None:
        self.version += 1

    def alert(self, level: str, text: str, source: str, stamp_ns: int) -> None:
        last = self.alerts[-1] if self.alerts else None
        if last is not None and last.text == text and last.source == source:
            last.stamp_ns = stamp_ns  # the same alert again: refresh, do not flood
        else:
            self.alerts.append(Alert(level, text, source, stamp_ns))
        self._touch()

    # -- inputs ----------------------------------------------------------------------------
    def on_telemetry(self, msg: VehicleTelemetry, now: float, stamp_ns: int) -> None:
        self.vehicle, self.vehicle_t = msg, now
        if self._telemetry_lost:
            self._telemetry_lost = False
            self.alert("info", "vehicle telemetry back", "vehicle", stamp_ns)
        failsafes = set(msg.failsafe) | ({"leak"} if msg.leak else set())
        for name in sorted(failsafes - self._failsafes):
            self.alert("error", f"failsafe: {name}", "vehicle", stamp_ns)
        self._failsafes = failsafes
        self._touch()

    def on_arm(self, msg: ArmState, now: float) -> None:
        self.arm, self.arm_t = msg, now
        self._touch()

    def on_mission(self, msg: SequencerState, now: float) -> None:
        self.mission, self.mission_t = msg, now
        self._touch()

    def on_lease(self, msg: LeaseState) -> None:
        self.lease = msg
        self._touch()

    def on_station(self, msg: TeleopStatus, now: float) -> None:
        if msg.station == self.station:
            self.me = msg
        self.stations[msg.station] = (msg, now)
        self._touch()

    def on_log(self, msg: Log, source: str) -> None:
        level = _LOG_LEVELS.get(msg.level)
        if level is not None:
            self.alert(level, msg.message, source, msg.stamp_ns)

    def on_statustext(self, msg: StatusText) -> None:
        if msg.severity <= 4:  # EMERGENCY .. WARNING
            self.alert(
                "error" if msg.severity <= 3 else "warning", msg.text, "autopilot", msg.stamp_ns
            )

    def on_health(self, msg: Health) -> None:
        before = self._health.get(msg.service)
        self._health[msg.service] = msg.state
        if msg.state in ("error", "degraded") and before != msg.state:
            why = f": {msg.last_error}" if msg.last_error else ""
            self.alert(
                "error" if msg.state == "error" else "warning",
                f"{msg.service} {msg.state}{why}",
                msg.service,
                msg.stamp_ns,
            )
        elif before in ("error", "degraded") and msg.state == "ok":
            self.alert("info", f"{msg.service} ok again", msg.service, msg.stamp_ns)

    def on_frame(self, camera: str, sequence: int, now: float) -> None:
        if camera not in self.cameras:
            self.cameras.append(camera)
            self._touch()
        f = self.frames.get(camera)
        if f is None:
            self.frames[camera] = {"sequence": sequence, "t": now, "fps": 0.0, "frames": 1}
            self._touch()
            return
        dt = now - f["t"]
        if dt > 0:
            f["fps"] = 0.8 * f["fps"] + 0.2 / dt if f["fps"] else 1.0 / dt
        f["sequence"], f["t"], f["frames"] = sequence, now, f["frames"] + 1

    def on_video(self, camera: str, now: float) -> None:
        """An H.264 unit came: the page may play this camera with WebCodecs."""
        if camera not in self.cameras:
            self.cameras.append(camera)
        if now - self.video_t.get(camera, -1e9) > VIDEO_STALE_S:
            self._touch()  # (again) a video camera: the page switches at once
        self.video_t[camera] = now

    def check(self, now: float, stamp_ns: int) -> None:
        """Time-based alerts (call at the page rate)."""
        if (
            self.vehicle_t is not None
            and not self._telemetry_lost
            and now - self.vehicle_t > TELEMETRY_STALE_S
        ):
            self._telemetry_lost = True
            self.alert(
                "error",
                f"no vehicle telemetry for {now - self.vehicle_t:.1f} s (link lost?)",
                "teleop",
                stamp_ns,
            )

    # -- output ----------------------------------------------------------------------------
    def snapshot(self, now: float) -> dict[str, Any]:
        return {
            "station": self.station,
            "vehicle": self._vehicle(now),
            "arm": self._arm(now),
            "mission": self._mission(now),
            "lease": {
                "holder": self.lease.holder,
                "epoch": self.lease.epoch,
                "previous": self.lease.previous,
                "reason": self.lease.reason,
                "since_ns": self.lease.since_ns,
                "mine": bool(self.lease.holder) and self.lease.holder == self.station,
            },
            "teleop": self._teleop(),
            "stations": sorted(
                s for s, (_m, t) in self.stations.items() if now - t <= STATION_STALE_S
            ),
            "cameras": [
                {
                    "name": c,
                    "fps": round(self.frames.get(c, {}).get("fps", 0.0), 1),
                    "frames": int(self.frames.get(c, {}).get("frames", 0)),
                    "age_s": _round(now - self.frames[c]["t"]) if c in self.frames else None,
                    "video": now - self.video_t.get(c, -1e9) <= VIDEO_STALE_S,
                }
                for c in self.cameras
            ],
            "alerts": [a.as_dict() for a in reversed(self.alerts)],
            "version": self.version,
        }

    def _vehicle(self, now: float) -> dict[str, Any] | None:
        v = self.vehicle
        if v is None or self.vehicle_t is None:
            return None
        heading = v.heading_rad
        return {
            "age_s": _round(now - self.vehicle_t),
            "stale": now - self.vehicle_t > TELEMETRY_STALE_S,
            "link": v.link,
            "armed": v.armed,
            "mode": v.mode,
            "depth_m": _round(v.depth_m),
            "altitude_m": _round(v.altitude_m) if v.altitude_valid else None,
            "heading_deg": _round(math.degrees(heading), 1) if heading is not None else None,
            "depth_target_m": _round(v.depth_target_m),
            "battery_v": _round(v.battery_voltage_v),
            "failsafe": list(v.failsafe),
            "leak": v.leak,
            "motion": v.motion,
            "manual_sent": list(v.manual_sent),
        }

    def _arm(self, now: float) -> dict[str, Any] | None:
        a = self.arm
        if a is None or self.arm_t is None:
            return None
        return {
            "age_s": _round(now - self.arm_t),
            "motion": a.motion,
            "link": a.link,
            "tip_m": _vec(a.tip_estimate_m),
            "target_m": _vec(a.target_m),
            "pressures_kpa": [round(p / 1e3, 1) for p in a.measured_pa],
            "differential_kpa": [round(p / 1e3, 1) for p in a.differential_pa],
            "gripper": a.gripper,
            "faults": list(a.faults),
            "refuse_reason": a.refuse_reason,
        }

    def _mission(self, now: float) -> dict[str, Any] | None:
        m = self.mission
        if m is None or self.mission_t is None:
            return None
        c = m.counts
        return {
            "age_s": _round(now - self.mission_t),
            "state": m.state,
            "mission": m.mission,
            "outcome": m.outcome,
            "paused": m.paused,
            "detail": m.detail,
            "counts": {
                "seen": c.seen,
                "attempts": c.attempts,
                "picked": c.picked,
                "placed": c.placed,
            },
            "elapsed_s": _round(m.elapsed_s, 1),
        }

    def _teleop(self) -> dict[str, Any] | None:
        s = self.me
        if s is None:
            return None
        return {
            "mode": s.mode,
            "input": s.input,
            "input_name": s.input_name,
            "input_connected": s.input_connected,
            "recentre_required": s.recentre_required,
            "gain": s.gain,
            "camera": s.camera,
            "manual": list(s.manual),
            "arm_target_m": _vec(s.arm_target_m),
            "arm_target_clamped": s.arm_target_clamped,
            "gripper": s.gripper,
            "holds_lease": s.holds_lease,
            "last_action": s.last_action,
            "last_error": s.last_error,
        }
