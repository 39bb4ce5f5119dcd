"""The tether-loss policy without I/O: when the tether counts as lost, what the vehicle asks the
autopilot (ALT_HOLD at the present depth, then SURFACE), what it refuses, and that nothing
ArduSub counts as a GCS heartbeat is sent while the surface is gone."""

from __future__ import annotations

import msgspec
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle import PARAMS
from services.vehicle.core import CoreSettings, VehicleCore
from services.vehicle.tether import MOTION_COMMANDS, TetherPolicy, TetherSettings, step
from shared.messages import SurfaceHeartbeat, TetherState, decode, encode
from tests.vehicle.mav import ALT_HOLD, MANUAL, SURFACE, Autopilot

SET_MODE = mavlink.MAV_CMD_DO_SET_MODE


def policy(**kw) -> TetherPolicy:
    return TetherPolicy(TetherSettings(**kw), now=0.0, wall=0.0)


def test_waiting_until_a_surface_is_heard_unless_required():
    p = policy(timeout_s=3.0)
    assert p.update(100.0, 100.0) == [] and p.link == "waiting" and p.gcs_alive
    strict = policy(timeout_s=3.0, require_surface=True)
    assert strict.update(2.9, 2.9) == [] and strict.link == "waiting"
    (event,) = strict.update(3.0, 3.0)
    assert event.kind == "lost" and "require_surface" in event.text
    assert strict.link == "lost" and not strict.gcs_alive and strict.action == "hold"


def test_hold_then_surface_timeline_and_restore():
    p = policy(timeout_s=3.0, surface_after_s=30.0)
    p.on_heartbeat("surface", 1.0)
    assert p.update(1.0, 1.0) == [] and p.link == "linked"
    assert p.update(3.9, 3.9) == []  # 2.9 s old: still linked
    (lost,) = p.update(4.0, 4.0)
    assert lost.kind == "lost" and "surface" in lost.text and "surfacing in 30 s" in lost.text
    assert (p.link, p.action, p.gcs_alive, p.losses) == ("lost", "hold", False, 1)
    assert p.update(33.9, 33.9) == [] and p.action == "hold"
    (surface,) = p.update(34.0, 34.0)
    assert surface.kind == "surface" and p.action == "surface"
    msg = p.message(40.0, 40.0, 123)
    assert (msg.link, msg.action, msg.gcs_heartbeat, msg.surface_in_s) == (
        "lost",
        "surface",
        False,
        0.0,
    )
    assert msg.lost_for_s == pytest.approx(36.0) and msg.heartbeat_age_s == pytest.approx(39.0)
    p.on_heartbeat("surface", 41.0)
    (back,) = p.update(41.0, 41.0)
    assert back.kind == "restored" and (p.link, p.action, p.gcs_alive) == ("linked", "none", True)


def test_wall_time_judges_the_tether_and_the_service_clock_the_policy():
    """In a 10x simulation the surface beats in real time; T is the vehicle's own time."""
    p = policy(timeout_s=3.0, surface_after_s=30.0)
    p.on_heartbeat("s", 0.0)
    assert p.update(25.0, 2.5) == []  # 25 s of sim time, 2.5 s of wall time: linked
    (lost,) = p.update(30.0, 3.0)
    (surface,) = p.update(60.0, 6.0)  # 30 s of sim time later (3 s of wall time)
    assert (lost.kind, surface.kind) == ("lost", "surface")


@pytest.mark.parametrize(
    ("name", "after", "at_loss", "much_later"),
    [
        ("hold", 0.0, "hold", "hold"),
        ("surface", 30.0, "surface", "surface"),
        ("hold_then_surface", 0.0, "surface", "surface"),
        ("hold_then_surface", 30.0, "hold", "surface"),
    ],
)
def test_each_policy(name, after, at_loss, much_later):
    p = policy(policy=name, surface_after_s=after, timeout_s=3.0)
    p.on_heartbeat("s", 0.0)
    p.update(1.0, 1.0)
    p.update(3.0, 3.0)
    assert p.link == "lost" and p.action == at_loss
    p.update(1000.0, 1000.0)
    assert p.action == much_later


def test_refusals_name_the_reason_only_while_lost():
    p = policy()
    p.on_heartbeat("s", 0.0)
    p.update(0.0, 0.0)
    assert p.refusal("vehicle/cmd/move") is None
    p.update(10.0, 10.0)
    why = p.refusal("vehicle/cmd/move")
    assert why is not None and "tether is lost" in why and "holding depth" in why
    assert {"move", "goto", "hold_depth", "set_mode", "arm"} <= MOTION_COMMANDS
    assert "disarm" not in MOTION_COMMANDS  # always allowed: the safe command


def test_bad_settings_are_refused_naming_the_value():
    with pytest.raises(ValueError, match="tether_policy 'drift'"):
        TetherSettings(policy="drift")
    with pytest.raises(ValueError, match="tether_timeout_s"):
        TetherSettings(timeout_s=0.0)
    config = PARAMS.defaults()
    s = TetherSettings.of(config)
    assert (s.timeout_s, s.policy, s.require_surface) == (3.0, "hold_then_surface", False)


