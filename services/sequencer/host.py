"""Hosting one mission on the bus: publish its state and events, serve pause/resume/abort,
watch for failsafes, and make the stack safe when it ends badly. Used by the sequencer
service and by ``seapick mission run``.

Safety. An abort (operator), a vehicle failsafe (leak, link lost, ...) or a manipulator fault
cancels the mission script, then: the arm stops and vents (``abort_arm``), and the vehicle
surfaces (always after a vehicle failsafe; per ``abort_vehicle`` or the request otherwise) or
holds its depth. A script that raises is made safe the same way (outcome ``failed``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from typing import Any

from services.sequencer.checks import MissionError
from services.sequencer.loader import Mission
from services.sequencer.rov import SURFACE_DEPTH_M, Rov
from services.sequencer.runtime import MissionRuntime
from services.sequencer.settings import Settings
from shared.bus import Reject
from shared.messages import Accepted, MissionEvent, MissionSummary, SequencerState
from shared.topics import topic

log = logging.getLogger("seapick.sequencer")

STATE = topic("sequencer/state")
EVENT = topic("sequencer/event")
SUMMARY = topic("sequencer/summary")
PAUSE = topic("sequencer/cmd/pause")
RESUME = topic("sequencer/cmd/resume")
ABORT = topic("sequencer/cmd/abort")
LINK_GRACE_S = 10.0  # the autopilot link may drop this long before it is a failsafe
ARM_GRACE_S = 10.0  # the manipulator's driver link too (it re-handshakes)
WALL_GRACE_S = 4.0  # and at least this long in wall time (a busy machine stalls processes)


class MissionHost:
    def __init__(
        self, bus: Any, clock: Any, settings: Settings, mission_name: str, serve: bool = True
    ) -> None:
        self.bus, self.clock, self.settings = bus, clock, settings
        self.mission_name = mission_name
        self.runtime = MissionRuntime(
            clock, self._context, self._publish_event, self._publish_state
        )
        self.rov = Rov(bus, clock, settings, self.runtime)
        self.runtime.on_pause = self._hold
        self.summary: MissionSummary | None = None
        self._stop: asyncio.Future[tuple[str, str, bool]] | None = None
        if serve:
            bus.serve(PAUSE, self._on_pause)
            bus.serve(RESUME, self._on_resume)
            bus.serve(ABORT, self._on_abort)

    def _context(self):
        return self.rov.context()

    # -- publishing ------------------------------------------------------------------------
    def state_message(self) -> SequencerState:
        rt, rec = self.runtime, self.runtime.record
        start = rec.started_s
        end = rec.ended_s if rec.ended_s is not None else self.clock.now()
        return SequencerState(
            stamp_ns=self.clock.now_ns(),
            state=rt.state,
            mission=self.mission_name,  # type: ignore[arg-type]
            outcome=rec.outcome,
            paused=rt.paused,
            detail=rt.detail,
            target_id=rt.target_id,  # type: ignore[arg-type]
            counts=rec.counts,
            elapsed_s=0.0 if start is None else max(end - start, 0.0),
            navigation=self.rov.navigation,
        )  # type: ignore[arg-type]

    def _publish_state(self) -> None:
        with contextlib.suppress(Exception):
            self.bus.publish(STATE, self.state_message())

    def _publish_event(self, event: MissionEvent) -> None:
        log.info("event %s: %s", event.kind, event.detail)
        self.bus.publish(EVENT, event)

    def summary_message(self) -> MissionSummary:
        rec, rov = self.runtime.record, self.rov
        c = rec.counts
        start = rec.started_s or self.clock.now()
        end = rec.ended_s or self.clock.now()
        return MissionSummary(
            stamp_ns=self.clock.now_ns(),
            mission=self.mission_name,
            outcome=rec.outcome if rec.outcome != "running" else "failed",  # type: ignore[arg-type]
            reason=rec.reason,
            seen=c.seen,
            attempts=c.attempts,
            grasps=c.grasps,
            picked=c.picked,
            placed=c.placed,
            lost=c.lost,
            success_rate=round(c.placed / c.attempts, 4) if c.attempts else 0.0,
            grasp_rate=round(c.picked / c.grasps, 4) if c.grasps else 0.0,
            dive_time_s=round(max(end - start, 0.0), 2),
            max_depth_m=round(rov.odometry.max_depth_m, 3),
            distance_m=round(rov.odometry.distance_m, 2),
            navigation=rov.navigation,  # type: ignore[arg-type]
            species_placed=dict(rec.species_placed),
            closures=c.grasps,
            closure_success=round(c.held / c.grasps, 4) if c.grasps else 0.0,
            stones_tried=c.stones_tried,
            stones_placed=c.stones_placed,
            landings=c.landings,
            searched_areas=list(rec.searched_areas),
        )

    async def publish_summary_forever(self, period_s: float = 1.0) -> None:
        while True:
            if self.summary is not None:
                self.bus.publish(SUMMARY, self.summary)
            # on the dive's clock (sim time in a simulation, so a lockstep dive republishes at
            # the same steps in every run; at a speed-up that is sooner than wall time)
            await self.clock.sleep(period_s)

    # -- commands --------------------------------------------------------------------------
    async def _on_pause(self, _req: Any) -> Accepted:
        try:
            await self.runtime.pause()
        except MissionError as exc:
            raise Reject(str(exc)) from None
        return Accepted(detail=f"paused in {self.runtime._resume_to}")

    def _on_resume(self, _req: Any) -> Accepted:
        try:
            self.runtime.resume()
        except MissionError as exc:
            raise Reject(str(exc)) from None
        return Accepted(detail=f"resumed in {self.runtime.state}")

    def _on_abort(self, req: Any) -> Accepted:
        if not self.request_stop("operator", req.reason or "operator abort", req.surface):
            raise Reject(f"the mission has ended ({self.runtime.state})")
        return Accepted(detail="aborting: " + ("surfacing" if req.surface else "holding depth"))

    def request_stop(self, kind: str, reason: str, surface: bool) -> bool:
        """Ask the running mission to stop and make the stack safe; False if it is over."""
        if self._stop is None or self._stop.done() or self.runtime.final:
            return False
        self._stop.set_result((kind, reason, surface))
        return True

    async def _hold(self) -> None:
        for action in (self.rov.hold_here, lambda: self.rov.arm.stop("mission paused")):
            try:
                await action()
            except MissionError as exc:
                self.runtime.event("error", detail=f"while pausing: {exc}")

    # -- running ---------------------------------------------------------------------------
    async def fail_before_start(self, reason: str) -> MissionSummary:
        self.runtime.event("error", detail=reason)
        self.runtime.mark_stopped("failed", "failed", reason)
        self.summary = self.summary_message()
        self.bus.publish(SUMMARY, self.summary)
        return self.summary

    async def run(self, mission: Mission) -> MissionSummary:
        """Run the mission to its end; returns (and publishes) the summary."""
        rt = self.runtime
        loop = asyncio.get_running_loop()
        self._stop = loop.create_future()
        rt.record.started_s = self.clock.now()
        script = asyncio.ensure_future(mission.run(self.rov))
        watch = asyncio.ensure_future(self._watch())
        try:
            await asyncio.wait({script, self._stop}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            watch.cancel()
        if self._stop.done():
            kind, reason, surface = self._stop.result()
            script.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await script
            rt.event("failsafe" if kind == "failsafe" else "abort", detail=reason)
            await self._make_safe(surface)
            rt.mark_stopped("aborted", "aborted", reason)
        elif script.exception() is not None:
            exc = script.exception()
            reason = (
                f"{type(exc).__name__}: {exc}" if not isinstance(exc, MissionError) else str(exc)
            )
            rt.event("error", detail=f"mission failed: {reason}")
            await self._make_safe(True)
            rt.mark_stopped("failed", "failed", reason)
        else:
            if self.settings.surface_at_end and (self.rov.depth_m or 0.0) > SURFACE_DEPTH_M:
                try:
                    await self.rov.surface()
                except MissionError as exc:
                    await self._make_safe(True)
                    rt.mark_stopped("failed", "failed", f"surfacing at the end: {exc}")
            if not rt.final:
                rt.mark_stopped("done", "completed", "mission completed")
        self.summary = self.summary_message()
        self.bus.publish(SUMMARY, self.summary)
        self._publish_state()
        return self.summary

    async def _make_safe(self, surface: bool) -> None:
        rov, rt = self.rov, self.runtime
        await rov.safe_arm(vent=self.settings.abort_arm == "vent")
        try:
            if surface:
                if not rt.final:
                    rt.enter("surface", "making safe: surfacing")
                await rov.ascend()
            else:
                await rov.hold_here()
        except MissionError as exc:
            rt.event("error", detail=f"while making safe: {exc}")

    async def _watch(self) -> None:
        """Failsafes of the vehicle and the manipulator, checked at 5 Hz of service time."""
        link = _Persistent(LINK_GRACE_S, self.clock.monotonic)
        arm = _Persistent(ARM_GRACE_S, self.clock.monotonic)
        while True:
            await self.clock.sleep(0.2)
            now = self.clock.now()
            t = self.rov.telemetry
            if t is not None and (t.failsafe or t.leak):
                names = list(t.failsafe) or ["leak"]
                self.request_stop("failsafe", f"vehicle failsafe: {', '.join(names)}", True)
                return
            if link.lasting(t is not None and t.link != "connected", now):
                self.request_stop("failsafe", f"autopilot link {t.link if t else 'never up'}", True)
                return
            fault = self.rov.arm.fault
            if arm.lasting(bool(fault) and self.settings.require_manipulator, now):
                self.request_stop(
                    "failsafe", f"manipulator: {fault}", self.settings.abort_vehicle == "surface"
                )
                return


class _Persistent:
    """A condition that counts once it has lasted ``grace_s`` of service time and
    WALL_GRACE_S of wall time."""

    def __init__(self, grace_s: float, monotonic: Callable[[], float] = time.monotonic) -> None:
        self.grace_s = grace_s
        self.monotonic = monotonic  # the clock's: wall time, or sim time in lockstep
        self.since: tuple[float, float] | None = None

    def lasting(self, bad: bool, now: float) -> bool:
        if not bad:
            self.since = None
            return False
        wall = self.monotonic()
        if self.since is None:
            self.since = (now, wall)
        return now - self.since[0] > self.grace_s and wall - self.since[1] > WALL_GRACE_S
