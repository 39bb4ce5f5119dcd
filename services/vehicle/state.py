"""What the service knows of the vehicle: the autopilot's latest reports, the link monitor and
the failsafes. Pure: every method takes ``now`` (service clock, s); nothing here does I/O."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from services.vehicle import ardusub
from shared.messages.vehicle import LinkState, VehicleTelemetry

G_M_S2 = 9.80665
FAST_STALE_S = 1.0  # ATTITUDE, GLOBAL_POSITION_INT, DISTANCE_SENSOR: streamed at >= 4 Hz
SLOW_STALE_S = 5.0  # SYS_STATUS, SCALED_PRESSURE2
FAILSAFE_GRACE_S = 2.0  # a failsafe text counts before the next HEARTBEAT says CRITICAL
LEAK_HOLD_S = 2 * ardusub.LEAK_REPEAT_S + 5.0
REBOOT_BACKSTEP_MS = 500  # time_boot_ms going back more than this: the autopilot restarted
CRITICAL_STATES = frozenset({5, 6})  # MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY


def finite(value: float | None) -> float | None:
    """``value`` as a float, or None when missing or not finite (telemetry never carries NaN)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def wrap_2pi(angle: float) -> float:
    return angle % (2 * math.pi)


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class LinkMonitor:
    """Autopilot HEARTBEATs -> waiting / connected / lost (no HEARTBEAT for ``timeout_s``)."""

    def __init__(self, timeout_s: float = 3.0) -> None:
        self.timeout_s = timeout_s
        self.last_heartbeat: float | None = None
        self.state: LinkState = "waiting"
        self.reboots = 0
        self.losses = 0
        self._boot_ms: int | None = None
        self._after_loss = False  # no uptime heard since the link was lost

    def on_heartbeat(self, now: float) -> None:
        self.last_heartbeat = now

    def on_boot_time(self, time_boot_ms: int) -> bool:
        """Track the autopilot's uptime; True when it went back (a reboot): by more than
        ``REBOOT_BACKSTEP_MS`` (a late datagram is not a reboot), or at all across a link loss
        (an autopilot that rebooted soon after its last boot is back at a smaller uptime)."""
        old = self._boot_ms
        rebooted = old is not None and (
            time_boot_ms + REBOOT_BACKSTEP_MS < old or (self._after_loss and time_boot_ms < old)
        )
        self._boot_ms = time_boot_ms
        self._after_loss = False
        if rebooted:
            self.reboots += 1
        return rebooted

    @property
    def boot_time_s(self) -> float | None:
        """The autopilot's latest uptime: vehicle time (lockstep SITL, the twin's sim clock)."""
        return None if self._boot_ms is None else self._boot_ms / 1000.0

    def age(self, now: float) -> float | None:
        return None if self.last_heartbeat is None else max(0.0, now - self.last_heartbeat)

    def update(self, now: float) -> LinkState | None:
        """The new state when it changed, else None."""
        age = self.age(now)
        if age is None:
            new: LinkState = "waiting"
        elif age <= self.timeout_s:
            new = "connected"
        else:
            new = "lost"
        if new == self.state:
            return None
        self.state = new
        if new == "lost":
            self.losses += 1
            self._after_loss = True
        return new

    @property
    def connected(self) -> bool:
        return self.state == "connected"

    def reason(self, now: float) -> str:
        """Why commands are refused now (empty when connected)."""
        age = self.age(now)
        if self.state == "connected":
            return ""
        if age is None:
            return "autopilot link lost (no HEARTBEAT heard from the autopilot yet)"
        return f"autopilot link lost (no HEARTBEAT for {age:.1f} s)"


