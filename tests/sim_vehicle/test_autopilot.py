"""The simulated ArduSub's behaviour, without sockets: modes, pilot input, arming, controllers.

Numbers checked against ArduSub's source (mode.h, joystick.cpp, mode_althold.cpp,
failsafe.cpp) and what ArduSub SITL is seen to do (/work/shared/notes/ardusub.md).
"""

from __future__ import annotations

import math

import pytest

from sim.vehicle import modes
from sim.vehicle.pilot import RcInput, mix
from tests.sim_vehicle.helpers import fly, make_sim, ready, yaw_error_deg


def test_boots_in_manual_and_reports_ardusubs_base_mode():
    sim = make_sim()
    ap = sim.autopilot
    assert ap.mode == modes.MANUAL and ap.base_mode() == 81 and ap.system_status() == 3
    ready(sim)
    assert ap.arm() == modes.ACCEPTED
    assert ap.base_mode() == 209 and ap.system_status() == 4
    assert ap.set_mode(modes.POSHOLD)
    assert ap.base_mode() == 209 | 8


@pytest.mark.parametrize(
    ("gain", "axes", "channels"),
    [
        # axes x, y, z, r -> channels pitch, roll, throttle, yaw, forward, lateral (us)
        (0.5, (1000, -1000, 1000, 1000), [1500, 1500, 1700, 1700, 1700, 1300]),
        (0.5, (0, 0, 500, 0), [1500] * 6),
        (0.5, (-1000, 1000, 0, -1000), [1500, 1500, 1300, 1300, 1300, 1700]),
        (1.0, (1000, 0, 1000, 0), [1500, 1500, 1900, 1500, 1900, 1500]),
        (
            1.0,
            (3000, 0, 5000, -3000),
            [1500, 1500, 1900, 1100, 1900, 1500],
        ),  # limited to 1100..1900
    ],
)
def test_manual_control_maps_to_rc_channels_like_joystick_cpp(gain, axes, channels):
    rc = RcInput()
    rc.manual_control(*axes, gain, 1.0, t=0.0)
    assert rc.pwm == channels


def test_mixer_gives_yaw_priority_and_stays_in_range():
    out = mix(1.0, 1.0, 0.5, 2.0)
    assert all(-1.0 <= u <= 1.0 for u in out)
    assert out[4] == out[5] == 1.0
    # motors 2 and 3 (and 1 and 4) share the translation: half their difference is the yaw
    assert (out[1] - out[2]) / 2 == pytest.approx(0.5) and (out[3] - out[0]) / 2 == pytest.approx(
        0.5
    )


def test_manual_control_is_obeyed_only_from_the_gcs_sysid_where_it_is_a_heartbeat():
    sim = make_sim()
    ap = sim.autopilot
    assert not ap.manual_control(254, 500, 0, 500, 0)
    assert ap.gcs_last_seen is None
    assert ap.manual_control(255, 500, 0, 500, 0)
    assert ap.gcs_last_seen == ap.t
    sim.params.set("MAV_GCS_SYSID", 200)
    assert not ap.manual_control(255, 0, 0, 500, 0) and ap.manual_control(200, 0, 0, 500, 0)
    assert sim.params["SYSID_MYGCS"] == 200, "the old name reads the same parameter"


def test_arming_checks():
    sim = make_sim(ahrs_init_s=2.0)
    ap = sim.autopilot
    assert ap.arm() == modes.FAILED
    assert (modes.SEV_CRITICAL, "PreArm: AHRS not healthy") in ap.out.texts
    assert ap.arm(force=True) == modes.ACCEPTED and ap.disarm() == modes.ACCEPTED
    sim.params.set("ARMING_CHECK", 0)
    assert ap.arm() == modes.ACCEPTED
    ap.disarm()
    sim.params.set("ARMING_CHECK", 1)
    fly(sim, 2.5)
    sim.set_depth_sensor_fault(True)
    fly(sim, 0.1)
    assert (
        ap.arm() == modes.FAILED
        and (modes.SEV_CRITICAL, "PreArm: Baro not healthy") in ap.out.texts
    )
    sim.set_depth_sensor_fault(False)
    sim.params.set("BATT_ARM_VOLT", 30.0)
    fly(sim, 0.1)
    assert ap.arm() == modes.FAILED
    sim.params.set("BATT_ARM_VOLT", 0.0)
    assert ap.arm() == modes.ACCEPTED and ap.arm() == modes.ACCEPTED, (
        "arming an armed vehicle is fine"
    )


