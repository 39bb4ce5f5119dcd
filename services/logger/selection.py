"""Choosing what to read or replay: topic globs, key remapping, time windows (pure).

A glob matches a channel's topic (the full Zenoh key, ``seapick/rov1/vehicle/telemetry``) or
its key relative to the vehicle (``vehicle/telemetry``), so ``vehicle/*`` and
``seapick/*/camera/**`` both work; ``*`` stays within one key segment, ``**`` spans segments.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from decimal import Decimal, InvalidOperation
from functools import lru_cache

NS = 1_000_000_000
_ABSOLUTE_S = 1e9  # a time at or after 2001-09-09 is absolute (epoch seconds), else relative
_SEGMENT = re.compile(r"^[A-Za-z0-9_.@-]+$")


@lru_cache(maxsize=512)
def _glob_re(glob: str) -> re.Pattern[str]:
    out = []
    i = 0
    while i < len(glob):
        if glob.startswith("**", i):
            out.append(".*")
            i += 2
        elif glob[i] == "*":
            out.append("[^/]*")
            i += 1
        elif glob[i] == "?":
            out.append("[^/]")
            i += 1
        else:
            out.append(re.escape(glob[i]))
            i += 1
    return re.compile("".join(out) + r"\Z")


def relative_key(topic: str) -> str:
    """``seapick/<vehicle>/x/y`` -> ``x/y`` (other keys unchanged)."""
    parts = topic.split("/", 2)
    return parts[2] if len(parts) == 3 and parts[0] == "seapick" else topic


def matches(topic: str, globs: Iterable[str]) -> bool:
    rel = relative_key(topic)
    return any(_glob_re(g).match(topic) or _glob_re(g).match(rel) for g in globs)


def select(
    topics: Iterable[str], include: Sequence[str] = (), exclude: Sequence[str] = ()
) -> set[str]:
    """The topics that match an include glob (all when none is given) and no exclude glob."""
    return {t for t in topics if (not include or matches(t, include)) and not matches(t, exclude)}


@dataclass(frozen=True)
class Remap:
    """``OLD=NEW``: a key equal to OLD, or under OLD/, is published under NEW."""

    old: str
    new: str

    @classmethod
    def parse(cls, text: str) -> Remap:
        old, sep, new = text.partition("=")
        old, new = old.strip().strip("/"), new.strip().strip("/")
        if not sep or not old or not new:
            raise ValueError(
                f"bad remap {text!r}: expected OLD=NEW, e.g. seapick/rov1=seapick/replay"
            )
        for side, key in (("OLD", old), ("NEW", new)):
            bad = [s for s in key.split("/") if not _SEGMENT.match(s)]
            if bad:
                raise ValueError(
                    f"bad remap {text!r}: {side} segment {bad[0]!r} is not a plain key "
                    "segment (no wildcards)"
                )
        return cls(old, new)

    def apply(self, key: str) -> str | None:
        if key == self.old:
            return self.new
        if key.startswith(self.old + "/"):
            return self.new + key[len(self.old) :]
        return None


def remap(key: str, rules: Sequence[Remap]) -> str:
    for r in rules:
        out = r.apply(key)
        if out is not None:
            return out
    return key


def parse_time(text: str, log_start_ns: int) -> int:
    """``--start``/``--end``: seconds from the log's start (``90``, ``1.5``), absolute epoch
    seconds (``1734000000.25``) or an ISO time (``2024-12-12T10:00:00Z``) -> ns."""
    text = text.strip()
    try:
        value = Decimal(text)  # exact: epoch seconds with ns need more digits than a float has
    except InvalidOperation:
        try:
            when = datetime.fromisoformat(text.replace("Z", "+00:00"))
        except ValueError:
            raise ValueError(
                f"bad time {text!r}: seconds from the start (90), epoch seconds or "
                "an ISO time (2024-12-12T10:00:00Z)"
            ) from None
        if when.tzinfo is None:
            when = when.replace(tzinfo=UTC)
        return int(when.timestamp() * NS)
    if not value.is_finite():
        raise ValueError(f"bad time {text!r}: not finite")
    if value >= _ABSOLUTE_S:
        return int(value * NS)
    if value < 0:
        raise ValueError(f"bad time {text!r}: seconds from the start must be >= 0")
    return log_start_ns + int(value * NS)


def time_window(
    start: str | None, end: str | None, log_start_ns: int, log_end_ns: int
) -> tuple[int, int]:
    """[start, end) in ns, checked against each other and the log."""
    s = parse_time(start, log_start_ns) if start else log_start_ns
    e = parse_time(end, log_start_ns) if end else log_end_ns + 1
    if s > log_end_ns or e <= log_start_ns:
        span = (log_end_ns - log_start_ns) / NS
        raise ValueError(f"the window is outside the log (it spans {span:.1f} s from its start)")
    if e <= s:
        raise ValueError(f"the end ({end}) is not after the start ({start or 'the log start'})")
    return s, e
