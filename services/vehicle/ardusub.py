"""ArduSub's numbers and words, from its source (ArduSub/mode.h, failsafe.cpp) — pure data.

The mode table itself is shared.ardusub (the simulated autopilot speaks the same numbers).
"""

from __future__ import annotations

import re

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from shared.ardusub import MODE_NAMES, MODES

# Modes whose controller takes SET_POSITION_TARGET_GLOBAL_INT's z and the no-GPS attitude
# target (ModeAlthold::run_pre/control_depth; SURFTRAK derives from it).
DEPTH_HOLD_MODES = frozenset({MODES["ALT_HOLD"]})
ATTITUDE_TARGET_MODES = frozenset({MODES["ALT_HOLD"], MODES["SURFTRAK"]})

AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
GCS_COMPONENT = mavlink.MAV_COMP_ID_MISSIONPLANNER
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
FORCE_ARM_MAGIC = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2: skip checks
SET_ATTITUDE_TARGET_EXPIRY_S = 5.0  # ModeAlthold::run_pre uses the target for 5 s

# ArduSub's STATUSTEXTs that announce a failsafe (failsafe.cpp, AP_BattMonitor). The vehicle
# reports no failsafe flags over MAVLink other than HEARTBEAT.system_status = CRITICAL, so the
# names come from these texts.
FAILSAFE_TEXTS: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("leak", re.compile(r"^Leak Detected", re.I)),
    ("gcs", re.compile(r"heartbeat lost", re.I)),
    ("pilot_input", re.compile(r"^Lost manual control", re.I)),
    ("depth_sensor", re.compile(r"^Depth sensor error", re.I)),
    ("ekf", re.compile(r"^EKF bad", re.I)),
    ("crash", re.compile(r"^Crash detected", re.I)),
    ("internal_pressure", re.compile(r"^Internal pressure critical", re.I)),
    ("internal_temperature", re.compile(r"^Internal temperature critical", re.I)),
    ("battery", re.compile(r"^Battery \d+ is (low|critical)", re.I)),
)
LEAK_REPEAT_S = 20.0  # "Leak Detected" is repeated every 20 s while wet


def mode_name(custom_mode: int) -> str:
    return MODE_NAMES.get(custom_mode, f"MODE_{custom_mode}")


def mode_number(name: str) -> int:
    """The custom_mode of a mode name (case-insensitive); ValueError names the known ones."""
    number = MODES.get(name.strip().upper())
    if number is None:
        raise ValueError(f"unknown mode {name!r} (ArduSub modes: {', '.join(MODES)})")
    return number


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name.removeprefix(prefix) if entry is not None else str(value)


def result_name(result: int) -> str:
    """MAV_RESULT name, e.g. 'MAV_RESULT_DENIED'."""
    return (
        _enum_name("MAV_RESULT", result, "")
        if result in mavlink.enums["MAV_RESULT"]
        else f"MAV_RESULT {result}"
    )


def state_name(system_status: int) -> str:
    return _enum_name("MAV_STATE", system_status, "MAV_STATE_")


def severity_name(severity: int) -> str:
    return _enum_name("MAV_SEVERITY", severity, "MAV_SEVERITY_")


def command_name(command: int) -> str:
    return _enum_name("MAV_CMD", command, "MAV_CMD_")


def failsafe_of(text: str) -> str | None:
    for name, pattern in FAILSAFE_TEXTS:
        if pattern.search(text):
            return name
    return None