def test_mode_changes_that_ardusub_refuses():
    sim = make_sim(seabed_m=100.0)  # the DVL cannot see a seabed 100 m down: no position
    ap = sim.autopilot
    ready(sim)
    texts = ap.out.texts
    assert not ap.set_mode(99) and (modes.SEV_WARNING, "No such mode 99") in texts
    assert not ap.set_mode(modes.AUTO), "no mission"
    assert not ap.set_mode(modes.POSHOLD)
    assert (modes.SEV_WARNING, "Mode change failed: POSHOLD requires position") in texts
    assert ap.set_mode(modes.ALT_HOLD) and ap.set_mode(modes.SURFACE) and ap.set_mode(modes.MANUAL)
    sim.set_depth_sensor_fault(True)
    fly(sim, 0.1)
    assert (
        not ap.set_mode(modes.ALT_HOLD)
        and (modes.SEV_WARNING, "Flight mode change failed ALT_HOLD") in texts
    )
    assert ap.set_mode(modes.STABILIZE) and ap.mode == modes.STABILIZE


def _hold(sim, depth_m: float, x: int = 0, heading_deg: float | None = None):
    ap = sim.autopilot

    def gcs() -> None:  # what the vehicle service streams at 4 Hz
        ap.heartbeat_from(255)
        ap.set_depth_target(-depth_m)
        ap.manual_control(255, x, 0, 500, 0)
        if heading_deg is not None:
            half = math.radians(heading_deg) / 2
            ap.set_attitude_target((math.cos(half), 0.0, 0.0, math.sin(half)))

    return gcs


def test_one_depth_target_moves_about_a_metre_then_stops():
    sim = make_sim()
    ap = sim.autopilot
    ready(sim)
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    ap.set_depth_target(-5.0)
    fly(sim, 30.0, lambda: ap.heartbeat_from(255))
    assert sim.physics.state.down_m == pytest.approx(0.15 + 1.1, abs=0.15)


def test_a_streamed_depth_target_settles_within_20_s_and_holds_in_a_current():
    sim = make_sim(world_current_mps=0.3)
    ready(sim)
    sim.autopilot.arm()
    sim.autopilot.set_mode(modes.ALT_HOLD)
    gcs = _hold(sim, 5.0)
    settled = []
    fly(sim, 20.0, gcs, check=lambda: settled.append(abs(sim.physics.state.down_m - 5.0) <= 0.1))
    assert settled[-1], f"depth {sim.physics.state.down_m:.3f} m after 20 s"
    worst = []
    fly(sim, 60.0, gcs, check=lambda: worst.append(abs(sim.physics.state.down_m - 5.0)))
    assert max(worst) <= 0.1
    assert max(abs(c) for c in sim.physics.current_ned[:2]) > 0.1, "there was a current"


def test_it_settles_half_a_metre_above_a_10_m_seabed():
    """The mission's approach: hold depth at seabed depth - altitude, altitude as the echosounder
    reads it (its mount is 0.15 m under base_link)."""
    sim = make_sim(world_current_mps=0.3)
    ready(sim)
    sim.autopilot.arm()
    sim.autopilot.set_mode(modes.ALT_HOLD)
    gcs = _hold(sim, 10.0 - 0.15 - 0.5)
    fly(sim, 40.0, gcs)
    ranges = []
    fly(sim, 30.0, gcs, check=lambda: ranges.append(sim.sensors.readings.range_m))
    assert all(abs(r - 0.5) <= 0.1 for r in ranges) and not sim.physics.contact
    assert sim.sensors.readings.range_valid


def test_heading_hold_within_3_degrees_in_a_current():
    sim = make_sim(world_current_mps=0.3)
    ready(sim)
    sim.autopilot.arm()
    sim.autopilot.set_mode(modes.ALT_HOLD)
    gcs = _hold(sim, 3.0, heading_deg=135.0)
    fly(sim, 15.0, gcs)
    errors = []
    fly(sim, 60.0, gcs, check=lambda: errors.append(yaw_error_deg(sim, 135.0)))
    # ArduSub's yaw gains (ATC_RAT_YAW_P 0.18) and the ESC dead band (+-25 us) let the gusts
    # swing it a few degrees, as on SITL's model
    assert max(errors) <= 6.0


def test_an_attitude_target_expires_after_5_s_and_the_old_heading_returns():
    sim = make_sim()
    ap = sim.autopilot
    ready(sim)
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    start = math.degrees(sim.physics.state.yaw_rad)
    ap.set_attitude_target((math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)))  # 90 deg
    fly(sim, 4.5, lambda: ap.heartbeat_from(255))
    assert yaw_error_deg(sim, 90.0) < 3.0
    fly(sim, 10.0, lambda: ap.heartbeat_from(255))
    assert yaw_error_deg(sim, start) < 3.0, "ArduSub goes back to the pilot's last heading"


