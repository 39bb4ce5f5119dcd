"""Which telemetry a MAVLink channel gets, and when (pure).

Like ArduPilot, each channel has stream groups (REQUEST_DATA_STREAM sets a group's rate) and
per-message intervals (MAV_CMD_SET_MESSAGE_INTERVAL: -1 off, 0 back to the default, else the
interval in us), which win over the group's rate. ``due(t)`` lists the messages to send now and
schedules the next; a message that falls behind skips, it never bursts.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
# ArduPilot's stream groups (MAV_DATA_STREAM ids) and the messages of each that we send.
GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: (
        M.MAVLINK_MSG_ID_SCALED_PRESSURE,
        M.MAVLINK_MSG_ID_SCALED_PRESSURE2,
    ),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (M.MAVLINK_MSG_ID_SYS_STATUS,),
    M.MAV_DATA_STREAM_RC_CHANNELS: (
        M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
        M.MAVLINK_MSG_ID_RC_CHANNELS,
    ),
    M.MAV_DATA_STREAM_POSITION: (
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_SYSTEM_TIME,
        M.MAVLINK_MSG_ID_BATTERY_STATUS,
        M.MAVLINK_MSG_ID_DISTANCE_SENSOR,
        M.MAVLINK_MSG_ID_RANGEFINDER,
    ),
}
# The rates a channel starts with (Hz): enough for a GCS to show the vehicle without asking.
DEFAULT_GROUP_HZ: dict[int, float] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: 2.0,
    M.MAV_DATA_STREAM_EXTENDED_STATUS: 2.0,
    M.MAV_DATA_STREAM_RC_CHANNELS: 0.0,
    M.MAV_DATA_STREAM_POSITION: 3.0,
    M.MAV_DATA_STREAM_EXTRA1: 10.0,
    M.MAV_DATA_STREAM_EXTRA2: 10.0,
    M.MAV_DATA_STREAM_EXTRA3: 3.0,
}
HEARTBEAT_S = 1.0
MIN_INTERVAL_S = 0.002  # requests faster than 500 Hz get 500 Hz
_GROUP_OF = {mid: g for g, mids in GROUPS.items() for mid in mids}
STREAMABLE = frozenset((*_GROUP_OF, M.MAVLINK_MSG_ID_HEARTBEAT))


class StreamSchedule:
    def __init__(self) -> None:
        self.group_hz = dict(DEFAULT_GROUP_HZ)
        self.overrides: dict[int, float | None] = {}  # msgid -> interval s (None: off)
        self._next: dict[int, float] = {}
        self._intervals: dict[int, float] = {}
        self._rebuild()

    def default_interval(self, msgid: int) -> float | None:
        if msgid == M.MAVLINK_MSG_ID_HEARTBEAT:
            return HEARTBEAT_S
        hz = self.group_hz.get(_GROUP_OF[msgid], 0.0)
        return max(1.0 / hz, MIN_INTERVAL_S) if hz > 0 else None

    def interval_s(self, msgid: int) -> float | None:
        """The present interval of a message (None: not sent)."""
        return self._intervals.get(msgid)

    def set_interval_us(self, msgid: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL; False for a message we cannot stream."""
        if msgid not in STREAMABLE:
            return False
        if interval_us == 0:
            self.overrides.pop(msgid, None)
        elif interval_us < 0:
            self.overrides[msgid] = None
        else:
            self.overrides[msgid] = max(interval_us / 1e6, MIN_INTERVAL_S)
        self._next.pop(msgid, None)  # a new interval starts now
        self._rebuild()
        return True

    def set_group_hz(self, stream_id: int, hz: float) -> None:
        """REQUEST_DATA_STREAM (stream 0: every group)."""
        groups = list(GROUPS) if stream_id == M.MAV_DATA_STREAM_ALL else [stream_id]
        for g in groups:
            if g in GROUPS:
                self.group_hz[g] = max(hz, 0.0)
                for mid in GROUPS[g]:
                    self._next.pop(mid, None)
        self._rebuild()

    def _rebuild(self) -> None:
        out = {}
        for mid in STREAMABLE:
            iv = self.overrides[mid] if mid in self.overrides else self.default_interval(mid)
            if iv is not None:
                out[mid] = iv
        self._intervals = out

    def due(self, t: float) -> list[int]:
        out = []
        nxt = self._next
        for mid, iv in self._intervals.items():
            when = nxt.get(mid)
            if when is None or t >= when:
                out.append(mid)
                when = t if when is None else when
                nxt[mid] = when + iv if when + iv > t else t + iv
        return out
