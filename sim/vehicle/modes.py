"""ArduSub's mode numbers (ArduSub/mode.h) and the MAVLink enum values the simulator's core uses.

Kept apart from pymavlink so the pure core (autopilot.py, failsafe.py) imports no transport.
"""

from __future__ import annotations

MODES: dict[str, int] = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "CIRCLE": 7,
    "SURFACE": 9,
    "POSHOLD": 16,
    "MANUAL": 19,
    "MOTOR_DETECT": 20,
    "SURFTRAK": 21,
}
MODE_NAMES: dict[int, str] = {v: k for k, v in MODES.items()}
(
    STABILIZE,
    ACRO,
    ALT_HOLD,
    AUTO,
    GUIDED,
    CIRCLE,
    SURFACE,
    POSHOLD,
    MANUAL,
    MOTOR_DETECT,
    SURFTRAK,
) = (0, 1, 2, 3, 4, 7, 9, 16, 19, 20, 21)
NEEDS_DEPTH = frozenset({ALT_HOLD, AUTO, GUIDED, CIRCLE, SURFACE, POSHOLD, SURFTRAK})
NEEDS_POSITION = frozenset({AUTO, GUIDED, CIRCLE, POSHOLD})  # requires_GPS() in mode.h
GUIDED_BASE_MODE = frozenset({AUTO, GUIDED, CIRCLE, POSHOLD})  # HEARTBEAT base_mode GUIDED flag
DISPLAY_NAMES = {MOTOR_DETECT: "MOTORDETECT"}  # the name ArduSub prints in STATUSTEXT

# MAV_RESULT
ACCEPTED, DENIED, UNSUPPORTED, FAILED = 0, 2, 3, 4
# MAV_SEVERITY
SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6
# MAV_STATE
STATE_STANDBY, STATE_ACTIVE, STATE_CRITICAL = 3, 4, 5
# MAV_MODE_FLAG
FLAG_CUSTOM, FLAG_GUIDED, FLAG_STABILIZE, FLAG_MANUAL, FLAG_ARMED = 1, 8, 16, 64, 128