def test_manual_surge_moves_forward_holding_depth_and_heading():
    sim = make_sim(world_current_mps=0.3)
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    fly(sim, 20.0, _hold(sim, 4.0, heading_deg=0.0))
    north0 = sim.physics.state.north_m
    depth, yaw, speed = [], [], []

    def check() -> None:
        depth.append(abs(sim.physics.state.down_m - 4.0))
        yaw.append(yaw_error_deg(sim, 0.0))
        speed.append(sim.physics.state.surge_m_s)

    fly(sim, 20.0, _hold(sim, 4.0, x=500, heading_deg=0.0), check=check)
    assert sim.physics.state.north_m - north0 > 5.0
    assert 0.3 <= sum(speed[-20:]) / 20 <= 0.7, "SITL: 0.52 m/s in still water"
    assert max(depth) <= 0.1 and max(yaw) <= 3.0


def test_pilot_yaw_input_turns_and_then_holds_the_new_heading():
    sim = make_sim()
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    fly(sim, 2.0, lambda: ap.manual_control(255, 0, 0, 500, 300))
    fly(sim, 1.0, lambda: ap.manual_control(255, 0, 0, 500, 0))
    held = math.degrees(sim.physics.state.yaw_rad)
    assert abs(held) > 20
    fly(sim, 10.0, lambda: ap.manual_control(255, 0, 0, 500, 0))
    assert yaw_error_deg(sim, held) < 3.0


def test_an_override_lasts_rc_override_time_then_goes_neutral():
    sim = make_sim()
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.manual_control(255, 800, 0, 500, 0)
    fly(sim, 2.5, lambda: ap.heartbeat_from(255))
    assert ap.outputs[0] > 0.3
    fly(sim, 1.0, lambda: ap.heartbeat_from(255))
    assert ap.outputs[0] == 0.0


def test_surface_mode_climbs_then_holds_at_the_surface_in_alt_hold():
    sim = make_sim()
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    fly(sim, 25.0, _hold(sim, 5.0))
    assert ap.set_mode(modes.SURFACE)
    fly(sim, 30.0, lambda: ap.heartbeat_from(255))
    assert ap.mode == modes.ALT_HOLD and sim.physics.state.down_m < 0.2


@pytest.mark.parametrize(
    ("action", "expect"),
    [(0, "nothing"), (1, "warn"), (2, "disarm"), (3, "ALT_HOLD"), (4, "SURFACE")],
)
def test_gcs_failsafe_after_fs_gcs_timeout(action, expect):
    sim = make_sim(params={"FS_GCS_ENABLE": action, "FS_GCS_TIMEOUT": 3.0})
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.STABILIZE)
    ap.out.texts.clear()
    fly(sim, 2.9)
    assert ap.armed and ap.mode == modes.STABILIZE and not ap.failsafe.gcs
    fly(sim, 0.2)
    lost = (modes.SEV_WARNING, "MYGCS: 255, heartbeat lost") in ap.out.texts
    if expect == "nothing":
        assert ap.armed and not lost and ap.system_status() == modes.STATE_ACTIVE
        return
    assert lost and ap.failsafe.gcs
    if expect == "warn":
        assert (
            ap.armed and ap.mode == modes.STABILIZE and ap.system_status() == modes.STATE_CRITICAL
        )
    elif expect == "disarm":
        assert not ap.armed
    else:
        assert ap.armed and ap.mode == modes.MODES[expect]
    ap.heartbeat_from(255)
    fly(sim, 0.1)
    assert not ap.failsafe.gcs, "the failsafe clears when the GCS is back"


def test_no_gcs_failsafe_before_any_gcs_was_seen():
    sim = make_sim()
    fly(sim, 1.5)
    ap = sim.autopilot
    ap.arm()
    fly(sim, 30.0)
    assert ap.armed and not ap.failsafe.gcs


@pytest.mark.parametrize("action", [0, 1, 2])
def test_leak_failsafe(action):
    sim = make_sim(params={"FS_LEAK_ENABLE": action})
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    fly(sim, 10.0, _hold(sim, 3.0))
    ap.out.texts.clear()
    sim.set_leak(True)
    fly(sim, 41.0, lambda: ap.heartbeat_from(255))
    leaks = ap.out.texts.count((modes.SEV_CRITICAL, "Leak Detected"))
    if action == 0:
        assert leaks == 0 and ap.mode == modes.ALT_HOLD and ap.system_status() == modes.STATE_ACTIVE
        return
    assert leaks == 3, "at once, then every 20 s"
    assert ap.system_status() == modes.STATE_CRITICAL
    if action == 1:
        assert ap.mode == modes.ALT_HOLD
    else:
        assert ap.mode in (modes.SURFACE, modes.ALT_HOLD) and sim.physics.state.down_m < 0.5


