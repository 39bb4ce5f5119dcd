"""Reusable pieces of every ``seapick`` command line: argparse ``type=`` validators that refuse a
bad value at parse time, and the parser class whose errors are one line.

    p.add_argument("--speed", type=positive_float("m/s"))
    p.add_argument("--depth", type=finite_in(0.0, 50.0, "m"))
    p.add_argument("--gain", type=from_param(PARAMS.by_name["gain"]))   # the declared bounds
    p.add_argument("--csv", type=writable_path(".csv"))                 # checked before work

A check that needs several options at once (a length in m or, with ``--mm``, in mm) is a
``check(args)`` function set with ``parser.set_defaults(cli_check=...)`` that raises
:class:`UsageError`; ``seapick`` runs it after parsing, before the command. Every usage error ends
in one line ``<prog>: <reason>`` on stderr and exit status 2 (:data:`USAGE`); a refused
operation (an unreachable target) is status 1 (:data:`REFUSED`).

With ``SEAPICK_CLI_PARSE_ONLY=1`` in the environment ``seapick`` stops after the checks (status
0, nothing run): the CLI fuzz benchmark uses it for the commands that start a stack. A command
that parses more options in its ``func`` (``seapick sim PART ...``) sets ``cli_parses_in_func``
and honours :func:`parse_only` itself.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

USAGE = 2
REFUSED = 1
PARSE_ONLY_ENV = "SEAPICK_CLI_PARSE_ONLY"

# "-1e-3", "-.5", "-inf" are values, not options (argparse's own pattern knows only "-1", "-1.5")
_NEGATIVE_NUMBER = re.compile(
    r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE
)


class UsageError(ValueError):
    """A bad option found after parsing (by a ``check(args)``): one line, exit status 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) and negative numbers in any notation.

    Sub-parsers made with ``add_subparsers`` are of this class too. The prog of the innermost
    parser that matched is kept in ``args.cli_prog`` (for messages of later checks).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> Any:  # argparse's hook; exits
        self.exit(USAGE, f"{self.prog}: {message} (see {self.prog} --help)\n")

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        ns, rest = super().parse_known_args(args, namespace)
        if getattr(ns, "cli_prog", None) is None:  # the innermost sub-parser sets it first
            ns.cli_prog = self.prog
        return ns, rest


def run_checks(args: argparse.Namespace) -> None:
    """Run the command's ``cli_check(args)`` (if any); raises :class:`UsageError`."""
    check = getattr(args, "cli_check", None)
    if check is not None:
        check(args)


def parse_only() -> bool:
    """True when only the arguments are to be checked (``SEAPICK_CLI_PARSE_ONLY=1``)."""
    return os.environ.get(PARSE_ONLY_ENV, "") not in ("", "0")


# --- numbers ----------------------------------------------------------------------------------
def fmt(value: float) -> str:
    """A plain number for a message: ``0.1``, ``50``, ``1e+308`` (never a numpy repr)."""
    return f"{float(value):g}"


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


def _named(fn: Callable[[str], Any], name: str) -> Callable[[str], Any]:
    fn.__name__ = name  # argparse names the type in some messages
    return fn


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def range_problem(
    value: float,
    lo: float | None,
    hi: float | None,
    unit: str = "",
    *,
    lo_open: bool = False,
) -> str | None:
    """Why ``value`` is outside ``lo..hi`` (None when inside); the bounds are shown as applied."""
    below = lo is not None and (value <= lo if lo_open else value < lo)
    above = hi is not None and value > hi
    if not (below or above):
        return None
    if lo is not None and hi is not None:
        if lo_open:
            return f"must be > {fmt(lo)} and <= {fmt(hi)}{_unit(unit)}, got {fmt(value)}"
        return f"must be within {fmt(lo)}..{fmt(hi)}{_unit(unit)}, got {fmt(value)}"
    if below:
        return f"must be {'>' if lo_open else '>='} {fmt(lo)}{_unit(unit)}, got {fmt(value)}"
    return f"must be <= {fmt(hi)}{_unit(unit)}, got {fmt(value)}"


