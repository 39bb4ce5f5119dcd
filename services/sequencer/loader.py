"""Mission files: a Python script (``async def mission(rov)``) or a TOML plan (plan.py).

``load_mission`` returns something to run; ``check_mission`` lists every problem it finds with
file, line and reason, before a dive: syntax, the ``mission`` function, and — for Python —
a dry run of the script against a recording ``rov`` that checks every call's arguments
(depth limit, arm reach, species, patterns) without moving anything (dryrun.py).
"""

from __future__ import annotations

import asyncio
import inspect
import traceback
import types
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from services.sequencer.checks import MissionError
from services.sequencer.plan import Issue, Limits, parse_plan, run_plan

REPO = Path(__file__).resolve().parents[2]


class MissionFileError(MissionError):
    """A mission file that cannot run; ``issues`` lists why."""

    def __init__(self, issues: list[Issue]) -> None:
        self.issues = issues
        super().__init__("; ".join(map(str, issues)))


@dataclass(frozen=True)
class Mission:
    path: str
    name: str
    kind: str  # "python" or "plan"
    run: Callable[[Any], Awaitable[None]]


def resolve(path: str | Path) -> Path:
    """A mission path as given, else relative to the repository (missions/collect.py)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    return REPO / p if (REPO / p).exists() else p


def _read(path: str | Path) -> tuple[Path, str]:
    p = resolve(path)
    try:
        return p, p.read_text()
    except FileNotFoundError:
        raise MissionFileError([Issue(str(path), 0, "no such mission file")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionFileError([Issue(str(path), 0, f"cannot read it: {exc}")]) from None


def _line_in(exc: BaseException, file: str) -> int:
    """The deepest line of ``file`` in the exception's traceback (0 if none)."""
    line = getattr(exc, "lineno", None) if isinstance(exc, SyntaxError) else None
    for frame in traceback.extract_tb(exc.__traceback__):
        if frame.filename == file:
            line = frame.lineno
    return line or 0


def _load_python(p: Path, text: str) -> Mission:
    file = str(p)
    try:
        code = compile(text, file, "exec")
    except SyntaxError as exc:
        raise MissionFileError([Issue(file, exc.lineno or 0, f"syntax error: {exc.msg}")]) from None
    module = types.ModuleType(f"seapick_mission_{p.stem}")
    module.__file__ = file
    try:
        exec(code, module.__dict__)
    except Exception as exc:
        reason = f"fails on import: {type(exc).__name__}: {exc}"
        raise MissionFileError([Issue(file, _line_in(exc, file), reason)]) from None
    fn = module.__dict__.get("mission")
    if fn is None:
        raise MissionFileError([Issue(file, 1, "no `async def mission(rov)` in the file")])
    line = getattr(getattr(fn, "__code__", None), "co_firstlineno", 1)
    if not inspect.iscoroutinefunction(fn):
        raise MissionFileError([Issue(file, line, "`mission` must be `async def mission(rov)`")])
    params = list(inspect.signature(fn).parameters.values())
    required = [
        q
        for q in params
        if q.default is q.empty and q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD)
    ]
    if not params or len(required) > 1:
        raise MissionFileError([Issue(file, line, "`mission` must take exactly one argument: rov")])
    doc = (inspect.getdoc(fn) or "").splitlines()
    return Mission(file, doc[0] if doc else p.stem, "python", fn)


def load_mission(path: str | Path, limits: Limits | None = None) -> Mission:
    """The mission in ``path``; raises ``MissionFileError`` naming file, line and reason."""
    limits = limits or Limits()
    p, text = _read(path)
    if p.suffix == ".py":
        return _load_python(p, text)
    if p.suffix == ".toml":
        plan = parse_plan(text, str(p), limits)
        if plan.issues:
            raise MissionFileError(plan.issues)

        async def run(rov: Any) -> None:
            await run_plan(plan, rov)

        return Mission(str(p), plan.name, "plan", run)
    raise MissionFileError([Issue(str(p), 0, "unknown mission file type (expected .py or .toml)")])


def check_mission(
    path: str | Path, limits: Limits | None = None, timeout_s: float = 10.0
) -> list[Issue]:
    """Every problem of a mission file (empty: ready to dive): for Python, the typos the
    static pass finds (lint.py) and what the dry run meets (dryrun.py), in line order."""
    from services.sequencer.dryrun import dry_run_notes
    from services.sequencer.lint import lint

    limits = limits or Limits()
    try:
        mission = load_mission(path, limits)
    except MissionFileError as exc:
        return exc.issues
    if mission.kind != "python":
        return []
    static = lint(mission.path, _read(mission.path)[1])
    return merge(static, asyncio.run(dry_run_notes(mission, limits, timeout_s)))


def merge(static: list[Issue], found: list[tuple[Issue, bool]]) -> list[Issue]:
    """The static issues and the dry run's, once each; on a line the static pass explains, the
    dry run's structural ones (the same name or argument, seen from inside) are left out."""
    explained = {i.line for i in static}
    out, seen = [], set()
    for issue in [*static, *(i for i, structural in found
                             if not (structural and i.line in explained))]:  # fmt: skip
        if (issue.line, issue.reason) not in seen:
            seen.add((issue.line, issue.reason))
            out.append(issue)
    return sorted(out, key=lambda i: i.line)
