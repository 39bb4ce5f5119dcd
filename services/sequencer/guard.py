"""The dry run's ``rov`` as a mission script sees it: every problem noted, and the script goes on.

:func:`guarded` wraps the dry run's ``CheckRov`` in a :class:`Guard` that follows the mission
API's real surface (surface.py): a name the API lacks is noted (with the nearest real name) and
gives an :class:`Absorb` that takes any further use; a call with arguments the real step does not
take is noted; a step whose checks refuse it (``MissionError``) is noted at the script's line
that made the call and gives a neutral result (False, 0, nothing to iterate) — so one run lists
every problem the script would meet, not only the first. Objects the steps give back (targets,
areas, the basket) are guarded the same way.
"""

from __future__ import annotations

import sys
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

from services.sequencer.checks import MissionError
from services.sequencer.plan import Issue
from services.sequencer.surface import ITERATOR, STEP, Member, argument_problem, followed, surface


@dataclass
class Notes:
    """What the dry run found: issues, each flagged ``structural`` (a name or an argument the
    static pass also sees) or not (a value the checks refused)."""

    file: str
    found: list[tuple[Issue, bool]] = field(default_factory=list)

    def line(self) -> int:
        """The mission file's line running now (the innermost frame in it)."""
        f = sys._getframe(1)
        while f is not None:
            if f.f_code.co_filename == self.file:
                return f.f_lineno
            f = f.f_back
        return 0

    def add(self, reason: str, structural: bool, line: int | None = None) -> None:
        self.found.append((Issue(self.file, self.line() if line is None else line, reason),
                           structural))  # fmt: skip


class Absorb:
    """Stands in for what does not exist: takes attributes, calls, awaits and iteration."""

    def __getattr__(self, name: str) -> Absorb:
        if name.startswith("__"):
            raise AttributeError(name)
        return self

    def __call__(self, *args: Any, **kwargs: Any) -> Absorb:
        return self

    def __await__(self):
        return _value(None).__await__()

    def __bool__(self) -> bool:
        return False

    def __iter__(self):
        return iter(())

    def __aiter__(self) -> AsyncIterator[Any]:
        return _nothing()


async def _value(value: Any) -> Any:
    return value


async def _nothing() -> AsyncIterator[Any]:
    return
    yield


def neutral(member: Member) -> Any:
    """What a refused step gives the script so that it goes on."""
    if member.kind == ITERATOR:
        return _nothing()
    gives = member.gives
    return gives() if gives in (bool, int, float, str) else None


def unwrap(value: Any) -> Any:
    return value._obj if isinstance(value, Guard) else value


def wrap(value: Any, label: str, notes: Notes, declared: Any = None) -> Any:
    """``value`` guarded if the API follows its type (checked against ``declared``'s surface,
    the real class the API names, when given)."""
    cls = followed(declared) or followed(type(value))
    return Guard(value, label, notes, cls) if cls is not None else value


class Guard:
    def __init__(self, obj: Any, label: str, notes: Notes, cls: type | None = None) -> None:
        object.__setattr__(self, "_obj", obj)
        object.__setattr__(self, "_label", label)
        object.__setattr__(self, "_notes", notes)
        object.__setattr__(self, "_surface", surface(cls or type(obj)))

    def __getattr__(self, name: str) -> Any:
        obj, s, notes = self._obj, self._surface, self._notes
        if name.startswith("_"):
            return getattr(obj, name)
        member = s.members.get(name)
        if member is None:
            notes.add(f"{self._label} has no attribute '{name}'{s.suggest(name)}", True)
            return Absorb()
        if not hasattr(obj, name):
            return Absorb()  # in the API, beyond what the dry run follows
        value = getattr(obj, name)
        label = f"{self._label}.{name}"
        if member.callable and callable(value):
            return Call(value, member, label, notes)
        return wrap(value, label, notes, member.gives)

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(self._obj, name, value)

    def __bool__(self) -> bool:
        return bool(self._obj)

    def __await__(self):  # ``await rov.patch(...)``: not a step (the static pass says so)
        return _value(self).__await__()

    def __eq__(self, other: object) -> bool:
        return self._obj == unwrap(other)

    def __hash__(self) -> int:
        return hash(self._obj)

    def __repr__(self) -> str:
        return repr(self._obj)


class Iteration:
    """An async iterator of a step that also takes the mistakes (a plain ``for``, an ``await``:
    the static pass names them) without stopping the dry run."""

    def __init__(self, items: AsyncIterator[Any]) -> None:
        self.items = items

    def __aiter__(self) -> AsyncIterator[Any]:
        return self.items

    def __iter__(self):
        return iter(())

    def __await__(self):
        return _value(None).__await__()


class Call:
    """A guarded member: calling it checks the arguments against the real signature."""

    def __init__(self, fn: Callable[..., Any], member: Member, label: str, notes: Notes) -> None:
        self.fn, self.member, self.label, self.notes = fn, member, label, notes

    def __await__(self):  # ``await rov.pick`` (no call): the static pass says so
        return _value(neutral(self.member)).__await__()

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        m, notes = self.member, self.notes
        line = notes.line()
        if m.signature is not None:
            problem = argument_problem(self.label, m.signature, len(args), list(kwargs), False)
            if problem:
                notes.add(problem, True, line)
                return _value(neutral(m)) if m.kind == STEP else neutral(m)
        args = tuple(unwrap(a) for a in args)
        kwargs = {k: unwrap(v) for k, v in kwargs.items()}
        if m.kind == STEP:
            return self._step(args, kwargs, line)
        if m.kind == ITERATOR:
            return Iteration(self._iterate(args, kwargs, line))
        try:
            return wrap(self.fn(*args, **kwargs), f"{self.label}(...)", notes)
        except MissionError as exc:
            notes.add(str(exc), False, line)
            return neutral(m)

    async def _step(self, args: tuple, kwargs: dict, line: int) -> Any:
        try:
            return wrap(await self.fn(*args, **kwargs), f"{self.label}(...)", self.notes)
        except MissionError as exc:
            self.notes.add(str(exc), False, line)
            return neutral(self.member)

    async def _iterate(self, args: tuple, kwargs: dict, line: int) -> AsyncIterator[Any]:
        try:
            async for item in self.fn(*args, **kwargs):
                yield wrap(item, "target", self.notes)
        except MissionError as exc:
            self.notes.add(str(exc), False, line)


def guarded(rov: Any, name: str, file: str) -> tuple[Guard, Notes]:
    """``rov`` (the dry run's) as the script's ``name``, and where its problems are noted."""
    from services.sequencer.api import Rov

    notes = Notes(file)
    return Guard(rov, name, notes, Rov), notes
