"""ArduSub's modes (shared.ardusub: mode.h) by name and the MAVLink enum values the simulator's
core uses.

Kept apart from pymavlink so the pure core (autopilot.py, failsafe.py) imports no transport.
"""

from __future__ import annotations

from shared.ardusub import MODE_NAMES as MODE_NAMES
from shared.ardusub import MODES

STABILIZE, ACRO, ALT_HOLD, AUTO, GUIDED = (
    MODES[m] for m in ("STABILIZE", "ACRO", "ALT_HOLD", "AUTO", "GUIDED")
)
CIRCLE, SURFACE, POSHOLD, MANUAL = (MODES[m] for m in ("CIRCLE", "SURFACE", "POSHOLD", "MANUAL"))
MOTOR_DETECT, SURFTRAK = MODES["MOTOR_DETECT"], MODES["SURFTRAK"]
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
