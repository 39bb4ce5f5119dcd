"""The ROV in the paper's 2 m/s bottom current (pure): hovering drifts, landed it holds by
friction only when pressed down hard enough, else it slides downstream."""

from __future__ import annotations

import math

import pytest

from sim.vehicle.physics import BodyState, Hull, RovPhysics
from sim.vehicle.simulator import sample_environment, world_environment
from sim.world import generate

DT = 0.02
SEABED_M = 10.0
ENV_EVERY = 5  # the environment is sampled at 10 Hz, as VehicleSim does


def _world(current_mps: float):
    return world_environment(
        generate({"depth_m": SEABED_M, "current_mps": current_mps, "current_heading_deg": 60.0})
    )


def _upstream_yaw() -> float:
    return math.radians(60.0) + math.pi  # nose into the current


def _fly(ph: RovPhysics, env, seconds: float, commands: list[float]) -> list[tuple]:
    track = []
    for i in range(round(seconds / DT)):
        if i % ENV_EVERY == 0:
            sample_environment(ph, env, i * DT)
        ph.step(DT, commands)
        track.append((ph.state.north_m, ph.state.east_m, ph.contact, ph.current_ned))
    return track


def _landed(hull: Hull | None = None) -> RovPhysics:
    h = hull or Hull()
    down = SEABED_M - h.height_m / 2 - h.skid_height_m
    return RovPhysics(h, BodyState(down_m=down, yaw_rad=_upstream_yaw()))


def _moved(ph: RovPhysics) -> float:
    return math.hypot(ph.state.north_m, ph.state.east_m)


def test_drag_is_quadratic_in_the_water_speed_and_beats_the_thrusters_broadside_at_2_mps():
    h = Hull()
    # F = 0.5 rho Cd A v^2: SIM_Submarine's equivalent sphere (A = 0.067 m^2), Cd 1.4 / 1.8
    assert h.quadratic_damping[0] == pytest.approx(0.5 * 1023.6 * 0.0674 * 1.4, rel=0.01)
    sway_2 = h.linear_damping[1] * 2.0 + h.quadratic_damping[1] * 2.0**2
    assert sway_2 > h.max_surge_force_n  # ~250 N against ~206 N of full lateral thrust


def test_hovering_broadside_in_2_mps_drifts_even_at_full_thrust_against_the_current():
    # the current from starboard; full lateral thrust into it (motors -1, 1, 1, -1 push to
    # starboard): ~206 N against ~250 N of broadside drag
    yaw = _upstream_yaw() - math.pi / 2
    ph = RovPhysics(state=BodyState(down_m=SEABED_M - 1.0, yaw_rad=yaw))
    track = _fly(ph, _world(2.0), 10.0, [-1.0, 1.0, 1.0, -1.0, -0.05, -0.05])
    assert not any(c for _, _, c, _ in track), "it hovers: no bottom contact"
    assert _moved(ph) > 1.0
    # downstream: along the current's heading
    heading = math.atan2(ph.state.east_m, ph.state.north_m)
    assert abs(math.remainder(heading - math.radians(60.0), math.tau)) < 0.6


def test_landed_with_enough_down_thrust_holds_within_5_cm_for_30_s():
    # the twin's own hull in a current it can resist: full down-thrust, no horizontal thrust
    ph = _landed()
    track = _fly(ph, _world(0.4), 30.0, [0.0, 0.0, 0.0, 0.0, -1.0, -1.0])
    assert all(c for _, _, c, _ in track[10:]), "bottom contact all along"
    assert max(math.hypot(n, e) for n, e, _, _ in track) < 0.05


def test_landed_without_down_thrust_slides_downstream():
    ph = _landed()
    _fly(ph, _world(0.4), 30.0, [0.0] * 6)
    assert _moved(ph) > 1.0


def _strong_hull(factor: float) -> Hull:
    """A hull whose vertical thrusters press it down with ``factor`` times the friction the
    worst drag of the 2 m/s run needs."""
    h = Hull()
    peak = 2.0 * 0.763 * 1.3  # 1/7 profile at the hull's centre (0.15 m up), gusts +25 %
    drag = h.linear_damping[1] * peak + h.quadratic_damping[1] * peak**2  # broadside, the worst
    down = factor * drag / h.friction + h.buoyancy_n
    return Hull(thrust_reverse_n=down / 2)


def test_in_2_mps_a_landed_hull_holds_when_pressed_down_hard_enough():
    ph = _landed(_strong_hull(1.2))
    track = _fly(ph, _world(2.0), 30.0, [0.0, 0.0, 0.0, 0.0, -1.0, -1.0])
    assert all(c for _, _, c, _ in track[10:])
    assert max(math.hypot(n, e) for n, e, _, _ in track) < 0.05


def test_in_2_mps_a_landed_hull_slides_when_the_friction_is_short():
    weak = _landed(_strong_hull(0.5))
    _fly(weak, _world(2.0), 30.0, [0.0, 0.0, 0.0, 0.0, -1.0, -1.0])
    assert _moved(weak) > 0.3
    # the twin's own hull: ~17 N of friction and ~65 N of thrust against ~190 N of drag
    own = _landed()
    _fly(own, _world(2.0), 30.0, [1.0, 1.0, 1.0, 1.0, -1.0, -1.0])
    assert _moved(own) > 1.0
    assert own.holding_force_n(36.0) == pytest.approx(0.5 * 35.0)


def test_skids_hold_the_hull_above_the_seabed():
    ph = RovPhysics(Hull(skid_height_m=0.25), BodyState(down_m=SEABED_M - 1.0))
    ph.set_environment((0.0, 0.0, 0.0), SEABED_M)
    for _ in range(round(20 / DT)):
        ph.step(DT, [0.0, 0.0, 0.0, 0.0, -1.0, -1.0])
    assert ph.contact
    assert ph.state.down_m == pytest.approx(SEABED_M - 0.15 - 0.25)