class Failsafes:
    """Active failsafes from ArduSub's STATUSTEXTs and HEARTBEAT.system_status.

    A name is active while the vehicle reports CRITICAL (or for a short grace before its next
    HEARTBEAT); when it reports a non-critical state again the failsafes have resolved.
    """

    def __init__(self) -> None:
        self.seen: dict[str, float] = {}
        self.critical = False
        self.leak_sensor: bool | None = None  # SYS_STATUS extended health, when reported

    def on_text(self, text: str, now: float) -> str | None:
        name = ardusub.failsafe_of(text)
        if name is not None:
            self.seen[name] = now
        return name

    def on_status(self, system_status: int, now: float) -> None:
        self.critical = system_status in CRITICAL_STATES
        if not self.critical:
            self.seen = {n: t for n, t in self.seen.items() if now - t < FAILSAFE_GRACE_S}

    def active(self, now: float) -> list[str]:
        names = sorted(
            n for n, t in self.seen.items() if self.critical or now - t < FAILSAFE_GRACE_S
        )
        if self.leak_sensor and "leak" not in names:
            names = sorted([*names, "leak"])
        if self.critical and not names:
            names = ["unknown"]
        return names

    def leak(self, now: float) -> bool:
        if self.leak_sensor:
            return True
        t = self.seen.get("leak")
        return (
            t is not None
            and now - t < LEAK_HOLD_S
            and (self.critical or now - t < FAILSAFE_GRACE_S)
        )


