"""One fuzz campaign: every command key of the topic table against a running FuzzStack.

Used by tests/deploy/test_fuzz_commands.py (N=300 per key) and tests/bench/fuzz.py (10,000).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

from shared.messages import ArmStop, ReleaseRequest
from shared.topics import Topic
from tests.deploy.fuzzer import FAIL_CLASSES, Fuzzer, KeyResult, run_typed
from tests.deploy.fuzzgen import payloads, typed_hostile
from tests.deploy.fuzzstack import KEY_PARAMS, VEHICLE, FuzzStack, command_topics


@dataclass
class Campaign:
    results: list[KeyResult] = field(default_factory=list)
    pids_before: dict[str, int | None] = field(default_factory=dict)
    pids_after: dict[str, int | None] = field(default_factory=dict)
    restarts_after: dict[str, int] = field(default_factory=dict)
    bus_errors_before: dict[str, int] = field(default_factory=dict)
    bus_errors_after: dict[str, int] = field(default_factory=dict)

    @property
    def keys(self) -> set[str]:
        return {r.key for r in self.results}

    def failures(self) -> list[str]:
        out = []
        for r in self.results:
            for cls in FAIL_CLASSES:
                if r.classes[cls]:
                    out.append(f"{r.key}: {r.classes[cls]} {cls}, e.g. {r.examples.get(cls)}")
            if r.restarts:
                out.append(f"{r.key}: {r.restarts} service restart(s)")
        return out


def _settler(stack: FuzzStack, t: Topic) -> Callable[[], object] | None:
    """What ends the long motions a valid request to ``t`` may have started."""
    if t.service == "vehicle":
        return lambda: stack.try_request("vehicle/cmd/release", ReleaseRequest(), timeout=2.0)
    if t.service == "manipulator":
        return lambda: stack.try_request("manipulator/cmd/stop", ArmStop(reason="fuzz"), 2.0)
    return None


def run_campaign(
    stack: FuzzStack,
    n: int,
    seed: int = 1,
    typed_n: int = 20,
    window: int = 16,
    progress: Callable[[KeyResult], None] | None = None,
) -> Campaign:
    """``n`` raw payloads and ``typed_n`` typed Bus requests per command key; the vehicle and
    arm are made safe again at the end."""
    camp = Campaign(pids_before=stack.pids(), bus_errors_before=stack.bus_errors())
    fuzzer = Fuzzer(stack.endpoint, VEHICLE, window=window)
    assert stack.bus is not None
    try:
        for t in command_topics():
            restarts = sum(stack.restarts().values())
            key_seed = seed * 1_000_003 + zlib.crc32(t.key.encode())
            result = fuzzer.run(t, KEY_PARAMS, payloads(t.type, n, key_seed), _settler(stack, t))
            run_typed(stack.bus, t, KEY_PARAMS, typed_hostile(t.type, typed_n, key_seed), result)
            result.restarts = sum(stack.restarts().values()) - restarts
            camp.results.append(result)
            if progress is not None:
                progress(result)
    finally:
        fuzzer.close()
    return camp


def finish(stack: FuzzStack, camp: Campaign) -> list[str]:
    """Make safe, wait for health, record pids and counters; returns what make_safe said."""
    said = stack.make_safe()
    stack.wait_ready(60.0)
    camp.pids_after = stack.pids()
    camp.restarts_after = stack.restarts()
    camp.bus_errors_after = stack.bus_errors()
    return said


def table(camp: Campaign) -> str:
    """Per key: sent, rejected with a reason, accepted, timeouts, crashes (restarts), rate."""
    head = (
        f"{'key':30} {'sent':>7} {'rejected':>8} {'(inval)':>8} {'accepted':>8} "
        f"{'timeouts':>8} {'crashes':>8} {'other':>6} {'rate/s':>7}"
    )
    lines = [head, "-" * len(head)]
    tot = KeyResult("total")
    for r in camp.results:
        rejected = r.classes["invalid"] + r.classes["rejected"] + r.classes["refused_timeout"]
        other = r.classes["no_reply"] + r.classes["bad_reply"] + r.classes["oracle"]
        crashes = r.restarts + r.classes["internal"]
        lines.append(
            f"{r.key:30} {r.sent:7d} {rejected:8d} {r.classes['invalid']:8d} "
            f"{r.classes['accepted']:8d} {r.classes['timeout']:8d} {crashes:8d} {other:6d} "
            f"{r.rate:7.0f}"
        )
        tot.sent += r.sent
        tot.classes.update(r.classes)
        tot.restarts += r.restarts
        tot.seconds += r.seconds
    rejected = tot.classes["invalid"] + tot.classes["rejected"] + tot.classes["refused_timeout"]
    other = tot.classes["no_reply"] + tot.classes["bad_reply"] + tot.classes["oracle"]
    lines.append("-" * len(head))
    lines.append(
        f"{'total':30} {tot.sent:7d} {rejected:8d} {tot.classes['invalid']:8d} "
        f"{tot.classes['accepted']:8d} {tot.classes['timeout']:8d} "
        f"{tot.restarts + tot.classes['internal']:8d} {other:6d} {tot.rate:7.0f}"
    )
    return "\n".join(lines)
