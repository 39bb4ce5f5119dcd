"""The simulated autopilot's parameters: ArduSub's names, defaults and MAVLink types (pure).

Only the parameters the simulator acts on are listed. Like ArduPilot, a PARAM_SET stores any
finite value without range checks (each use constrains it) and values survive an autopilot
reboot. ArduSub 4.7 renamed SYSID_THISMAV/SYSID_MYGCS to MAV_SYSID/MAV_GCS_SYSID: the new
names are listed, the old ones are read and set as aliases.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

# MAV_PARAM_TYPE
INT8, INT16, INT32, REAL32 = 2, 4, 6, 9


@dataclass(frozen=True)
class ApParam:
    name: str
    default: float
    type: int
    help: str


_TABLE: tuple[ApParam, ...] = (
    ApParam("MAV_SYSID", 1, INT16, "this vehicle's MAVLink system id"),
    ApParam(
        "MAV_GCS_SYSID", 255, INT16, "the GCS system id: its HEARTBEAT and MANUAL_CONTROL count"
    ),
    ApParam(
        "FS_GCS_ENABLE", 2, INT8, "GCS failsafe: 0 off, 1 warn, 2 disarm, 3 depth hold, 4 surface"
    ),
    ApParam("FS_GCS_TIMEOUT", 5.0, REAL32, "s without a GCS heartbeat before the GCS failsafe"),
    ApParam("FS_LEAK_ENABLE", 1, INT8, "leak failsafe: 0 off, 1 warn, 2 surface"),
    ApParam(
        "FS_PILOT_INPUT", 2, INT8, "pilot input failsafe: 0 off, 1 warn, 2 disarm (not in SITL)"
    ),
    ApParam("FS_PILOT_TIMEOUT", 3.0, REAL32, "s without pilot input before the pilot failsafe"),
    ApParam("ARMING_CHECK", 1, INT32, "pre-arm checks: 0 none, else all"),
    ApParam("JS_GAIN_DEFAULT", 0.5, REAL32, "joystick gain at boot"),
    ApParam("JS_GAIN_MAX", 1.0, REAL32, "maximum joystick gain"),
    ApParam("JS_GAIN_MIN", 0.25, REAL32, "minimum joystick gain"),
    ApParam("JS_GAIN_STEPS", 4, INT8, "joystick gain steps"),
    ApParam("JS_THR_GAIN", 1.0, REAL32, "throttle gain, times the joystick gain"),
    ApParam("RC_OVERRIDE_TIME", 3.0, REAL32, "s a MANUAL_CONTROL input holds before neutral"),
    ApParam(
        "PILOT_SPEED_UP", 200, INT16, "cm/s, maximum climb rate (SITL's sub.parm; 500 built in)"
    ),
    ApParam("PILOT_SPEED_DN", 0, INT16, "cm/s, maximum pilot descent rate (0: PILOT_SPEED_UP)"),
    ApParam(
        "PILOT_ACCEL_Z", 200, INT16, "cm/s/s, vertical acceleration (SITL's sub.parm; 100 built in)"
    ),
    ApParam("THR_DZ", 100, INT16, "PWM deadzone around mid throttle in depth hold"),
    ApParam("SURFACE_DEPTH", -10.0, REAL32, "cm, depth reading at which the vehicle is surfaced"),
    ApParam("SURFACE_MAX_THR", 0.1, REAL32, "upward throttle limit at the surface"),
    ApParam("SURFTRAK_DEPTH", -50.0, REAL32, "cm, SURFTRAK keeps the vehicle below this depth"),
    ApParam("WPNAV_SPEED_UP", 250.0, REAL32, "cm/s, SURFACE mode climb rate"),
    ApParam("WPNAV_SPEED", 100.0, REAL32, "cm/s, horizontal speed in GUIDED"),
    ApParam("ACRO_YAW_P", 3.375, REAL32, "pilot yaw rate: 45 deg/s per unit at full stick"),
    ApParam("PSC_POSZ_P", 3.0, REAL32, "depth: position to climb-rate gain (1/s; sub.parm)"),
    ApParam("PSC_VELZ_P", 3.0, REAL32, "depth: climb-rate error to throttle gain"),
    ApParam("PSC_VELZ_I", 1.5, REAL32, "depth: climb-rate integral gain"),
    ApParam("PSC_POSXY_P", 1.0, REAL32, "position hold: position to velocity gain (1/s)"),
    ApParam("PSC_VELXY_P", 2.0, REAL32, "position hold: velocity error to thrust gain"),
    ApParam("PSC_VELXY_I", 0.5, REAL32, "position hold: velocity integral gain"),
    ApParam("ATC_ANG_YAW_P", 6.0, REAL32, "heading: angle to yaw-rate gain (1/s)"),
    ApParam("ATC_RAT_YAW_P", 0.18, REAL32, "heading: yaw-rate error to yaw output gain"),
    ApParam("ATC_RAT_YAW_I", 0.018, REAL32, "heading: yaw-rate integral gain"),
    ApParam("ATC_RAT_YAW_IMAX", 0.222, REAL32, "heading: yaw-rate integrator limit"),
    ApParam("ATC_SLEW_YAW", 6000.0, REAL32, "cdeg/s, heading target slew rate limit"),
    ApParam("ATC_ACCEL_Y_MAX", 110000.0, REAL32, "cdeg/s/s, yaw acceleration limit"),
    ApParam("ATC_INPUT_TC", 0.15, REAL32, "s, attitude input time constant"),
    ApParam("ATC_RAT_YAW_FLTT", 5.0, REAL32, "Hz, low-pass on the yaw-rate target"),
    ApParam("ATC_RATE_Y_MAX", 180.0, REAL32, "deg/s, yaw rate limit of pilot and ACRO input"),
    ApParam(
        "BARO_SPECIFIC_GR", 1.025, REAL32, "water specific gravity for depth (1.0 fresh, 1.025 sea)"
    ),
    ApParam("BATT_CAPACITY", 9000, INT32, "mAh, battery capacity"),
    ApParam("BATT_ARM_VOLT", 0.0, REAL32, "V, minimum voltage to arm (0: no check)"),
    ApParam("FRAME_CONFIG", 1, INT8, "frame: 1 vectored (6 thrusters)"),
)
ALIASES: Mapping[str, str] = {"SYSID_THISMAV": "MAV_SYSID", "SYSID_MYGCS": "MAV_GCS_SYSID"}


class ParamStore:
    """Values by name; ``changed`` counts sets (the sim logs them)."""

    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self.table = _TABLE
        self._index = {p.name: i for i, p in enumerate(_TABLE)}
        self._values = {p.name: float(p.default) for p in _TABLE}
        self.values: Mapping[str, float] = self._values  # by canonical name: fast reads
        for name, value in (overrides or {}).items():
            if not self.set(name, value):
                raise KeyError(
                    f"unknown ArduSub parameter {name!r} (known: {', '.join(self.names())})"
                )

    def names(self) -> list[str]:
        return [p.name for p in self.table]

    def canonical(self, name: str) -> str | None:
        name = ALIASES.get(name, name)
        return name if name in self._index else None

    def __getitem__(self, name: str) -> float:
        return self._values[ALIASES.get(name, name)]

    def get(self, name: str) -> float | None:
        key = self.canonical(name)
        return None if key is None else self._values[key]

    def index(self, name: str) -> int:
        return self._index[ALIASES.get(name, name)]

    def type_of(self, name: str) -> int:
        return self.table[self.index(name)].type

    def set(self, name: str, value: float) -> bool:
        """Store a value (integers are rounded, as ArduPilot casts them); False if unknown or
        not finite."""
        key = self.canonical(name)
        if key is None or not math.isfinite(value):
            return False
        kind = self.table[self._index[key]].type
        self._values[key] = float(round(value)) if kind != REAL32 else float(value)
        return True

    def __iter__(self) -> Iterator[tuple[int, ApParam, float]]:
        for i, p in enumerate(self.table):
            yield i, p, self._values[p.name]

    def __len__(self) -> int:
        return len(self.table)


def check_ardusub_params(overrides: Mapping[str, object]) -> str | None:
    """For the launch-file check: the reason ``overrides`` would not boot, or None."""
    for name, value in overrides.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"ArduSub parameter {name} must be a number, got {value!r}"
    try:
        ParamStore(overrides)  # type: ignore[arg-type]
    except KeyError as exc:
        return str(exc.args[0])
    return None
