"""Helpers: real MAVLink frames as the autopilot (sysid 1, compid 1) would send them."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle.link import Codec

ALT_HOLD, MANUAL, SURFACE, STABILIZE = 2, 19, 9, 0


class Autopilot:
    """Encodes messages from a system/component and parses them back (header and all)."""

    def __init__(self, sysid: int = 1, compid: int = 1) -> None:
        self.tx = Codec(sysid, compid)
        self.rx = Codec(255, 190)

    def frame(self, msg: Any) -> bytes:
        return self.tx.encode(msg)

    def parsed(self, msg: Any) -> Any:
        (out,) = self.rx.decode(self.frame(msg))
        return out

    def heartbeat(self, armed: bool = False, mode: int = MANUAL, status: int = 3) -> Any:
        base = 81 | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return self.parsed(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_SUBMARINE,
                mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                base,
                mode,
                status,
                3,
            )
        )

    def ack(self, command: int, result: int = 0, target_system: int = 255) -> Any:
        return self.parsed(
            mavlink.MAVLink_command_ack_message(command, result, 0, 0, target_system, 190)
        )

    def depth(self, depth_m: float, boot_ms: int = 1000) -> Any:
        return self.parsed(
            mavlink.MAVLink_global_position_int_message(
                boot_ms, 0, 0, 0, int(-depth_m * 1000), 0, 0, 0, 0xFFFF
            )
        )

    def attitude(
        self, yaw: float, boot_ms: int = 1000, roll: float = 0.0, pitch: float = 0.0
    ) -> Any:
        return self.parsed(
            mavlink.MAVLink_attitude_message(boot_ms, roll, pitch, yaw, 0.0, 0.0, 0.0)
        )

    def local(self, x: float, y: float, z: float = 0.0, vx: float = 0.0, vy: float = 0.0) -> Any:
        return self.parsed(mavlink.MAVLink_local_position_ned_message(1000, x, y, z, vx, vy, 0.0))

    def distance(
        self, cm: int, orientation: int = 25, lo: int = 30, hi: int = 5000, quality: int = 0
    ) -> Any:
        return self.parsed(
            mavlink.MAVLink_distance_sensor_message(
                1000, lo, hi, cm, 1, 0, orientation, 0, 0.0, 0.0, (0, 0, 0, 0), quality
            )
        )

    def text(self, text: str, severity: int = 2) -> Any:
        return self.parsed(mavlink.MAVLink_statustext_message(severity, text.encode()))

    def param(self, name: str, value: float) -> Any:
        return self.parsed(mavlink.MAVLink_param_value_message(name.encode(), value, 9, 100, 0))