def test_messages_round_trip_and_refuse_bad_fields():
    beat = SurfaceHeartbeat(stamp_ns=1, station="surface-1", seq=3, period_s=0.5)
    assert decode(encode(beat), SurfaceHeartbeat) == beat
    state = policy().message(0.0, 0.0, 5)
    assert decode(encode(state), TetherState) == state
    for bad in (b'{"station": "a/b"}', b'{"station": "a", "seq": -1}', b'{"seq": 1}'):
        with pytest.raises(msgspec.ValidationError):
            msgspec.json.decode(bad, type=SurfaceHeartbeat)


class Vehicle:
    """A VehicleCore fed by an autopilot that confirms modes, with the policy stepped on it."""

    def __init__(self, **tether) -> None:
        self.core = VehicleCore(CoreSettings())
        self.ap = Autopilot()
        self.policy = TetherPolicy(TetherSettings(**tether), 0.0, 0.0)
        self.mode, self.armed, self.depth = ALT_HOLD, True, 4.0
        self.sent: list = []
        self.notes: list[str] = []
        self.now = 0.0
        self.answers = True  # the autopilot switches modes when asked

    def tick(self, seconds: float, heartbeat: bool) -> None:
        end = self.now + seconds
        while self.now < end - 1e-9:
            self.now = round(self.now + 0.05, 6)
            if heartbeat:
                self.policy.on_heartbeat("surface", self.now)
            self.core.receive(self.ap.heartbeat(self.armed, self.mode), self.now)
            self.core.receive(self.ap.depth(self.depth, int(self.now * 1000) + 1), self.now)
            self.core.supervise(self.now)
            self.notes += step(self.policy, self.core, self.now, self.now)
            if self.policy.gcs_alive:
                self.core.heartbeat()
                self.core.manual_tick(self.now)
            for msg in self.core.take_outbox():
                self.sent.append(msg)
                if self.answers and msg.get_type() == "COMMAND_LONG" and msg.command == SET_MODE:
                    self.mode = int(msg.param2)  # the autopilot switches and acks
                    self.core.receive(self.ap.ack(SET_MODE, 0), self.now)

    def take(self, name: str) -> list:
        out = [m for m in self.sent if m.get_type() == name]
        self.sent = [m for m in self.sent if m.get_type() != name]
        return out


def test_on_the_core_lost_holds_the_present_depth_goes_quiet_then_surfaces():
    v = Vehicle(timeout_s=1.0, surface_after_s=5.0)
    v.mode = MANUAL
    v.tick(2.0, heartbeat=True)
    assert v.take("HEARTBEAT") and v.take("MANUAL_CONTROL")
    v.tick(0.95, heartbeat=False)
    assert v.policy.link == "linked"
    v.sent.clear()
    v.tick(0.1, heartbeat=False)  # lost 1 s after the last heartbeat
    assert v.policy.link == "lost"
    modes = [int(m.param2) for m in v.take("COMMAND_LONG") if m.command == SET_MODE]
    assert modes == [ALT_HOLD]
    assert v.core.holds.depth is not None and v.core.holds.depth.depth_m == pytest.approx(4.0)
    (neutral,) = v.take("MANUAL_CONTROL")  # one neutral at the loss, then nothing
    assert (neutral.x, neutral.y, neutral.z, neutral.r) == (0, 0, 500, 0)
    assert v.take("HEARTBEAT") == []
    v.tick(3.0, heartbeat=False)
    assert v.take("HEARTBEAT") == [] and v.take("MANUAL_CONTROL") == []
    assert v.take("SET_POSITION_TARGET_GLOBAL_INT")  # the depth hold streams
    v.tick(2.0, heartbeat=False)  # 5 s after the loss (at 3 s): SURFACE
    modes = [int(m.param2) for m in v.take("COMMAND_LONG") if m.command == SET_MODE]
    assert modes == [SURFACE] and v.mode == SURFACE and v.core.holds.depth is None
    assert any("surfacing" in n for n in v.notes)
    v.tick(1.0, heartbeat=True)  # back: GCS traffic again, the vehicle stays surfacing
    assert v.policy.link == "linked" and v.take("HEARTBEAT") and v.take("MANUAL_CONTROL")
    assert v.mode == SURFACE


def test_a_disarmed_vehicle_is_left_alone_and_an_unanswered_ask_does_not_flood():
    v = Vehicle(timeout_s=1.0, policy="surface")
    v.armed, v.mode = False, MANUAL
    v.tick(1.0, heartbeat=True)
    v.tick(2.0, heartbeat=False)
    assert v.policy.link == "lost" and v.take("COMMAND_LONG") == []
    v.armed, v.answers = True, False  # armed again, an autopilot that never answers
    v.tick(10.0, heartbeat=False)
    asks = [m for m in v.take("COMMAND_LONG") if m.command == SET_MODE]
    assert all(int(m.param2) == SURFACE for m in asks)
    # the command tracker's resends (1 s) and a new ask every 2 s after each timeout (3 s)
    assert 3 <= len(asks) <= 12


def test_surfacing_ends_when_ardusub_leaves_surface_at_the_surface():
    """ArduSub switches SURFACE to ALT_HOLD at the surface: the policy does not ask again."""
    v = Vehicle(timeout_s=1.0, policy="surface")
    v.tick(1.0, heartbeat=True)
    v.tick(2.0, heartbeat=False)
    assert v.mode == SURFACE
    v.mode = ALT_HOLD  # at the surface
    v.sent.clear()
    v.tick(6.0, heartbeat=False)
    assert [m for m in v.take("COMMAND_LONG") if m.command == SET_MODE] == []
    assert v.mode == ALT_HOLD
