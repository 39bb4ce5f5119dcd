"""Every command key of the topic table, fuzzed on a running simulated stack (real processes).

300 malformed or random payloads per key as raw Zenoh queries (tests/deploy/fuzzgen.py) and 20
typed hostile requests through the Bus: each is answered — an error with a reason (``invalid``
exactly when the shared codec refuses the bytes) or a legitimate accept — with no timeout and
no internal error; afterwards every service is the same process (no restart), healthy, the
vehicle disarmed and the arm vented, and valid commands still work. tests/bench/fuzz.py runs
the same with 10,000 per key.
"""

from __future__ import annotations

import pytest

from tests.deploy.campaign import finish, run_campaign, table
from tests.deploy.fuzzstack import FuzzStack, command_topics

N = 300
TYPED_N = 20


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = FuzzStack(tmp_path_factory.mktemp("fuzz"))
    try:
        s.start(timeout_s=90.0)
        yield s
    finally:
        s.stop()


def launcher_restarts(stack: FuzzStack) -> dict[str, int]:
    """The restart counters as the launcher's health on the bus last said them."""
    h = stack.health.get("launcher")
    assert h is not None, "no health from the launcher on the bus"
    return {k: v for k, v in h.counters.items() if k.startswith("restarts.")}


# ~20 s on a quiet machine; 128 s beside a load average of 15, over 300 s beside a second suite
# and two busy loops: the campaign's work, not a hang (each reply is checked for one itself)
@pytest.mark.timeout(900)
def test_every_command_key_answers_fuzz_with_reasons_and_nothing_breaks(stack):
    camp = run_campaign(stack, N, seed=7, typed_n=TYPED_N)
    print(table(camp))
    assert stack.exits() == []  # first: a service that went down explains the rest

    # every command of the topic table was fuzzed, and each had a server in the stack
    assert camp.keys == {t.key for t in command_topics()}
    for r in camp.results:
        assert r.sent == N + TYPED_N, r.key
        assert r.classes["no_reply"] == 0, f"nobody serves {r.key}: add it to the fuzz stack"
        assert r.classes["invalid"] > N // 3, f"{r.key}: too few payloads refused as invalid"
    assert camp.failures() == []

    said = finish(stack, camp)
    # no service went down: none exited (the launcher saw no exit status), none was restarted
    # (its restart counters, also in the launcher's health), each is the process it was
    assert stack.exits() == []
    assert set(camp.restarts_after.values()) == {0}
    assert launcher_restarts(stack) == {f"restarts.{s}": 0 for s in stack.services}
    assert camp.pids_after == camp.pids_before, said
    assert all(p for p in camp.pids_after.values())
    assert camp.bus_errors_after == camp.bus_errors_before  # no handler raised
    assert stack.telemetry is not None and not stack.telemetry.armed
    assert stack.truth is not None and not stack.truth.armed and stack.truth.autopilot_up
    assert stack.arm_state is not None and stack.arm_state.motion == "vented"
    assert stack.check_valid_commands() == {
        "vehicle/cmd/disarm": "Accepted",
        "manipulator/cmd/vent": "ArmCommandReply",
        "camera/{camera}/info": "CameraInfo",
        "logger/dive": "DiveReply",
        "teleop/{station}/lease": "LeaseReply",
    }
