"""Messages every service uses: health, logs, the sim clock, command replies."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from shared.messages.base import Message, StampNs

HealthState = Literal["starting", "ok", "degraded", "error", "stopping"]


class Health(Message):
    """A service's health, published at 1 Hz on ``<service>/health``."""

    service: str
    state: HealthState
    pid: int = 0
    uptime_s: float = 0.0
    last_error: str = ""
    counters: dict[str, int] = {}
    # Free-form numeric figures (rates, lags) that the service wants to show in `status`.
    figures: dict[str, float] = {}


class Clock(Message):
    """The simulated clock (like ROS /clock): all services follow it when in sim time.

    ``stamp_ns`` is the simulated time; ``speed`` the requested real-time factor (a ceiling
    in lockstep; 0 there means as fast as the slowest participant allows).
    """

    __schema__ = "seapick.Clock"
    speed: Annotated[float, msgspec.Meta(ge=0)] = 1.0
    paused: bool = False
    # paced: time waits for the slowest service (each acknowledges the ticks it handled on
    # ``sim/clock/ack``), so a starved process is never left far behind
    paced: bool = False
    # lockstep: time is ``tick`` x the tick length and moves on only when every participant
    # of ``phase`` has acknowledged its work for the tick (docs/architecture.md, "Sim time")
    lockstep: bool = False
    tick: Annotated[int, msgspec.Meta(ge=0)] = 0
    tick_ns: Annotated[int, msgspec.Meta(ge=0)] = 0  # the tick's length: tick k is at t0 + k x it
    phase: Literal["sim", "service"] = "sim"
    # lockstep's first tick goes to one participant at a time (``only``), so that what one
    # publishes at its start reaches exactly those that started before it, in every run
    only: str = ""


class ClockAck(Message):
    """A service's loop has handled the clock up to ``stamp_ns`` (paced), or has done all its
    work for ``tick`` of ``phase`` (lockstep)."""

    __schema__ = "seapick.ClockAck"
    instance: Annotated[str, msgspec.Meta(min_length=1, max_length=200)]
    tick: Annotated[int, msgspec.Meta(ge=0)] = 0
    phase: Literal["sim", "service"] = "sim"


#: Bounds of one ``launcher/history`` answer (docs/logging.md, "What a history request returns").
HISTORY_MAX_SAMPLES = 5_000  # samples in one answer
HISTORY_MAX_BYTES = 8 << 20  # B of kept payloads in one answer (8 MiB)


class HistoryRequest(Message):
    """Ask the launcher (``launcher/history``) for the samples it kept that arrived after
    ``since_ns`` and up to ``until_ns`` (wall clock ns; 0: up to now): a restarted logger
    fetches what it missed while it was down.

    One answer holds at most ``max_samples`` samples and ``max_bytes`` bytes of payloads (both
    bounded by ``HISTORY_MAX_*``) and spans at most what the launcher keeps (``history_s`` of
    the launch file, <= 600 s). A longer answer is cut, never silently: its last reply has
    ``more = true``, and asking again with ``since_ns`` = that reply's ``log_time_ns`` gives the
    rest (``shared.runtime.history.fetch`` does so).
    """

    since_ns: Annotated[int, msgspec.Meta(ge=0)]
    until_ns: Annotated[int, msgspec.Meta(ge=0)] = 0
    max_samples: Annotated[int, msgspec.Meta(ge=1, le=HISTORY_MAX_SAMPLES)] = HISTORY_MAX_SAMPLES
    max_bytes: Annotated[int, msgspec.Meta(ge=1, le=HISTORY_MAX_BYTES)] = HISTORY_MAX_BYTES


class HistorySample(Message):
    """One kept sample as it came (one reply each): its key, Zenoh encoding, payload text
    and when the launcher received it (``log_time_ns``, wall clock). ``more``: the answer was
    cut after this sample (at ``max_samples`` / ``max_bytes``); ask again from its
    ``log_time_ns`` for the rest."""

    key: str
    encoding: str
    payload: str
    log_time_ns: Annotated[int, msgspec.Meta(ge=0)]
    more: bool = False


class Empty(Message):
    """A request or reply with nothing but a stamp."""


class Accepted(Message):
    """The positive answer to a command. Rejections are sent as Zenoh reply errors."""

    detail: str = ""


class CommandError(msgspec.Struct, kw_only=True):
    """The payload of an error reply: why a command was rejected or could not be decoded."""

    __schema__ = "seapick.CommandError"
    reason: str
    code: Literal["rejected", "invalid", "timeout", "unavailable", "internal"] = "rejected"
    stamp_ns: StampNs = 0
    # lockstep sim: the replier's step (hex; an error reply carries no attachment), so the
    # requester takes the answer at a fixed step whichever process ran first
    origin: str = ""
