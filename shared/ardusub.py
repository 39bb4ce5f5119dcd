"""ArduSub's flight mode numbers (Mode::Number in ArduSub/mode.h): part of the MAVLink
contract (HEARTBEAT.custom_mode, MAV_CMD_DO_SET_MODE), spoken by the vehicle service and by
its simulated twin alike. Pure data; pymavlink's own sub table lacks MOTOR_DETECT and SURFTRAK."""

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
MODE_NAMES: dict[int, str] = {number: name for name, number in MODES.items()}
