"""Dive start/stop decisions (pure state machine)."""

import pytest

from services.logger.trigger import DiveTrigger, TriggerRule, make_rule

S = 1_000_000_000


def test_always_starts_at_once_and_ignores_observations():
    t = DiveTrigger("always")
    assert t.begin(0) == "start" and t.recording
    assert t.observe(False, 10 * S) is None and t.tick(100 * S) is None and t.recording
    assert t.command("stop") == "stop" and not t.recording
    assert t.command("start") == "start"


def test_armed_starts_on_arming_and_ends_after_the_stop_delay():
    t = DiveTrigger("armed", stop_delay_s=10.0)
    assert t.begin(0) is None and not t.recording
    assert t.observe(False, 1 * S) is None
    assert t.observe(True, 2 * S) == "start"
    assert t.observe(True, 3 * S) is None
    assert t.observe(False, 4 * S) is None  # a brief disarm does not cut the dive
    assert t.observe(True, 9 * S) is None
    assert t.observe(False, 20 * S) is None
    assert t.tick(29 * S) is None
    assert t.tick(30 * S) == "stop" and not t.recording
    assert t.observe(None, 31 * S) is None  # a message without the field says nothing


def test_a_manual_start_holds_and_a_manual_stop_waits_for_the_next_activation():
    t = DiveTrigger("armed", stop_delay_s=0.0)
    assert t.command("start") == "start"
    assert t.observe(False, 1 * S) is None and t.recording  # held by hand
    assert t.command("stop") == "stop"
    t2 = DiveTrigger("armed", stop_delay_s=0.0)
    assert t2.observe(True, 0) == "start"
    assert t2.command("stop") == "stop"
    assert t2.observe(True, 1 * S) is None  # still armed: stays stopped
    assert t2.observe(False, 2 * S) is None
    assert t2.observe(True, 3 * S) == "start"  # armed again: a new dive
    with pytest.raises(ValueError, match="unknown dive action"):
        t2.command("pause")


def test_command_mode_only_follows_requests():
    t = DiveTrigger("command")
    assert t.begin(0) is None and t.observe(True, 0) is None
    assert t.command("start") == "start" and t.command("start") is None
    assert t.command("stop") == "stop" and t.command("stop") is None


def test_rules_read_dotted_fields_and_idle_values():
    armed = make_rule("armed")
    assert armed == TriggerRule("vehicle/telemetry", "armed", ())
    assert armed.active({"armed": True}) is True and armed.active({"armed": False}) is False
    assert armed.active({"mode": "x"}) is None and armed.active(None) is None
    mission = make_rule("mission")
    assert mission.key == "sequencer/state"
    assert mission.active({"state": "search"}) and not mission.active({"state": "idle"})
    assert not mission.active({"state": "done"})
    nested = make_rule("field", "blueos/status", "vehicle.state", ["parked"])
    assert nested.active({"vehicle": {"state": "diving"}}) is True
    assert nested.active({"vehicle": {"state": "parked"}}) is False
    assert nested.active({"vehicle": 3}) is None
    assert make_rule("always") is None and make_rule("command") is None
    with pytest.raises(ValueError, match="trigger_key and trigger_field"):
        make_rule("field")
