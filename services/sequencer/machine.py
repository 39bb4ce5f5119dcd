"""The mission's state machine (pure): one small unit per state with its guard, and one
function, ``transition``, through which every change of state passes.

A guard reads a ``Context`` (a snapshot of what the vehicle, the arm and the mission know) and
returns ``None`` to allow entering its state or the reason it refuses. Leaving a final state
is never allowed; ``surface``, ``aborted`` and ``failed`` are reachable from every live state
(the way to safety is never guarded shut).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

FINAL = frozenset({"done", "aborted", "failed"})
SAFE = frozenset({"surface", "aborted", "failed"})


@dataclass(frozen=True)
class Context:
    """What the guards look at; the sequencer builds it from the newest telemetry."""

    link: str = "waiting"  # the vehicle service's autopilot link
    armed: bool = False
    depth_m: float | None = None
    altitude_m: float | None = None
    failsafes: tuple[str, ...] = ()
    manipulator_ok: bool = True
    manipulator_fault: str = ""
    has_target: bool = False
    target_reachable: bool = False
    holding: bool = False  # the gripper holds an animal
    max_depth_m: float = 40.0
    min_pick_altitude_m: float = 0.2
    max_pick_altitude_m: float = 0.6
    depth_target_m: float | None = None


class TransitionRefused(RuntimeError):
    """A guard refused a transition; ``reason`` says which condition failed."""

    def __init__(self, current: str, new: str, reason: str) -> None:
        self.current, self.new, self.reason = current, new, reason
        super().__init__(f"{current} -> {new} refused: {reason}")


Guard = Callable[[Context], "str | None"]


@dataclass(frozen=True)
class State:
    name: str
    after: frozenset[str]  # states it may be entered from (SAFE ones: from any live state)
    guard: Guard = field(default=lambda ctx: None)
    doc: str = ""


def _healthy(ctx: Context) -> str | None:
    if ctx.link != "connected":
        return f"autopilot link is {ctx.link}"
    if ctx.failsafes:
        return f"vehicle failsafe active: {', '.join(ctx.failsafes)}"
    return None


def _underwater(ctx: Context) -> str | None:
    if (reason := _healthy(ctx)) is not None:
        return reason
    if not ctx.armed:
        return "vehicle is not armed"
    if ctx.depth_m is None:
        return "no depth reading"
    if ctx.depth_target_m is not None and ctx.depth_target_m > ctx.max_depth_m:
        return f"depth target {ctx.depth_target_m:.1f} m beyond the limit {ctx.max_depth_m:.1f} m"
    return None


def _guard_prepare(ctx: Context) -> str | None:
    if ctx.link != "connected":
        return f"autopilot link is {ctx.link}"
    return None


def _guard_search(ctx: Context) -> str | None:
    return _underwater(ctx)


def _guard_approach(ctx: Context) -> str | None:
    if (reason := _underwater(ctx)) is not None:
        return reason
    return None if ctx.has_target else "no target to approach"


def _guard_settle(ctx: Context) -> str | None:
    if (reason := _guard_approach(ctx)) is not None:
        return reason
    return None if ctx.altitude_m is not None else "no altitude (downward rangefinder) reading"


def _guard_pick(ctx: Context) -> str | None:
    if (reason := _guard_settle(ctx)) is not None:
        return reason
    if not ctx.manipulator_ok:
        return f"manipulator not ready: {ctx.manipulator_fault or 'fault'}"
    alt = ctx.altitude_m
    if alt is not None and not ctx.min_pick_altitude_m <= alt <= ctx.max_pick_altitude_m:
        return (
            f"altitude {alt:.2f} m outside the pick band "
            f"{ctx.min_pick_altitude_m:.2f}..{ctx.max_pick_altitude_m:.2f} m"
        )
    return None if ctx.target_reachable else "target out of the arm's reach"


def _guard_place(ctx: Context) -> str | None:
    if not ctx.manipulator_ok:
        return f"manipulator not ready: {ctx.manipulator_fault or 'fault'}"
    return None if ctx.holding else "the gripper holds nothing"


def _guard_done(ctx: Context) -> str | None:
    if ctx.armed and ctx.depth_m is not None and ctx.depth_m > 1.0:
        return f"still armed at {ctx.depth_m:.1f} m: surface first"
    return None


_LIVE = frozenset(
    {"idle", "prepare", "descend", "search", "approach", "settle", "pick", "place", "paused"}
)
_UNDERWATER = frozenset({"descend", "search", "approach", "settle", "pick", "place"})

STATES: dict[str, State] = {
    s.name: s
    for s in (
        State("idle", frozenset(), doc="loaded, not started"),
        State("prepare", frozenset({"idle"}), _guard_prepare, "arming, modes"),
        State("descend", frozenset({"prepare", *_UNDERWATER}), _underwater, "going down"),
        State("search", frozenset({"prepare", *_UNDERWATER}), _guard_search, "search pattern"),
        State("approach", frozenset(_UNDERWATER), _guard_approach, "over a target"),
        State("settle", frozenset({"approach", "pick", "place"}), _guard_settle, "sink, hold"),
        State("pick", frozenset({"settle", "pick"}), _guard_pick, "reach, grip, lift"),
        State("place", frozenset({"pick", "settle"}), _guard_place, "into the basket"),
        State("paused", frozenset(_LIVE | {"surface"}), doc="holding station"),
        State("surface", frozenset(), doc="going up"),
        State("done", frozenset({"surface", "idle", "prepare"}), _guard_done, "ended"),
        State("aborted", frozenset(), doc="ended by operator, failsafe or guard"),
        State("failed", frozenset(), doc="the mission script raised"),
    )
}


def transition(current: str, new: str, ctx: Context, resume_to: str | None = None) -> str:
    """The one gate of every state change: returns ``new`` or raises ``TransitionRefused``.

    ``resume_to`` is the state a pause interrupted: leaving ``paused`` may only go back there
    (or to a safe state).
    """
    if new not in STATES:
        raise TransitionRefused(current, new, f"unknown state {new!r}")
    if current in FINAL:
        raise TransitionRefused(current, new, f"the mission has ended ({current})")
    if new in SAFE:
        return new
    if current == "paused":
        if new != resume_to:
            raise TransitionRefused(current, new, f"a paused mission resumes to {resume_to}")
    elif current != new and current not in STATES[new].after:
        allowed = sorted(s for s, spec in STATES.items() if current in spec.after)
        raise TransitionRefused(
            current,
            new,
            f"not allowed from {current} (allowed: {', '.join(allowed + sorted(SAFE))})",
        )
    reason = STATES[new].guard(ctx)
    if reason is not None:
        raise TransitionRefused(current, new, reason)
    return new
