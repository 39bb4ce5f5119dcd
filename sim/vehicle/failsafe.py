"""The simulated ArduSub's failsafes (pure), after ArduSub's failsafe.cpp.

- GCS (FS_GCS_ENABLE 0 off, 1 warn, 2 disarm, 3 depth hold, 4 surface; FS_GCS_TIMEOUT): only
  once a heartbeat (or MANUAL_CONTROL) from MAV_GCS_SYSID was seen, acts once while armed,
  warns "MYGCS: <id>, heartbeat lost" every 30 s, clears when the GCS is back.
- Leak (FS_LEAK_ENABLE 0 off, 1 warn, 2 surface): "Leak Detected" every 20 s while wet.
- Depth sensor: "Depth sensor error!" and MANUAL from a depth or position mode.
- Pilot input (FS_PILOT_INPUT, FS_PILOT_TIMEOUT): real hardware only; SITL never runs it, so
  the simulator runs it only when asked (``enabled``).
Any triggered failsafe makes HEARTBEAT's system_status MAV_STATE_CRITICAL.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sim.vehicle.modes import ALT_HOLD, MANUAL, NEEDS_POSITION, SEV_CRITICAL, SEV_WARNING, SURFACE

if TYPE_CHECKING:
    from sim.vehicle.autopilot import Autopilot

LEAK_WARN_S = 20.0
GCS_WARN_S = 30.0


class Failsafes:
    def __init__(self, pilot_input_enabled: bool = False) -> None:
        self.pilot_input_enabled = pilot_input_enabled
        self.gcs = False
        self.leak = False
        self.pilot_input = False
        self.sensor_health = False
        self._last_gcs_warn = -1e18
        self._last_leak_warn = -1e18

    def triggered(self) -> list[str]:
        return [n for n in ("gcs", "leak", "pilot_input", "sensor_health") if getattr(self, n)]

    def check(self, ap: Autopilot) -> None:
        self._depth_sensor(ap)
        self._leak(ap)
        self._gcs(ap)
        if self.pilot_input_enabled:
            self._pilot_input(ap)

    def _depth_sensor(self, ap: Autopilot) -> None:
        if ap.depth_sensor_ok():
            self.sensor_health = False
            return
        if self.sensor_health:
            return
        self.sensor_health = True
        ap.text(SEV_CRITICAL, "Depth sensor error!")
        if ap.mode in (ALT_HOLD, SURFACE) or ap.mode in NEEDS_POSITION:
            ap.set_mode(MANUAL)

    def _leak(self, ap: Autopilot) -> None:
        action = ap.p["FS_LEAK_ENABLE"]
        if not ap.leak or action == 0:
            self.leak = False
            return
        if ap.t > self._last_leak_warn + LEAK_WARN_S:
            self._last_leak_warn = ap.t
            ap.text(SEV_CRITICAL, "Leak Detected")
        if self.leak:
            return
        self.leak = True
        if action == 2 and ap.armed:
            ap.set_mode(SURFACE)

    def _gcs(self, ap: Autopilot) -> None:
        action = ap.p["FS_GCS_ENABLE"]
        if action == 0 or ap.gcs_last_seen is None:
            return
        if ap.t - ap.gcs_last_seen < max(ap.p["FS_GCS_TIMEOUT"], 0.0):
            self.gcs = False
            return
        if ap.t - self._last_gcs_warn > GCS_WARN_S:
            self._last_gcs_warn = ap.t
            ap.text(SEV_WARNING, f"MYGCS: {ap.gcs_sysid()}, heartbeat lost")
        if self.gcs or not ap.armed:
            return
        self.gcs = True
        # 1 warn only; 2 disarm; 3 depth hold and 4 surface, disarming if that mode fails
        hold_or_surface = {3: ALT_HOLD, 4: SURFACE}.get(int(action))
        if action == 2 or (hold_or_surface is not None and not ap.set_mode(hold_or_surface)):
            ap.disarm()

    def _pilot_input(self, ap: Autopilot) -> None:
        action = ap.p["FS_PILOT_INPUT"]
        if action == 0 or ap.t < ap.pilot_last_input + ap.p["FS_PILOT_TIMEOUT"]:
            self.pilot_input = False
            return
        if self.pilot_input:
            return
        self.pilot_input = True
        ap.text(SEV_CRITICAL, "Lost manual control")
        ap.rc.neutral()
        if action == 2:
            ap.disarm()