@dataclass
class VehicleState:
    """The autopilot's latest reports, each with the service time it arrived."""

    surface_pressure_pa: float = 101325.0
    water_density_kg_m3: float = 1025.0
    local_position_timeout_s: float = 1.0
    gcs_sysid: int = 255
    link: LinkMonitor = field(default_factory=LinkMonitor)
    failsafes: Failsafes = field(default_factory=Failsafes)
    # HEARTBEAT (or an accepted COMMAND_ACK, whichever confirmed last)
    armed: bool = False
    custom_mode: int = -1
    system_status: int = 0
    # sensors: value, time received
    depth_ekf_m: float | None = None
    origin_alt_m: float | None = None  # the EKF origin's altitude (GPS_GLOBAL_ORIGIN), once known
    depth_rate_m_s: float | None = None
    depth_ekf_t: float = -math.inf
    pressure_pa: float | None = None
    water_temperature_c: float | None = None
    pressure_t: float = -math.inf
    attitude: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # roll, pitch, yaw, yaw rate
    attitude_t: float = -math.inf
    range_m: float | None = None
    range_valid: bool = False
    range_t: float = -math.inf
    range_low: bool = False  # the latest reading was below the sounder's minimum range
    distance_sensor_seen: bool = False
    # the seabed's depth as last measured (depth + a valid range): depth, time, north/east
    seabed_fix: tuple[float, float, tuple[float, float] | None] | None = None
    seabed_memory_s: float = 120.0
    seabed_memory_m: float = 3.0
    position_ned_m: tuple[float, float, float] | None = None
    velocity_ned_m_s: tuple[float, float, float] | None = None
    local_position_t: float = -math.inf
    battery: tuple[float | None, float | None, int | None] = (None, None, None)  # V, A, %
    battery_t: float = -math.inf
    text_chunks: dict[int, list[str]] = field(default_factory=dict)

    # -- derived --------------------------------------------------------------------------
    @property
    def mode(self) -> str:
        return ardusub.mode_name(self.custom_mode) if self.custom_mode >= 0 else ""

    def pressure_depth_m(self, now: float) -> float | None:
        if self.pressure_pa is None or now - self.pressure_t > SLOW_STALE_S:
            return None
        return (self.pressure_pa - self.surface_pressure_pa) / (self.water_density_kg_m3 * G_M_S2)

    def depth_m(self, now: float) -> float | None:
        if self.depth_ekf_m is not None and now - self.depth_ekf_t <= FAST_STALE_S:
            return self.depth_ekf_m
        return self.pressure_depth_m(now)

    def altitude_m(self, now: float) -> float | None:
        """The rangefinder's range when valid and fresh; below the sounder's minimum range (a
        Ping's is 0.3 m: settling to pick, landed) the remembered seabed depth less the depth."""
        if now - self.range_t > FAST_STALE_S:
            return None
        if self.range_valid:
            return self.range_m
        seabed, depth = self.remembered_seabed_m(now), self.depth_m(now)
        if self.range_low and seabed is not None and depth is not None:
            return max(seabed - depth, 0.0)
        return None

    def altitude_source(self, now: float) -> str:
        if self.altitude_m(now) is None:
            return "none"
        return "rangefinder" if self.range_valid else "seabed_memory"

    def note_seabed(self, now: float) -> None:
        """A valid range came: remember where the seabed is (depth, when, where)."""
        depth = self.depth_m(now)
        if depth is not None and self.range_m is not None:
            ne = self.position_ned_m[:2] if self.local_position_valid(now) else None
            self.seabed_fix = (depth + self.range_m, now, ne)  # type: ignore[assignment]

    def resting_on_seabed(self, now: float) -> None:
        """In contact with the seabed (the sounder sits at the frame's bottom): the remembered
        seabed is here and now, however long the vehicle stays landed."""
        depth, seabed = self.depth_m(now), self.remembered_seabed_m(now)
        if depth is not None and seabed is not None:
            ne = self.position_ned_m[:2] if self.local_position_valid(now) else None
            self.seabed_fix = (max(seabed, depth), now, ne)  # type: ignore[assignment]

    def remembered_seabed_m(self, now: float) -> float | None:
        """The last measured seabed depth, if recent (``seabed_memory_s``) and, with a local
        position, measured within ``seabed_memory_m`` of here."""
        if self.seabed_fix is None:
            return None
        depth, at, ne = self.seabed_fix
        if now - at > self.seabed_memory_s:
            return None
        if ne is not None and self.local_position_valid(now):
            assert self.position_ned_m is not None
            here = self.position_ned_m
            if math.hypot(here[0] - ne[0], here[1] - ne[1]) > self.seabed_memory_m:
                return None
        return depth

    def depth_rate(self, now: float) -> float | None:
        """Vertical speed, positive descending (GLOBAL_POSITION_INT.vz), when fresh."""
        return self.depth_rate_m_s if now - self.depth_ekf_t <= FAST_STALE_S else None

    def seabed_depth_m(self, now: float) -> float | None:
        depth, alt = self.depth_m(now), self.altitude_m(now)
        return None if depth is None or alt is None else depth + alt

    def attitude_valid(self, now: float) -> bool:
        return now - self.attitude_t <= FAST_STALE_S

    def yaw_rad(self, now: float) -> float | None:
        return self.attitude[2] if self.attitude_valid(now) else None

    def local_position_age(self, now: float) -> float | None:
        return None if self.position_ned_m is None else max(0.0, now - self.local_position_t)

    def local_position_valid(self, now: float) -> bool:
        age = self.local_position_age(now)
        return age is not None and age <= self.local_position_timeout_s

    def telemetry(self, now: float, stamp_ns: int, **service: object) -> VehicleTelemetry:
        """The telemetry message; ``service`` adds the service's own fields (holds, motion)."""
        roll, pitch, yaw, yaw_rate = self.attitude
        att_ok = self.attitude_valid(now)
        lp_ok = self.local_position_valid(now)
        volts, amps, pct = (
            self.battery if now - self.battery_t <= SLOW_STALE_S else (None, None, None)
        )
        alt = self.altitude_m(now)
        fresh_rate = self.depth_rate(now)
        return VehicleTelemetry(
            stamp_ns=stamp_ns,
            link=self.link.state,
            heartbeat_age_s=self.link.age(now),
            autopilot_reboots=self.link.reboots,
            boot_time_s=self.link.boot_time_s,
            armed=self.armed,
            mode=self.mode,
            custom_mode=self.custom_mode,
            system_status=ardusub.state_name(self.system_status),
            failsafe=self.failsafes.active(now),
            leak=self.failsafes.leak(now),
            depth_m=self.depth_m(now),
            depth_rate_m_s=fresh_rate,
            pressure_pa=self.pressure_pa if now - self.pressure_t <= SLOW_STALE_S else None,
            pressure_depth_m=self.pressure_depth_m(now),
            water_temperature_c=self.water_temperature_c
            if now - self.pressure_t <= SLOW_STALE_S
            else None,
            altitude_m=alt,
            altitude_valid=alt is not None,
            altitude_source=self.altitude_source(now),
            seabed_depth_m=self.seabed_depth_m(now),
            attitude_valid=att_ok,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            heading_rad=wrap_2pi(yaw) if att_ok else None,
            yaw_rate_rad_s=yaw_rate,
            local_position_valid=lp_ok,
            local_position_age_s=self.local_position_age(now),
            position_ned_m=self.position_ned_m,
            velocity_ned_m_s=self.velocity_ned_m_s,
            battery_voltage_v=volts,
            battery_current_a=amps,
            battery_remaining_pct=pct,
            **service,
        )  # type: ignore[arg-type]
