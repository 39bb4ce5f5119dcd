"""Test-only message types and topics (not part of seapick's table)."""

from __future__ import annotations

from shared.messages import Accepted, Message
from shared.topics import Topic


class Ping(Message):
    __schema__ = "seapick_test.Ping"
    text: str = ""


class Tick(Message):
    __schema__ = "seapick_test.Tick"
    n: int


PING = Topic("pinger/ping", Ping, kind="command", qos="command", reply=Accepted)
TICKS = Topic("pinger/ticks", Tick, qos="telemetry")


class Report(Message):
    __schema__ = "seapick_test.Report"
    ticks: int
    last_tick: int
    reply: str


REPORT = Topic("listener/report", Report, qos="telemetry")
