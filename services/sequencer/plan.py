"""Declarative missions: a TOML list of steps, checked with file, line and reason (pure).

    name = "collect near the start"

    [[step]]
    do = "dive"
    to_altitude = 0.6

    [[step]]
    do = "collect"                     # search and pick until the area is done or the basket full
    area = [10, 10]                    # length, width (m), centred on the dive start
    species = ["sea_cucumber", "urchin"]

    [[step]]
    do = "surface"

Each step is one call of the mission API (services/sequencer/api.py), so a plan runs exactly
like the Python mission it stands for (``run_plan``).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from services.sequencer import checks
from services.sequencer.checks import MissionError


@dataclass(frozen=True)
class Issue:
    """One problem of a mission file, where it is and why."""

    file: str
    line: int
    reason: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.reason}"


@dataclass(frozen=True)
class Step:
    do: str
    args: dict[str, Any]
    line: int
    key_lines: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Limits:
    """What a plan is checked against (the sequencer's config)."""

    max_depth_m: float = 40.0


# step -> {key: checker(value, limits) -> cleaned value}; keys with a default are optional.
_Check = Callable[[Any, Limits], Any]


def _num(lo: float, hi: float, unit: str) -> _Check:
    return lambda v, _lim: checks.number(v, "value", lo, hi, unit)


def _area(value: Any, _lim: Limits) -> tuple[float, float]:
    if not (isinstance(value, list) and len(value) == 2):
        raise MissionError(f"area must be [length_m, width_m], got {value!r}")
    return tuple(checks.number(v, "area side", 0.5, 1000.0, "m") for v in value)  # type: ignore[return-value]


def _center(value: Any, _lim: Limits) -> tuple[float, float]:
    if not (isinstance(value, list) and len(value) == 2):
        raise MissionError(f"center must be [north_m, east_m], got {value!r}")
    return tuple(checks.number(v, "center", -1e4, 1e4, "m") for v in value)  # type: ignore[return-value]


def _str_choice(*choices: str) -> _Check:
    def check(value: Any, _lim: Limits) -> str:
        if value not in choices:
            raise MissionError(f"expected one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    return check


def _text(value: Any, _lim: Limits) -> str:
    if not isinstance(value, str):
        raise MissionError(f"expected text, got {value!r}")
    return value


STEPS: dict[str, dict[str, tuple[_Check, Any]]] = {
    # key: (check, default); default ... = required
    "arm": {},
    "disarm": {},
    "dive": {
        "to_depth": (lambda v, lim: checks.depth(v, lim.max_depth_m, "to_depth"), None),
        "to_altitude": (lambda v, _lim: checks.altitude(v, "to_altitude"), None),
        "timeout_s": (_num(1.0, 3600.0, "s"), None),
    },
    "heading": {"heading_deg": (_num(0.0, 360.0, "deg"), ...)},
    "goto": {
        "north_m": (_num(-1e4, 1e4, "m"), ...),
        "east_m": (_num(-1e4, 1e4, "m"), ...),
        "tolerance_m": (_num(0.05, 10.0, "m"), 0.25),
    },
    "wait": {"seconds": (_num(0.0, 3600.0, "s"), ...)},
    "collect": {
        "area": (_area, [10.0, 10.0]),
        "center": (_center, [0.0, 0.0]),
        "pattern": (lambda v, _lim: checks.pattern(v), "lawnmower"),
        "species": (lambda v, _lim: sorted(checks.species(v)), ...),
        "max_animals": (_num(1, 1000, ""), 1000),
        "altitude_m": (lambda v, _lim: checks.altitude(v, "altitude_m"), None),
    },
    "arm_goto": {"point_m": (lambda v, _lim: checks.arm_point(v), ...)},
    "grip": {"action": (_str_choice("open", "close"), ...)},
    "place": {"where": (_str_choice("basket"), "basket")},
    "surface": {},
    "note": {"text": (_text, ...)},
}

_HEADER = re.compile(r"^\s*\[\[\s*step\s*\]\]\s*(#.*)?$")
_TABLE = re.compile(r"^\s*\[")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\"'-]+)\s*=")
_TOML_AT = re.compile(r"\(at line (\d+), column \d+\)")


def _locate(text: str) -> tuple[list[int], list[dict[str, int]], dict[str, int]]:
    """Line of each [[step]] header, of each key inside it, and of the top-level keys."""
    headers: list[int] = []
    keys: list[dict[str, int]] = []
    top: dict[str, int] = {}
    in_step, in_other = False, False
    for no, raw in enumerate(text.splitlines(), start=1):
        if _HEADER.match(raw):
            headers.append(no)
            keys.append({})
            in_step, in_other = True, False
        elif _TABLE.match(raw):
            in_step, in_other = False, True
        elif m := _KEY.match(raw):
            name = m.group(1).strip("\"'")
            if in_step:
                keys[-1].setdefault(name, no)
            elif not in_other:
                top.setdefault(name, no)
    return headers, keys, top


@dataclass
class Plan:
    file: str
    name: str
    steps: list[Step]
    issues: list[Issue]


def parse_plan(text: str, file: str, limits: Limits = Limits()) -> Plan:
    """Parse and check a TOML plan; every problem becomes an ``Issue`` (nothing raises)."""
    issues: list[Issue] = []
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = _TOML_AT.search(str(exc))
        line = int(m.group(1)) if m else max(len(text.splitlines()), 1)  # "at end of document"
        return Plan(file, "", [], [Issue(file, line, f"not valid TOML: {exc}")])
    headers, key_lines, top = _locate(text)
    for key in data:
        if key not in ("name", "max_depth_m", "step"):
            issues.append(
                Issue(
                    file,
                    top.get(key, 1),
                    f"unknown key {key!r} (expected name, max_depth_m, [[step]])",
                )
            )
    if "max_depth_m" in data:
        try:
            cap = checks.number(data["max_depth_m"], "max_depth_m", 0.5, limits.max_depth_m, "m")
            limits = Limits(max_depth_m=cap)
        except MissionError as exc:
            issues.append(Issue(file, top.get("max_depth_m", 1), str(exc)))
    raw_steps = data.get("step", [])
    if not isinstance(raw_steps, list) or not raw_steps:
        issues.append(Issue(file, 1, "no [[step]] tables: a plan is a list of steps"))
        raw_steps = []
    steps = []
    for i, raw in enumerate(raw_steps):
        line = headers[i] if i < len(headers) else 1
        lines = key_lines[i] if i < len(key_lines) else {}
        step = _check_step(raw, file, line, lines, limits, issues)
        if step is not None:
            steps.append(step)
    name = data.get("name", Path(file).stem)
    return Plan(file, name if isinstance(name, str) else Path(file).stem, steps, issues)


def _check_step(
    raw: Any, file: str, line: int, lines: dict[str, int], limits: Limits, issues: list[Issue]
) -> Step | None:
    if not isinstance(raw, dict):
        issues.append(Issue(file, line, "a step must be a table"))
        return None
    do = raw.get("do")
    if do not in STEPS:
        where = lines.get("do", line)
        if do is None:
            issues.append(Issue(file, line, "step has no 'do' (what to do)"))
        else:
            issues.append(Issue(file, where, f"unknown step {do!r} (known: {', '.join(STEPS)})"))
        return None
    spec = STEPS[do]
    args: dict[str, Any] = {}
    ok = True
    for key, value in raw.items():
        if key == "do":
            continue
        if key not in spec:
            known = ", ".join(spec) or "none"
            issues.append(
                Issue(file, lines.get(key, line), f"{do}: unknown key {key!r} (known: {known})")
            )
            ok = False
            continue
        try:
            args[key] = spec[key][0](value, limits)
        except MissionError as exc:
            issues.append(Issue(file, lines.get(key, line), f"{do}: {key}: {exc}"))
            ok = False
    for key, (_check, default) in spec.items():
        if key not in raw:
            if default is ...:
                issues.append(Issue(file, line, f"{do}: {key} is required"))
                ok = False
            elif default is not None:
                args[key] = default
    if do == "dive" and ok and (("to_depth" in args) == ("to_altitude" in args)):
        issues.append(Issue(file, line, "dive: give exactly one of to_depth or to_altitude"))
        ok = False
    return Step(do, args, line, lines) if ok else None


async def run_plan(plan: Plan, rov: Any) -> None:
    """Run a checked plan's steps with the mission API, in order."""
    if plan.issues:
        raise MissionError(
            f"{plan.file}: the plan has {len(plan.issues)} problem(s): {plan.issues[0]}"
        )
    for step in plan.steps:
        await _run_step(step, rov)


async def _run_step(step: Step, rov: Any) -> None:
    a = step.args
    match step.do:
        case "arm":
            await rov.vehicle.arm()
        case "disarm":
            await rov.vehicle.disarm()
        case "dive":
            await rov.dive(
                to_depth=a.get("to_depth"),
                to_altitude=a.get("to_altitude"),
                timeout_s=a.get("timeout_s"),
            )
        case "heading":
            await rov.vehicle.hold_heading(math.radians(a["heading_deg"]))
        case "goto":
            await rov.vehicle.goto(a["north_m"], a["east_m"], tolerance_m=a["tolerance_m"])
        case "wait":
            await rov.wait(a["seconds"])
        case "collect":
            area = rov.patch(*a["area"], center=tuple(a["center"]))
            await rov.collect(
                area,
                species=set(a["species"]),
                pattern=a["pattern"],
                max_animals=int(a["max_animals"]),
                altitude_m=a.get("altitude_m"),
            )
        case "arm_goto":
            await rov.arm.goto(a["point_m"])
        case "grip":
            await rov.arm.grip(a["action"])
        case "place":
            await rov.place(a["where"])
        case "surface":
            await rov.surface()
        case "note":
            rov.note(a["text"])
