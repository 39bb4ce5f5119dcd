"""Landing without I/O: the contact detector, the hold-down throttle, and the land/lift phases
of a VehicleCore on a small vertical plant that answers mode changes like ArduSub."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from services.vehicle.core import Refused
from services.vehicle.landing import (
    ContactDetector,
    LandingSettings,
    descent_target,
    hold_down_z,
    joystick_gain,
)
from services.vehicle.motion import Axes
from tests.vehicle.mav import ALT_HOLD, MANUAL, STABILIZE
from tests.vehicle.test_vehicle_core import Rig

S = LandingSettings()
SEABED_M = 10.0


# -- the detector ------------------------------------------------------------------------
def feed(det: ContactDetector, samples, t0: float = 0.0, dt: float = 0.05) -> list[bool]:
    out = []
    for i, (alt, v, push) in enumerate(samples):
        det.update(t0 + i * dt, alt, v, push)
        out.append(det.contact)
    return out


def test_contact_needs_low_still_and_pushing_for_the_settle_time():
    det = ContactDetector(S)
    seen = feed(det, [(0.02, 0.01, True)] * 12)
    assert seen.index(True) == 10  # 0.5 s of samples at 20 Hz
    for alt, v, push in (
        (0.3, 0.0, True),
        (0.02, 0.2, True),
        (0.02, 0.0, False),
        (None, 0.0, True),
    ):
        det = ContactDetector(S)
        assert not any(feed(det, [(alt, v, push)] * 40)), (alt, v, push)
    det = ContactDetector(S)
    assert not any(
        feed(det, [(0.02, 0.0, True)] * 8 + [(0.02, 0.3, True)] + [(0.02, 0.0, True)] * 8)
    )


def test_contact_is_lost_only_above_the_release_altitude():
    det = ContactDetector(S)
    feed(det, [(0.0, 0.0, True)] * 12)
    assert det.contact
    assert det.update(1.0, 0.18, -0.1, False) is False and det.contact  # between: kept
    assert det.update(1.05, None, None, False) is False and det.contact  # no reading: kept
    assert det.update(1.1, 0.25, -0.1, False) is True and not det.contact


def test_descent_target_runs_at_the_rate_and_leads_the_vehicle_by_at_most_the_lead():
    assert descent_target(5.0, 5.0, 0.25, 0.4, 0.3, 50.0) == pytest.approx(5.1)
    assert descent_target(5.3, 5.0, 0.25, 0.4, 0.3, 50.0) == pytest.approx(5.3)  # lead
    assert descent_target(49.9, 49.9, 0.25, 1.0, 0.3, 50.0) == 50.0  # rated depth


def test_hold_down_z_is_the_thrust_fraction_through_arduSubs_joystick_scaling():
    assert hold_down_z(0.3, 0.5, 1.0) == 200  # (500 - z) / 500 * gain * JS_THR_GAIN = 0.3
    assert hold_down_z(0.3, 1.0, 1.0) == 350
    assert hold_down_z(0.0, 0.5, 1.0) == 500
    assert hold_down_z(0.9, 0.5, 1.0) == 0  # more than the gain allows: full stick down
    assert joystick_gain({}) == (0.5, 1.0)
    assert joystick_gain({"JS_GAIN_DEFAULT": 0.8, "JS_THR_GAIN": 2.0}) == (0.8, 2.0)


# -- the phases on a VehicleCore -----------------------------------------------------------
class Plant:
    """One vertical axis: ALT_HOLD follows the streamed depth target (0.4 m/s at most),
    STABILIZE sinks with the throttle below neutral; the hull stops on the seabed. Answers
    DO_SET_MODE with an ACK and the new mode; streams depth (with vz) and the echosounder
    (a Ping: 0.3 m minimum range, mounted at the hull's bottom) at 20 Hz."""

    def __init__(self, rig: Rig, depth_m: float, follows_target: bool = True) -> None:
        self.rig, self.depth, self.v = rig, depth_m, 0.0
        self.target = depth_m
        self.follows_target = follows_target
        self.seabed = SEABED_M
        self.lift_by_m = 0.0  # a push off the seabed (a wave, the current)
        self.z_sent: list[int] = []
        self._t = 0.0

    def __call__(self, rig: Rig) -> None:
        for m in rig.take("COMMAND_LONG"):
            if m.command == mavlink.MAV_CMD_DO_SET_MODE:
                rig.mode = int(m.param2)
                rig.rx(rig.ap.ack(m.command, 0))
        for m in rig.take("SET_POSITION_TARGET_GLOBAL_INT"):
            self.target = -m.alt
        for m in rig.take("MANUAL_CONTROL"):
            self.z_sent.append(m.z)
        if rig.now - self._t < 0.05 - 1e-9:
            return
        dt, self._t = rig.now - self._t, rig.now
        if rig.mode == ALT_HOLD and self.follows_target:
            self.v = max(-0.4, min(0.4, 1.0 * (self.target - self.depth)))
        elif rig.mode == STABILIZE:
            z = self.z_sent[-1] if self.z_sent else 500
            self.v = (500 - z) / 500 * 0.5 - 0.02  # sinking with the thrust, buoyant at neutral
        else:
            self.v = 0.0
        self.depth = min(self.depth + self.v * dt, self.seabed - self.lift_by_m)
        if self.depth >= self.seabed - self.lift_by_m - 1e-9 and self.v > 0:
            self.v = 0.0  # resting: the hull cannot go through
        alt = self.seabed - self.depth
        rig.rx(
            rig.ap.parsed(
                mavlink.MAVLink_global_position_int_message(
                    1000, 0, 0, 0, int(-self.depth * 1000), 0, 0, int(self.v * 100), 0xFFFF
                )
            )
        )
        cm = int(round(alt * 100))
        rig.rx(rig.ap.distance(cm, quality=100 if cm >= 30 else 1))


def landing_rig(depth_m: float = 9.5, mode: int = ALT_HOLD, **plant) -> tuple[Rig, Plant]:
    rig = Rig()
    rig.connect(armed=True, mode=mode)
    p = Plant(rig, depth_m, **plant)
    rig.run(0.5, each=p)
    rig.sent.clear()
    return rig, p


def until(rig: Rig, plant: Plant, what, timeout_s: float) -> float:
    start = rig.now
    while not what():
        assert rig.now - start < timeout_s, f"not within {timeout_s} s"
        rig.run(0.05, each=plant)
    return rig.now - start


def test_land_descends_sees_contact_holds_down_and_lifts_back():
    rig, plant = landing_rig()
    core = rig.core
    core.hold_altitude(0.5, rig.now)
    ticket = core.land("land", 0.3, 0.25, rig.now)
    assert (
        ticket.outcome.verdict == "accepted" and "descending from 9.50 m" in ticket.outcome.detail
    )
    assert core.telemetry(rig.now, 0).landing == "descending"
    took = until(rig, plant, lambda: core.lander.phase == "landed", 20.0)
    assert took >= 0.5 / 0.25  # never faster than asked
    tm = core.telemetry(rig.now, 0)
    assert tm.bottom_contact and tm.mode == "STABILIZE" and plant.depth == pytest.approx(SEABED_M)
    assert tm.altitude_valid and tm.altitude_source == "seabed_memory"
    assert tm.altitude_m == pytest.approx(0.0, abs=0.02) and tm.seabed_depth_m == pytest.approx(
        SEABED_M, abs=0.02
    )
    assert tm.depth_target_m is None  # ALT_HOLD's target no longer streamed
    plant.z_sent.clear()
    rig.run(3.0, each=plant)
    assert plant.z_sent and set(plant.z_sent) == {200}  # 0.3 of full thrust at gain 0.5
    assert core.lander.phase == "landed" and core.lander.landings == 1
    # x/y stay free: a small move goes out with the hold-down throttle
    core.move(Axes(x=100), 1.0, rig.now)
    plant.z_sent.clear()
    rig.run(0.5, each=plant)
    assert core.motion.sent.as_tuple() == (100, 0, 200, 0)

    lift = core.land("lift", 0.3, 0.25, rig.now)
    rig.run(0.2, each=plant)
    assert lift.outcome.verdict == "accepted" and "0.50 m above" in lift.outcome.detail
    assert core.telemetry(rig.now, 0).landing in ("lifting", "hover")
    until(rig, plant, lambda: core.lander.phase == "hover", 20.0)
    tm = core.telemetry(rig.now, 0)
    assert tm.mode == "ALT_HOLD" and tm.altitude_m == pytest.approx(0.5, abs=0.1)
    assert tm.altitude_target_m == 0.5 and not tm.bottom_contact
    assert tm.manual_sent[2] == 500


def test_contact_lost_while_landed_presses_back_down():
    rig, plant = landing_rig()
    rig.core.land("land", 0.3, 0.25, rig.now)
    until(rig, plant, lambda: rig.core.lander.phase == "landed", 20.0)
    plant.lift_by_m = 0.3  # pushed off the seabed
    rig.run(0.3, each=plant)
    plant.lift_by_m = 0.0
    until(rig, plant, lambda: not rig.core.lander.bottom_contact, 5.0)
    assert rig.core.lander.phase == "descending" and rig.core.lander.pressing
    until(rig, plant, lambda: rig.core.lander.phase == "landed", 10.0)
    assert any("landed again" in n for n in rig.core.take_notes())


def test_no_contact_within_the_timeout_gives_up_and_holds_the_present_depth():
    rig = Rig(landing=LandingSettings(land_timeout_s=5.0))
    rig.connect(armed=True, mode=ALT_HOLD)
    plant = Plant(rig, 9.5, follows_target=False)  # stuck (on a rock?) 0.5 m up
    rig.run(0.5, each=plant)
    rig.core.land("land", 0.3, 0.25, rig.now)
    until(rig, plant, lambda: rig.core.lander.phase == "hover", 10.0)
    tm = rig.core.telemetry(rig.now, 0)
    assert not tm.bottom_contact and tm.depth_target_m == pytest.approx(9.5, abs=0.01)
    assert any("no seabed contact seen within 5 s" in n for n in rig.core.take_notes())


def test_land_from_manual_switches_to_alt_hold_first_and_a_disarm_ends_it():
    rig, plant = landing_rig(mode=MANUAL)
    ticket = rig.core.land("land", 0.3, 0.25, rig.now)
    assert ticket.outcome is None  # waiting for ALT_HOLD
    rig.run(0.2, each=plant)
    assert ticket.outcome.verdict == "accepted" and rig.mode == ALT_HOLD
    rig.armed = False
    rig.run(1.2, each=plant)
    assert rig.core.lander.phase == "hover"
    assert any("landing ended: the vehicle disarmed" in n for n in rig.core.take_notes())


@pytest.mark.parametrize(
    ("setup", "args", "reason"),
    [
        ("disarmed", ("land", 0.3, 0.25), "needs the vehicle armed"),
        ("no_range", ("land", 0.3, 0.25), "needs the seabed in sight"),
        ("ok", ("land", 1.5, 0.25), "down_thrust must be a fraction in 0..1"),
        ("ok", ("land", math.nan, 0.25), "down_thrust must be a fraction in 0..1"),
        ("ok", ("land", 0.3, 0.0), "max_descent_m_s must be in 0..2 m/s"),
        ("ok", ("hover", 0.3, 0.25), "action must be 'land' or 'lift'"),
        ("manual_off", ("land", 0.3, 0.25), "manual_control = off"),
    ],
)
def test_land_refusals_send_nothing(setup, args, reason):
    rig = Rig(**({"manual_control": "off"} if setup == "manual_off" else {}))
    rig.connect(armed=setup != "disarmed", mode=ALT_HOLD)
    if setup != "no_range":
        Plant(rig, 9.5)(rig)
        rig.now = 0.1
        Plant(rig, 9.5)(rig)
    rig.core.take_outbox()
    with pytest.raises(Refused, match=reason):
        rig.core.land(*args, rig.now)
    assert rig.core.take_outbox() == []


def test_lift_when_hovering_is_a_no_op_and_a_lost_link_is_refused():
    rig, plant = landing_rig()
    assert (
        rig.core.land("lift", 0.3, 0.25, rig.now).outcome.detail == "not landed: hovering already"
    )
    rig.run(5.0, heartbeats=False)
    with pytest.raises(Refused, match="autopilot link lost"):
        rig.core.land("lift", 0.3, 0.25, rig.now)


def test_a_release_altitude_below_the_contact_altitude_is_refused():
    with pytest.raises(ValueError, match=r"release_altitude_m \(0.1 m\) must be above"):
        LandingSettings(contact_altitude_m=0.12, release_altitude_m=0.1)


def test_neutral_pilot_input_keeps_the_hold_down_and_a_deflection_wins():
    rig, plant = landing_rig()
    rig.core.land("land", 0.3, 0.25, rig.now)
    until(rig, plant, lambda: rig.core.lander.phase == "landed", 20.0)

    def pilot(z: int):
        def each(r: Rig) -> None:
            plant(r)
            r.core.on_pilot(Axes(x=20, z=z), r.now, "station")  # teleop streams, always

        return each

    rig.run(1.0, each=pilot(500))
    assert rig.core.motion.sent.as_tuple() == (20, 0, 200, 0)  # neutral sticks: still pressed
    rig.run(0.2, each=pilot(800))
    assert rig.core.motion.sent.as_tuple() == (20, 0, 800, 0)  # the pilot climbs: his z
