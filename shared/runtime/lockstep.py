"""A lockstep participant: one component's side of the lockstep sim clock.

The clock (sim/clock) publishes tick k twice, first for the ``sim`` phase (the twins), then for
the ``service`` phase (everything else), and moves on only when every participant of the phase
has acknowledged it. A participant handles its tick as one step, on its own loop:

1. time becomes t_k (no extrapolation: between ticks time stands still);
2. the file descriptors the component reads (``loop.add_reader``: MAVLink, serial) are polled
   and their readers called: the other phase is idle, so whatever it sent is all there;
3. bus inputs published at an earlier (tick, phase) are delivered, in a fixed order
   (tick, phase, sender, sequence), never in the order they happened to arrive;
4. timers due by t_k fire;
5. the loop runs until it is idle: no ready callback, no executor job in flight;
6. it acknowledges (tick, phase). What it published on the way carries (tick, phase) as a
   Zenoh attachment, so its receivers deliver it at their next step, whoever runs first.

A component's code does not change: ``clock.sleep``/``every``, ``bus.subscribe``,
``run_in_executor`` and ``add_reader`` keep their meaning; the participant only decides when
each happens.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import heapq
import logging
import os
import select
import struct
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

log = logging.getLogger("seapick.lockstep")

PHASES = ("sim", "service")
LOCKSTEP_EPOCH_NS = 1_767_225_600 * 1_000_000_000  # 2026-01-01T00:00:00Z: sim time's start
TIMER_SLACK_NS = 1_000  # a timer due within 1 us of a tick is due at it (float seconds round)
PHASE_INDEX = {name: i for i, name in enumerate(PHASES)}
MAX_SETTLE_ROUNDS = 100_000  # a component that never goes idle still lets time on (logged)
MAX_READS_PER_STEP = 64  # per descriptor: a peer cannot hold one step forever
# SEAPICK_LOCKSTEP_TRACE=1: every step logged (tick, inputs, timers, reads, rounds), to diff
# two runs of a dive that should be the same
TRACE = os.environ.get("SEAPICK_LOCKSTEP_TRACE", "") not in ("", "0")
_STAMP = struct.Struct("<QB")  # the sender's tick and phase (then its name): the attachment


ENV_PARTICIPANTS = "SEAPICK_LOCKSTEP_PARTICIPANTS"
ENV_EPOCH = "SEAPICK_SIM_EPOCH_NS"  # set by the launcher: the sim time of tick 0


def parse_participants(text: str) -> dict[str, str]:
    """``"sim:sim.vehicle,service:vehicle"`` -> {instance: phase}."""
    out: dict[str, str] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        phase, sep, instance = item.partition(":")
        if not sep or phase not in ("sim", "service") or not instance:
            raise ValueError(f"{ENV_PARTICIPANTS}: bad item {item!r} (expected PHASE:INSTANCE)")
        out[instance] = phase
    return out


def format_participants(members: Iterable[tuple[str, str]]) -> str:
    return ",".join(f"{phase}:{instance}" for instance, phase in members)


def phase_of(component_name: str) -> str:
    """The twins step first (they produce the world at t_k), the services second."""
    return "sim" if component_name.startswith("sim.") else "service"


def encode_stamp(tick: int, phase: int, sender: str) -> bytes:
    return _STAMP.pack(tick, phase) + sender.encode()


def decode_stamp(data: bytes | None) -> tuple[tuple[int, int], str] | None:
    """((tick, phase), sender), or None for a sender outside the lockstep."""
    if data is None or len(data) < _STAMP.size:
        return None
    return _STAMP.unpack_from(data), data[_STAMP.size :].decode("utf-8", "replace")


class Inbox:
    """Pure: inputs held until the step they belong to, released in a fixed order.

    ``put(stamp, sender, fn, *args, key=...)`` keeps one input (``stamp`` = the sender's (tick,
    phase), or None for a sender outside the lockstep, taken as arriving now); ``due(step)``
    returns those published before ``step`` = (tick, phase), sorted by (stamp, sender, key,
    arrival).
    """

    def __init__(self) -> None:
        self._items: list[tuple[tuple[int, int], str, str, int, Callable[..., Any], tuple]] = []
        self._seq = 0
        self.late = 0  # inputs that came after the step they belong to had begun
        self.current: tuple[int, int] = (-1, 0)  # the last step released

    def put(
        self,
        stamp: tuple[int, int] | None,
        sender: str,
        fn: Callable[..., Any],
        *args: Any,
        key: str = "",
    ) -> None:
        self._seq += 1
        if stamp is not None and stamp < self.current:
            # its step was released already: it arrived after the tick it should precede
            self.late += 1
            if TRACE:
                log.warning("late input %s from %s %s at step %s", key, sender, stamp, self.current)
        at = self.current if stamp is None else stamp
        # outside senders sort after every participant of the same step; one sender's inputs
        # by key, then as they came (a sender's keys may interleave differently from run to
        # run within a step, one key's samples keep their order)
        who = sender if stamp is not None else "\uffff"
        self._items.append((at, who, key, self._seq, fn, args))

    def due(self, step: tuple[int, int]) -> list[tuple[Callable[..., Any], tuple]]:
        self.current = step
        ready = [it for it in self._items if it[0] < step]
        if not ready:
            return []
        self._items = [it for it in self._items if it[0] >= step]
        ready.sort(key=lambda it: it[:4])
        return [(it[4], it[5]) for it in ready]

    def __len__(self) -> int:
        return len(self._items)


class Timers:
    """Pure: futures waiting for a sim time, released in (due, registration) order."""

    def __init__(self) -> None:
        self._heap: list[tuple[int, int, asyncio.Future[None]]] = []
        self._seq = 0

    def add(self, due_ns: int, fut: asyncio.Future[None]) -> None:
        self._seq += 1
        heapq.heappush(self._heap, (due_ns, self._seq, fut))

    def fire(self, now_ns: int) -> int:
        n = 0
        while self._heap and self._heap[0][0] <= now_ns + TIMER_SLACK_NS:
            _, _, fut = heapq.heappop(self._heap)
            if not fut.done():
                fut.set_result(None)
                n += 1
        return n

    def next_due_ns(self) -> int | None:
        while self._heap and self._heap[0][2].done():
            heapq.heappop(self._heap)
        return self._heap[0][0] if self._heap else None


class Participant:
    """Installs the lockstep rules on a component's loop and bus (see the module doc)."""

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        instance: str,
        phase: str,
        on_ack: Callable[[int, str], None],
    ) -> None:
        self.loop, self.instance, self.phase = loop, instance, phase
        self.phase_index = PHASE_INDEX[phase]
        self.inbox = Inbox()
        self.timers = Timers()
        self._on_ack = on_ack
        self._readers: dict[int, tuple[Callable[..., Any], tuple]] = {}
        self._jobs = 0
        self.jobs_seen = 0
        self._idle = asyncio.Event()
        self._idle.set()
        self.tick = -1  # the last tick stepped (and acknowledged once done)
        self.stamp_ns = 0
        self._stamp = encode_stamp(0, self.phase_index, instance)
        self._stepping: asyncio.Task[None] | None = None
        self._acked = -1
        self.steps = 0
        self.slow_settles = 0
        self.step_ms = 0.0  # smoothed wall time from a tick's arrival to its acknowledgement
        self.settle_rounds = 0.0  # smoothed loop rounds a step needed to go idle
        self._thread = threading.get_ident()  # the loop's
        self._started = asyncio.Event()  # the component runs: its start-up is step one's work
        self._install_loop_hooks()

    # -- what the component's code calls, unchanged --------------------------------------
    def _install_loop_hooks(self) -> None:
        loop, original = self.loop, self.loop.run_in_executor

        def run_in_executor(executor: Any, fn: Callable[..., Any], *args: Any) -> Any:
            fut = original(executor, fn, *args)
            self._jobs += 1
            self.jobs_seen += 1
            self._idle.clear()
            fut.add_done_callback(self._job_done)
            return fut

        def add_reader(fd: Any, callback: Callable[..., Any], *args: Any) -> None:
            self._readers[fd if isinstance(fd, int) else fd.fileno()] = (callback, args)

        def remove_reader(fd: Any) -> bool:
            return self._readers.pop(fd if isinstance(fd, int) else fd.fileno(), None) is not None

        loop.run_in_executor = run_in_executor  # type: ignore[method-assign]
        loop.add_reader = add_reader  # type: ignore[method-assign]
        loop.remove_reader = remove_reader  # type: ignore[method-assign]

    def _job_done(self, _fut: asyncio.Future[Any]) -> None:
        self._jobs -= 1
        if self._jobs <= 0:
            self._jobs = 0
            self._idle.set()

    def stamp(self, key: str = "") -> bytes:
        """The attachment for what this component publishes now (``key``: what, for the trace:
        a publication between steps may reach its receivers after the next tick)."""
        if TRACE and self._stepping is None and self.tick >= 0 and not key.endswith("/log"):
            log.warning("published between steps (after tick %d): %s", self.tick, key)
        if TRACE and threading.get_ident() != self._thread:
            log.warning("published off the loop's thread (tick %d): %s", self.tick, key)
        return self._stamp

    def submit(
        self, attachment: bytes | None, fn: Callable[..., Any], *args: Any, key: str = ""
    ) -> None:
        """A bus input (Zenoh's thread): held until the step it belongs to."""
        decoded = decode_stamp(attachment)
        stamp, sender = decoded if decoded is not None else (None, "")
        put = functools.partial(self.inbox.put, stamp, sender, fn, *args, key=key)
        with contextlib.suppress(RuntimeError):  # the loop closed while shutting down
            self.loop.call_soon_threadsafe(put)

    def component_started(self) -> None:
        self._started.set()

    # -- ticks ---------------------------------------------------------------------------
    def on_tick(
        self, tick: int, stamp_ns: int, phase: str, set_time: Callable[[int], None], only: str = ""
    ) -> None:
        """A tick message (on the loop). Repeats of a tick done already re-acknowledge it."""
        if phase != self.phase or (only and only != self.instance):
            return
        if tick <= self._acked:
            self._on_ack(self._acked, self.phase)  # the clock missed it, or we are new to it
            return
        if self._stepping is not None or tick <= self.tick:
            return  # still working on it
        self._stepping = self.loop.create_task(self._step(tick, stamp_ns, set_time))

    async def _step(self, tick: int, stamp_ns: int, set_time: Callable[[int], None]) -> None:
        began = time.perf_counter()
        try:
            self.tick, self.stamp_ns = tick, stamp_ns
            self._stamp = encode_stamp(tick, self.phase_index, self.instance)
            set_time(stamp_ns)
            reads = self._poll_readers()
            inputs = self.inbox.due((tick, self.phase_index))
            for fn, args in inputs:
                try:
                    fn(*args)
                except Exception:
                    log.exception("input handler failed")
            fired = self.timers.fire(stamp_ns)
            await self._started.wait()
            rounds = await self._settle()
            if TRACE:
                keys = [a[1] for _, a in inputs if len(a) > 1 and isinstance(a[1], str)]
                log.info(
                    "step %d %s: %d inputs, %d timers, %d reads, %d rounds, %d jobs seen %s",
                    tick,
                    self.phase,
                    len(inputs),
                    fired,
                    reads,
                    rounds,
                    self.jobs_seen,
                    [k.split("/", 2)[-1] for k in keys],
                )
            self.steps += 1
            self.step_ms = 0.98 * self.step_ms + 0.02 * (time.perf_counter() - began) * 1e3
            self.settle_rounds = 0.98 * self.settle_rounds + 0.02 * rounds
            self._acked = tick
            self._on_ack(tick, self.phase)
        finally:
            self._stepping = None

    def _poll_readers(self) -> int:
        calls = 0
        for _ in range(MAX_READS_PER_STEP):
            fds = list(self._readers)
            if not fds:
                return calls
            try:
                readable, _, _ = select.select(fds, [], [], 0)
            except (OSError, ValueError):  # a descriptor closed under us: find which
                readable = [fd for fd in fds if _readable(fd)]
            if not readable:
                return calls
            for fd in readable:
                entry = self._readers.get(fd)
                if entry is not None:
                    calls += 1
                    try:
                        entry[0](*entry[1])
                    except Exception:
                        log.exception("reader for fd %s failed", fd)
        return calls

    async def _settle(self) -> int:
        """Until the loop has nothing left to do for this step; returns the rounds it took."""
        ready = getattr(self.loop, "_ready", None)
        for n in range(MAX_SETTLE_ROUNDS):
            await asyncio.sleep(0)
            if self._jobs:
                await self._idle.wait()
                continue
            if ready:  # callbacks other than ours still queued
                continue
            # one more round: a callback that ran just now may have queued a reader's data
            await asyncio.sleep(0)
            if not ready and not self._jobs:
                return n + 1
        self.slow_settles += 1
        log.warning(
            "%s: still busy after %d rounds: acknowledging", self.instance, MAX_SETTLE_ROUNDS
        )


def _readable(fd: int) -> bool:
    try:
        r, _, _ = select.select([fd], [], [], 0)
    except (OSError, ValueError):
        return True  # let its reader find out that it is gone
    return bool(r)