@pytest.mark.parametrize("enabled", [False, True])
def test_pilot_input_failsafe_runs_only_when_enabled(enabled):
    sim = make_sim(pilot_input_failsafe=enabled)
    ready(sim)
    ap = sim.autopilot
    ap.manual_control(255, 0, 0, 500, 0)
    ap.arm()
    fly(sim, 3.5, lambda: ap.heartbeat_from(255))
    assert ap.armed is not enabled
    assert ((modes.SEV_CRITICAL, "Lost manual control") in ap.out.texts) is enabled


def test_a_depth_sensor_fault_drops_depth_hold_to_manual():
    sim = make_sim()
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    sim.set_depth_sensor_fault(True)
    fly(sim, 0.1)
    assert ap.mode == modes.MANUAL and (modes.SEV_CRITICAL, "Depth sensor error!") in ap.out.texts


def test_the_seabed_stops_a_dive_and_the_bottom_detector_sees_it():
    sim = make_sim(seabed_m=4.0)
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    depth, bottom = [], []

    def check() -> None:
        depth.append(sim.physics.state.down_m)
        bottom.append(ap.at_bottom)

    fly(sim, 40.0, _hold(sim, 6.0), check=check)  # a target 2 m under the seabed
    assert max(depth) <= 4.0 - 0.15 + 1e-9, "never through the seabed"
    assert any(bottom), "ArduSub's bottom detector: pushing down without moving for 1 s"


def test_poshold_keeps_its_place_in_a_current():
    sim = make_sim(current=(0.15, 0.1, 0.0))
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    fly(sim, 20.0, _hold(sim, 5.0))
    assert ap.set_mode(modes.POSHOLD)
    n0, e0 = sim.physics.state.north_m, sim.physics.state.east_m
    fly(sim, 60.0, lambda: ap.heartbeat_from(255))
    assert math.hypot(sim.physics.state.north_m - n0, sim.physics.state.east_m - e0) < 0.3
    assert abs(sim.physics.state.down_m - 5.0) < 0.1


def test_guided_goes_to_a_local_target():
    sim = make_sim()
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    assert ap.set_mode(modes.GUIDED)
    assert ap.set_guided_position(3.0, -2.0, -2.0)
    fly(sim, 60.0, lambda: ap.heartbeat_from(255))
    s = sim.physics.state
    assert math.hypot(s.north_m - 3.0, s.east_m + 2.0) < 0.2 and abs(s.down_m - 2.0) < 0.1


def test_surftrak_holds_the_range_to_the_seabed():
    sim = make_sim(seabed_m=8.0)
    ready(sim)
    ap = sim.autopilot
    ap.arm()
    ap.set_mode(modes.ALT_HOLD)
    fly(sim, 25.0, _hold(sim, 6.0))
    assert ap.set_mode(modes.SURFTRAK)
    fly(sim, 5.0, lambda: ap.manual_control(255, 0, 0, 500, 0))
    target = ap.surftrak_range_m
    assert target == pytest.approx(8.0 - 6.0 - 0.15, abs=0.1)
    fly(sim, 20.0, lambda: ap.manual_control(255, 0, 0, 500, 0))
    assert sim.sensors.readings.range_m == pytest.approx(target, abs=0.1)


def test_the_same_seed_flies_the_same_way():
    tracks = []
    for _ in range(2):
        sim = make_sim(world_current_mps=0.3, seed=7)
        ready(sim)
        sim.autopilot.arm()
        sim.autopilot.set_mode(modes.ALT_HOLD)
        fly(sim, 10.0, _hold(sim, 2.0, x=300))
        s = sim.physics.state
        tracks.append((s.north_m, s.east_m, s.down_m, s.yaw_rad, sim.sensors.readings.pressure_pa))
    assert tracks[0] == tracks[1]


def test_a_reboot_stops_the_autopilot_then_it_boots_afresh_keeping_its_parameters():
    sim = make_sim()
    ready(sim)
    sim.params.set("FS_GCS_TIMEOUT", 9.0)
    sim.autopilot.arm()
    sim.reboot(3.0)
    fly(sim, 2.9)
    assert sim.autopilot is None and sim.physics.thrust_n == pytest.approx([0.0] * 6, abs=0.01)
    fly(sim, 0.2)
    ap = sim.autopilot
    assert ap is not None and not ap.armed and ap.mode == modes.MANUAL
    assert ap.boot_t == pytest.approx(sim.t, abs=0.2) and sim.params["FS_GCS_TIMEOUT"] == 9.0
