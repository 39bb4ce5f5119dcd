"""The ROV's physics alone (pure): buoyancy, thrust, damping, current, seabed contact."""

from __future__ import annotations

import math

import pytest

from sim.vehicle.physics import BodyState, Hull, RovPhysics

DT = 0.02
IDLE = [0.0] * 6


def run(ph: RovPhysics, seconds: float, commands: list[float] = IDLE) -> None:
    for _ in range(round(seconds / DT)):
        ph.step(DT, commands)


def test_slightly_buoyant_vehicle_rises_and_floats_at_the_surface():
    ph = RovPhysics(state=BodyState(down_m=3.0))
    ph.set_environment((0.0, 0.0, 0.0), 10.0)
    run(ph, 5.0)
    assert ph.state.heave_m_s < -0.02, "1 N of buoyancy lifts it"
    run(ph, 120.0)
    half = ph.hull.height_m / 2
    # afloat: nearly all of the hull under water, still (1 N is ~1 % of its displacement)
    assert half - 0.01 < ph.state.down_m < half
    assert abs(ph.state.heave_m_s) < 1e-3


def test_full_surge_reaches_the_speed_drag_allows():
    ph = RovPhysics()
    ph.set_environment((0.0, 0.0, 0.0), math.inf)
    ph.state.down_m = 5.0
    run(ph, 30.0, [1.0, 1.0, 1.0, 1.0, 0.0, 0.0])
    h = ph.hull
    force = h.max_surge_force_n
    lin, quad = h.linear_damping[0], h.quadratic_damping[0]
    expected = (-lin + math.sqrt(lin * lin + 4 * quad * force)) / (2 * quad)
    assert ph.state.surge_m_s == pytest.approx(expected, rel=0.01)
    assert 2.0 < expected < 2.1  # SIM_Submarine: 4 x 51.48 N against 48 N per (m/s)^2
    assert abs(ph.state.east_m) < 1e-6 and abs(ph.state.yaw_rad) < 1e-6, "pure surge stays straight"


def test_thrust_is_quadratic_with_an_esc_dead_band():
    # SIM_Submarine: output * |output| * 51.48 N, nothing within +-25 us of 1500
    h = Hull()
    assert h.thrust_n(1.0) == pytest.approx(51.48) and h.thrust_n(-1.0) == pytest.approx(-51.48)
    assert h.thrust_n(0.5) == pytest.approx(51.48 / 4)
    assert h.thrust_n(0.06) == 0.0 and h.thrust_n(-0.06) == 0.0
    weak = Hull(thrust_reverse_n=40.0)
    fwd, rev = RovPhysics(weak), RovPhysics(weak)
    for ph, u in ((fwd, 1.0), (rev, -1.0)):
        ph.set_environment((0.0, 0.0, 0.0), math.inf)
        ph.state.down_m = 5.0
        run(ph, 20.0, [u, u, u, u, 0.0, 0.0])
    assert -rev.state.surge_m_s < fwd.state.surge_m_s


@pytest.mark.parametrize("heading_deg", [0.0, 37.0, 200.0])
def test_a_drifting_vehicle_moves_with_the_current(heading_deg):
    ph = RovPhysics(
        Hull(cop_offset_m=0.0), BodyState(down_m=5.0, yaw_rad=math.radians(heading_deg))
    )
    ph.set_environment((0.2, -0.1, 0.0), math.inf)
    run(ph, 60.0, [0.0, 0.0, 0.0, 0.0, 0.02, 0.02])  # a little up-thrust: neutral in depth
    vn, ve, _ = ph.state.velocity_ned()
    assert vn == pytest.approx(0.2, abs=0.005)
    assert ve == pytest.approx(-0.1, abs=0.005)


def test_a_current_across_the_hull_turns_it():
    ph = RovPhysics(state=BodyState(down_m=5.0))
    ph.set_environment((0.0, 0.3, 0.0), math.inf)  # from the port side
    run(ph, 3.0)
    assert abs(ph.state.yaw_rate_rad_s) > 1e-3


def test_yaw_thrust_turns_in_place_clockwise():
    # symmetric thrusters: real ones push less in reverse, which adds a little surge
    ph = RovPhysics(Hull(thrust_reverse_n=Hull().thrust_forward_n), BodyState(down_m=5.0))
    ph.set_environment((0.0, 0.0, 0.0), math.inf)
    run(ph, 2.0, [-0.3, 0.3, -0.3, 0.3, 0.0, 0.0])
    assert ph.state.yaw_rate_rad_s > 0.3
    assert math.hypot(ph.state.north_m, ph.state.east_m) < 0.05


def test_the_seabed_stops_the_hull():
    ph = RovPhysics(state=BodyState(down_m=9.0))
    ph.set_environment((0.0, 0.0, 0.0), 10.0)
    run(ph, 20.0, [0.5, 0.5, 0.5, 0.5, -1.0, -1.0])  # dive and drive forward
    bottom = 10.0 - ph.hull.height_m / 2
    assert ph.contact
    assert ph.state.down_m == pytest.approx(bottom)
    assert ph.state.heave_m_s <= 0.0
    free = RovPhysics(state=BodyState(down_m=5.0))
    free.set_environment((0.0, 0.0, 0.0), math.inf)
    run(free, 20.0, [0.5, 0.5, 0.5, 0.5, 0.0, 0.0])
    assert ph.state.surge_m_s < 0.9 * free.state.surge_m_s, "friction on the seabed"


@pytest.mark.parametrize("dt", [1 / 20, 1 / 50, 1 / 400])
def test_the_step_is_stable_and_consistent_over_the_allowed_rates(dt):
    ph = RovPhysics(state=BodyState(down_m=5.0))
    ph.set_environment((0.1, 0.2, 0.0), math.inf)
    for _ in range(round(20.0 / dt)):
        ph.step(dt, [0.6, 0.4, 0.6, 0.4, -0.2, -0.2])
    s = ph.state
    assert all(
        math.isfinite(v) for v in (s.north_m, s.east_m, s.down_m, s.surge_m_s, s.yaw_rate_rad_s)
    )
    ref = RovPhysics(state=BodyState(down_m=5.0))
    ref.set_environment((0.1, 0.2, 0.0), math.inf)
    for _ in range(round(20.0 / 0.001)):
        ref.step(0.001, [0.6, 0.4, 0.6, 0.4, -0.2, -0.2])
    assert s.surge_m_s == pytest.approx(ref.state.surge_m_s, abs=0.02)
    assert s.down_m == pytest.approx(ref.state.down_m, abs=0.1)