def finite_in(
    lo: float | None, hi: float | None, unit: str = "", *, lo_open: bool = False
) -> Callable[[str], float]:
    """A finite number within ``lo..hi`` (either may be None; ``lo_open``: strictly above lo)."""

    def parse(text: str) -> float:
        value = _float(text)
        problem = range_problem(value, lo, hi, unit, lo_open=lo_open)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return value

    return _named(parse, "number")


def finite(unit: str = "") -> Callable[[str], float]:
    """Any finite number (its range is checked later, e.g. once ``--mm`` is known)."""
    return finite_in(None, None, unit)


def positive_float(unit: str = "", hi: float | None = None) -> Callable[[str], float]:
    """A finite number > 0 (and <= ``hi``)."""
    return finite_in(0.0, hi, unit, lo_open=True)


def int_in(lo: int | None, hi: int | None, unit: str = "") -> Callable[[str], int]:
    """An integer within ``lo..hi``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        problem = range_problem(value, lo, hi, unit)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return value

    return _named(parse, "integer")


def from_param(p: Any) -> Callable[[str], Any]:
    """The bounds (and choices) of a declared :class:`shared.config.Param` (int or float)."""
    base = (
        int_in(p.minimum, p.maximum, p.unit)
        if p.type is int
        else finite_in(p.minimum, p.maximum, p.unit)
    )
    if not p.choices:
        return base

    def parse(text: str) -> Any:
        value = base(text)
        if value not in p.choices:
            raise argparse.ArgumentTypeError(
                f"must be one of {', '.join(map(str, p.choices))}, got {text}"
            )
        return value

    return _named(parse, base.__name__)


def check_range(
    option: str, value: float, lo: float | None, hi: float | None, unit: str = "", **kw: Any
) -> None:
    """:func:`finite_in` for a value known only after parsing; raises :class:`UsageError`."""
    problem = range_problem(value, lo, hi, unit, **kw)
    if problem:
        raise UsageError(f"{option} {problem}")


# --- paths ------------------------------------------------------------------------------------
def _folder_problem(folder: Path) -> str | None:
    if not folder.is_dir():
        return f"folder {folder} does not exist"
    try:  # a real try: access() says yes to root, also where nothing can be written (/proc)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".seapick-check-"):
            pass
    except OSError as exc:
        return f"folder {folder} is not writable ({exc.strerror or exc})"
    return None


def writable_path(*suffixes: str) -> Callable[[str], str]:
    """An output file that can be written (its folder exists and is writable; if it exists, it
    is a writable file), ending in one of ``suffixes`` when given. Returns the text as given."""
    allowed = tuple(s.lower() for s in suffixes)

    def parse(text: str) -> str:
        if not text:
            raise argparse.ArgumentTypeError("expected a file name, got ''")
        path = Path(text).expanduser()
        if allowed and path.suffix.lower() not in allowed:
            raise argparse.ArgumentTypeError(f"{text}: must end in {' or '.join(allowed)}")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
        problem = _folder_problem(path.parent)
        if problem is None and path.exists() and not os.access(path, os.W_OK):
            problem = "not writable"
        if problem:
            raise argparse.ArgumentTypeError(f"cannot write {text}: {problem}")
        return text

    return _named(parse, "file")


def writable_dir(text: str) -> str:
    """An output folder: an existing writable one, or one that can be made (its nearest
    existing parent is a writable folder)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a folder name, got ''")
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        problem: str | None = f"{probe} is a file, not a folder"
    else:
        problem = _folder_problem(probe) if probe.exists() else f"folder {probe} does not exist"
    if problem:
        raise argparse.ArgumentTypeError(f"cannot write into {text}: {problem}")
    return text


writable_dir.__name__ = "folder"
