"""Priority and congestion control per message class (see shared/topics/table.py)."""

from __future__ import annotations

from dataclasses import dataclass

import zenoh


@dataclass(frozen=True)
class Qos:
    priority: zenoh.Priority
    congestion_control: zenoh.CongestionControl
    express: bool


QOS: dict[str, Qos] = {
    "command": Qos(zenoh.Priority.REAL_TIME, zenoh.CongestionControl.BLOCK, True),
    "telemetry": Qos(zenoh.Priority.INTERACTIVE_HIGH, zenoh.CongestionControl.BLOCK, True),
    "log": Qos(zenoh.Priority.DATA, zenoh.CongestionControl.BLOCK, False),
    "video": Qos(zenoh.Priority.DATA_LOW, zenoh.CongestionControl.DROP, False),
    # lockstep sim: one priority, nothing dropped, nothing sent out of turn, so a message
    # published before a clock acknowledgement arrives before the clock's next tick
    "lockstep": Qos(zenoh.Priority.DATA, zenoh.CongestionControl.BLOCK, False),
}
