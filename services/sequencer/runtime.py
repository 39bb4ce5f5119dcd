"""The running mission: its state (through ``machine.transition``), counts, events, pause and
per-step timeouts on the service clock. No bus here: events and states go to callbacks.

Steps. Every building block of the API runs as a *step* (``await runtime.step(name, make)``):
it waits while the mission is paused, runs ``make()`` as a task under a timeout on the service
clock (sim time in a simulation), and, if a pause interrupts it, cancels it and runs it again
from the start on resume (steps are written to be restartable: go there, settle, reach...).
Only the outermost step restarts; nested steps simply run inside it.
"""

from __future__ import annotations

import asyncio
import contextlib
import contextvars
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

from services.sequencer.checks import MissionError
from services.sequencer.machine import FINAL, Context, TransitionRefused, transition
from shared.messages.mission import MissionCounts, MissionEvent, SearchedArea

log = logging.getLogger("seapick.sequencer")
_IN_STEP: contextvars.ContextVar[bool] = contextvars.ContextVar("in_step", default=False)


class StepTimeout(MissionError):
    """A step did not finish within its time."""


class Aborted(MissionError):
    """The mission was aborted (operator, failsafe or a safety guard)."""


@dataclass
class Record:
    """What the mission has done (the summary's raw material)."""

    counts: MissionCounts = field(default_factory=MissionCounts)
    species_placed: dict[str, int] = field(default_factory=dict)
    searched_areas: list[SearchedArea] = field(default_factory=list)
    started_s: float | None = None
    ended_s: float | None = None
    reason: str = ""
    outcome: str = "running"


class MissionRuntime:
    def __init__(
        self,
        clock: Any,
        context: Callable[[], Context],
        on_event: Callable[[MissionEvent], None] = lambda e: None,
        on_state: Callable[[], None] = lambda: None,
    ) -> None:
        self.clock = clock
        self.context = context
        self.on_event, self.on_state = on_event, on_state
        self.state = "idle"
        self.detail = ""
        self.target_id: int | None = None
        self.record = Record()
        self.on_pause: Callable[[], Awaitable[None]] | None = None
        self._resume_to: str | None = None
        self._running = asyncio.Event()
        self._running.set()
        self._current: asyncio.Task[Any] | None = None
        self._interrupted = False

    # -- state ---------------------------------------------------------------------------
    @property
    def paused(self) -> bool:
        return not self._running.is_set()

    @property
    def final(self) -> bool:
        return self.state in FINAL

    def enter(self, new: str, detail: str = "", target_id: int | None = None) -> None:
        """Change state through the one guarded gate; raises ``MissionError`` if refused."""
        old = self.state
        try:
            transition(old, new, self.context(), self._resume_to)
        except TransitionRefused as exc:
            self.event("error", detail=str(exc))
            raise MissionError(str(exc)) from None
        self.state, self.detail = new, detail
        if target_id is not None or new in ("search", "descend", "surface"):
            self.target_id = target_id
        if old != new:
            self.event(
                "state",
                detail=f"{old} -> {new}" + (f": {detail}" if detail else ""),
                target_id=self.target_id,
            )
        self.on_state()

    def note(self, detail: str) -> None:
        """Describe the current step without changing state."""
        self.detail = detail
        self.on_state()

    def event(self, kind: str, **fields: Any) -> MissionEvent:
        msg = MissionEvent(stamp_ns=self.clock.now_ns(), kind=kind, state=self.state, **fields)  # type: ignore[arg-type]
        try:
            self.on_event(msg)
        except Exception:  # publishing is best effort; the mission goes on
            log.exception("event sink failed")
        return msg

    # -- pause / resume -------------------------------------------------------------------
    async def pause(self) -> None:
        if self.paused or self.final:
            raise MissionError(f"cannot pause: the mission is {self.state}")
        self._resume_to = self.state
        self._running.clear()
        self.enter("paused", detail=f"paused in {self._resume_to}")
        if self._current is not None and not self._current.done():
            self._interrupted = True
            self._current.cancel()
        if self.on_pause is not None:
            await self.on_pause()
        self.event("pause", detail=f"paused in {self._resume_to}")

    def resume(self) -> None:
        if not self.paused:
            raise MissionError(f"cannot resume: the mission is {self.state}, not paused")
        back = self._resume_to or "idle"
        self.enter(back, detail="resumed")
        self._resume_to = None
        self._running.set()
        self.event("resume", detail=f"resumed in {back}")

    def mark_stopped(self, state: str, outcome: str, reason: str) -> None:
        """End the mission: a final state (done/aborted/failed) and the outcome."""
        self._running.set()
        self._resume_to = None
        if not self.final:
            self.enter(state, detail=reason)
        self.record.outcome, self.record.reason = outcome, reason
        self.record.ended_s = self.clock.now()
        self.on_state()

    # -- steps ----------------------------------------------------------------------------
    async def step(
        self, name: str, make: Callable[[], Awaitable[Any]], timeout_s: float | None = None
    ) -> Any:
        """Run one building block (see the module doc)."""
        if _IN_STEP.get():
            return await self.with_timeout(make(), timeout_s, name)
        while True:
            await self._running.wait()
            if self.final:
                raise Aborted(f"{name}: the mission has ended ({self.state})")
            self._interrupted = False
            token = _IN_STEP.set(True)
            try:
                self._current = asyncio.ensure_future(self.with_timeout(make(), timeout_s, name))
            finally:
                _IN_STEP.reset(token)
            try:
                return await self._current
            except asyncio.CancelledError:
                if not self._interrupted:
                    raise  # the mission itself is being cancelled (abort)
                log.info("step %s interrupted by a pause; it restarts on resume", name)
            finally:
                self._current = None

    async def with_timeout(
        self, awaitable: Awaitable[Any], timeout_s: float | None, name: str
    ) -> Any:
        """Await with a timeout on the service clock; ``StepTimeout`` names the step."""
        if timeout_s is None:
            return await awaitable
        task = asyncio.ensure_future(awaitable)
        timer = asyncio.ensure_future(self.clock.sleep(timeout_s))
        try:
            done, _ = await asyncio.wait({task, timer}, return_when=asyncio.FIRST_COMPLETED)
            if task in done:
                return task.result()
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
            raise StepTimeout(f"{name} did not finish within {timeout_s:g} s")
        finally:
            for t in (task, timer):
                if not t.done():
                    t.cancel()

    @contextlib.asynccontextmanager
    async def timeout(self, seconds: float):
        """``async with runtime.timeout(s):`` — ``TimeoutError`` after ``s`` of service time."""
        async with asyncio.timeout(None) as cm:
            loop = asyncio.get_running_loop()

            async def fire() -> None:
                await self.clock.sleep(seconds)
                cm.reschedule(loop.time())

            watcher = asyncio.create_task(fire())
            try:
                yield cm
            finally:
                watcher.cancel()
