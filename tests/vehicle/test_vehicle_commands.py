"""Command state machines: confirmation by ACK or HEARTBEAT, refusals with reasons, timeouts."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle.commands import CommandTracker, ParamTracker
from services.vehicle.state import VehicleState

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def test_accepted_ack_settles_and_runs_on_accept():
    t, st = CommandTracker(retry_s=1.0), VehicleState()
    seen = []
    cmd = t.submit(
        "arm", ARM, (1.0,), 0.0, 3.0, confirm=lambda s: s.armed, on_accept=lambda: seen.append(1)
    )
    assert [c.attempts for c, _ in t.due(0.0)] == [1]
    t.on_ack(ARM, mavlink.MAV_RESULT_ACCEPTED, 0.1, st)
    assert cmd.outcome.verdict == "accepted" and seen == [1] and not t.pending


def test_heartbeat_confirms_without_an_ack():
    t, st = CommandTracker(), VehicleState()
    cmd = t.submit("arm", ARM, (1.0,), 0.0, 3.0, confirm=lambda s: s.armed)
    t.on_state(st)
    assert cmd.outcome is None
    st.armed = True
    t.on_state(st)
    assert cmd.outcome.verdict == "accepted" and "HEARTBEAT" in cmd.outcome.detail


def test_refusal_carries_the_result_and_the_autopilots_words():
    t, st = CommandTracker(), VehicleState()
    t.on_text("old news", -10.0)
    cmd = t.submit("arm", ARM, (1.0,), 5.0, 3.0, confirm=lambda s: s.armed)
    t.on_text("PreArm: Leak Detected", 5.05)
    t.on_ack(ARM, mavlink.MAV_RESULT_FAILED, 5.1, st)
    assert cmd.outcome.verdict == "rejected"
    assert cmd.outcome.detail == (
        "COMMAND_ACK result MAV_RESULT_FAILED for arm (autopilot says: PreArm: Leak Detected)"
    )


def test_resend_with_rising_confirmation_then_timeout():
    t = CommandTracker(retry_s=1.0)
    cmd = t.submit("set_mode ALT_HOLD", mavlink.MAV_CMD_DO_SET_MODE, (1.0, 2.0), 0.0, 3.0)
    sent = []
    for step in range(0, 31):
        now = step / 10
        sent += [conf for _, conf in t.due(now)]
        t.expire(now)
    assert sent == [0, 1, 2]
    assert cmd.outcome.verdict == "timeout" and "within 3.0 s (3 sent)" in cmd.outcome.detail


def test_in_progress_waits_for_the_final_ack_and_one_command_at_a_time():
    t, st = CommandTracker(), VehicleState()
    cmd = t.submit("arm", ARM, (1.0,), 0.0, 3.0)
    t.due(0.0)
    t.on_ack(ARM, mavlink.MAV_RESULT_IN_PROGRESS, 0.1, st)
    assert t.due(1.5) == [] and cmd.outcome is None
    try:
        t.submit("arm", ARM, (1.0,), 0.2, 3.0)
        raise AssertionError("a second arm was accepted")
    except ValueError as exc:
        assert "another arm is in progress" in str(exc)
    t.on_ack(ARM, mavlink.MAV_RESULT_ACCEPTED, 1.6, st)
    assert cmd.outcome.verdict == "accepted"


def test_fail_all_rejects_with_the_reason():
    t = CommandTracker()
    cmd = t.submit("arm", ARM, (1.0,), 0.0, 3.0)
    t.fail_all("autopilot link lost (no HEARTBEAT for 3.1 s)")
    assert cmd.outcome.verdict == "rejected" and "link lost" in cmd.outcome.detail


def test_params_read_set_and_refused_set():
    p = ParamTracker(retry_s=1.0)
    read = p.submit("FS_GCS_ENABLE", None, 0.0, 3.0)
    assert p.due(0.0) == [read] and p.due(0.5) == []
    p.on_value("fs_gcs_enable", 2.0)
    assert read.outcome.verdict == "accepted" and read.outcome.value == 2.0
    write = p.submit("FS_GCS_ENABLE", 3.0, 1.0, 3.0)
    p.on_value("FS_GCS_ENABLE", 2.0)  # an older value still on the way: not the answer
    assert write.outcome is None
    p.expire(4.1)
    assert (
        write.outcome.verdict == "rejected"
        and "reports FS_GCS_ENABLE = 2, not 3" in write.outcome.detail
    )
    missing = p.submit("NO_SUCH", None, 5.0, 3.0)
    p.expire(8.1)
    assert (
        missing.outcome.verdict == "timeout"
        and "no PARAM_VALUE for NO_SUCH" in missing.outcome.detail
    )
