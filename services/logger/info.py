"""``seapick log info``: what a dive log holds (pure over a DiveLog; printing is in cli.py).

Per topic: count, rate, schema, bytes, time gaps; the dive's metadata and attachments; the
mission events; gaps between parts (a logger restart) and whether each file is indexed or cut.
With ``validate``, every message is checked against its channel's JSON Schema.
"""

from __future__ import annotations

import fnmatch
import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from services.logger.channels import validation_schema
from services.logger.logfile import DiveLog, LogMessage

NS = 1_000_000_000
EVENT_TOPICS = ("*/sequencer/event*", "*/mission/event*")
GAP_FACTOR = 10.0  # a gap is this many median periods ...
MIN_GAP_S = 1.0  # ... and at least this long


@dataclass
class TopicStats:
    topic: str
    schema: str
    encoding: str
    count: int = 0
    bytes: int = 0
    invalid: int = 0
    first_invalid: str = ""
    times: list[int] = field(default_factory=list, repr=False)

    def rate_hz(self) -> float:
        if self.count < 2:
            return 0.0
        span = (self.times[-1] - self.times[0]) / NS
        return (self.count - 1) / span if span > 0 else 0.0

    def gaps(self) -> list[tuple[int, float]]:
        """(start ns, length s) of each pause much longer than the topic's usual period."""
        if self.count < 3:
            return []
        t = np.asarray(self.times, dtype=np.int64)
        dt = np.diff(t)
        threshold = max(GAP_FACTOR * float(np.median(dt)), MIN_GAP_S * NS)
        idx = np.nonzero(dt > threshold)[0]
        return [(int(t[i]), float(dt[i]) / NS) for i in idx]


@dataclass
class LogInfo:
    files: list[dict[str, Any]]
    start_ns: int
    end_ns: int
    topics: dict[str, TopicStats]
    metadata: list[tuple[str, str, dict[str, str]]]
    attachments: list[tuple[str, str, str, int]]
    events: list[tuple[int, str, Any]]
    part_gaps: list[tuple[str, int, float]]
    validated: bool

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / NS

    @property
    def messages(self) -> int:
        return sum(t.count for t in self.topics.values())

    def to_json(self) -> dict[str, Any]:
        return {
            "files": self.files,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": round(self.duration_s, 3),
            "messages": self.messages,
            "topics": {
                k: {
                    "schema": t.schema,
                    "encoding": t.encoding,
                    "count": t.count,
                    "bytes": t.bytes,
                    "rate_hz": round(t.rate_hz(), 3),
                    "gaps": [{"start_ns": s, "length_s": round(d, 3)} for s, d in t.gaps()],
                    **(
                        {"invalid": t.invalid, "first_invalid": t.first_invalid}
                        if self.validated
                        else {}
                    ),
                }
                for k, t in sorted(self.topics.items())
            },
            "metadata": [{"file": f, "name": n, "data": d} for f, n, d in self.metadata],
            "attachments": [
                {"file": f, "name": n, "media_type": m, "bytes": b}
                for f, n, m, b in self.attachments
            ],
            "events": [{"log_time_ns": t, "topic": k, "message": m} for t, k, m in self.events],
            "part_gaps": [
                {"after": f, "start_ns": s, "length_s": round(d, 3)} for f, s, d in self.part_gaps
            ],
        }


class Validator:
    """Checks message JSON against its channel's JSON Schema (one compiled validator each)."""

    def __init__(self) -> None:
        from jsonschema import Draft202012Validator

        self._cls = Draft202012Validator
        self._by_schema: dict[bytes, Any] = {}

    def problem(self, m: LogMessage) -> str:
        """ "" if the message decodes and validates, else why not."""
        ch = m.channel
        if ch.message_encoding != "json":
            return ""
        try:
            doc = json.loads(m.data)
        except ValueError as exc:
            return f"not JSON: {exc}"
        schema = ch.json_schema
        if schema is None:
            return ""
        v = self._by_schema.get(ch.schema_data)
        if v is None:
            v = self._by_schema[ch.schema_data] = self._cls(validation_schema(schema))
        err = next(iter(v.iter_errors(doc)), None)
        return (
            ""
            if err is None
            else f"{'/'.join(map(str, err.absolute_path)) or '<root>'}: {err.message[:200]}"
        )


def is_event_topic(topic: str, patterns: Iterable[str] = EVENT_TOPICS) -> bool:
    return any(fnmatch.fnmatchcase(topic, p) for p in patterns)


def summarize(
    log: DiveLog, validate: bool = False, event_topics: Iterable[str] = EVENT_TOPICS
) -> LogInfo:
    patterns = tuple(event_topics)
    topics: dict[str, TopicStats] = {}
    events: list[tuple[int, str, Any]] = []
    validator = Validator() if validate else None
    per_part: dict[int, list[int]] = {}
    for m in log.messages():
        ch = m.channel
        st = topics.get(ch.topic)
        if st is None:
            st = topics[ch.topic] = TopicStats(ch.topic, ch.schema_name, ch.message_encoding)
        st.count += 1
        st.bytes += len(m.data)
        st.times.append(m.log_time_ns)
        span = per_part.setdefault(m.part, [m.log_time_ns, m.log_time_ns, 0])
        span[0], span[1], span[2] = (
            min(span[0], m.log_time_ns),
            max(span[1], m.log_time_ns),
            span[2] + 1,
        )
        if validator is not None:
            problem = validator.problem(m)
            if problem:
                st.invalid += 1
                st.first_invalid = st.first_invalid or problem
        if patterns and is_event_topic(ch.topic, patterns):
            try:
                body = m.json()
            except ValueError:
                body = m.data[:200].decode("utf-8", "replace")
            events.append((m.log_time_ns, ch.topic, body))
    files = []
    for p in log.parts:
        end = p.scan_end
        span = per_part.get(p.index, [0, 0, 0])
        files.append(
            {
                "file": str(p.path),
                "bytes": p.path.stat().st_size,
                "indexed": p.indexed,
                "messages": span[2],
                "start_ns": span[0],
                "end_ns": span[1],
                "cut": bool(end and not end.complete),
                "problem": "" if p.indexed else (end.reason if end else ""),
            }
        )
    part_gaps = []
    ordered = sorted((s for s in per_part.items()), key=lambda kv: kv[1][0])
    for (a, sa), (_b, sb) in zip(ordered, ordered[1:], strict=False):
        if sb[0] > sa[1]:
            part_gaps.append((log.parts[a].path.name, sa[1], (sb[0] - sa[1]) / NS))
    starts = [t.times[0] for t in topics.values() if t.times]
    ends = [t.times[-1] for t in topics.values() if t.times]
    attachments = [(p.path.name, n, mt, b) for p in log.parts for n, mt, b in p.attachments]
    return LogInfo(
        files,
        min(starts, default=0),
        max(ends, default=0),
        topics,
        log.metadata(),
        attachments,
        events,
        part_gaps,
        validate,
    )
