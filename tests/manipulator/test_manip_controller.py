"""The manipulator's controller (pure): refusals, Eq. 15, holds, vents, and the limits under
random commands and depth changes (property tests)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.manipulator import PARAMS
from services.manipulator.controller import ArmController, Refused
from services.manipulator.service import build_controller
from shared.config import ConfigError
from shared.kinematics import default_calibration, inverse
from shared.kinematics.depth import G0

RHO_G = 1025.0 * G0
MOUNT = 0.15
DIFF_MAX = 150e3
DT = 0.02


def make(depth=0.0, **overrides) -> ArmController:
    ctrl = build_controller(PARAMS.load(overrides, "<test>"))
    ctrl.set_link("connected")
    ctrl.set_depth(depth, 0.0)
    return ctrl


def run(ctrl: ArmController, t: float, seconds: float, depth=None) -> float:
    """Tick at 50 Hz with an ideal driver (measures what was sent) and fresh depth."""
    for _ in range(round(seconds / DT)):
        t += DT
        ctrl.set_depth(ctrl.vehicle_depth_m if depth is None else depth, t)
        ctrl.set_measured(ctrl.tick(t), t + 1e-3)
    return t


@pytest.mark.parametrize(
    "section, reason",
    [
        ({"channels": [0, 1, 1, 2]}, "4 distinct driver channels"),
        ({"channels": [0, 1, 2, 10]}, "driver channels are 0..9"),
        ({"control_hz": 20.0}, "below the minimum 50.0 Hz"),
        ({"speed": 1.0}, "unknown key"),
    ],
)
def test_bad_config_is_refused_before_anything_starts(section, reason):
    with pytest.raises(ConfigError, match=reason):
        PARAMS.load(section, "deploy/x.toml [services.manipulator]")
    with pytest.raises(ValueError, match="gripper another one"):
        build_controller(PARAMS.load({"gripper_channel": 3}, "<test>"))


def test_motion_is_refused_without_link_or_depth():
    ctrl = build_controller(PARAMS.defaults())
    with pytest.raises(Refused, match="driver link disconnected"):
        ctrl.goto([0.0, 0.0, -0.3], 0.0, 0.0)
    ctrl.set_link("connected")
    with pytest.raises(Refused, match="no depth from the vehicle yet"):
        ctrl.goto([0.0, 0.0, -0.3], 0.0, 0.0)
    ctrl.set_depth(2.0, 0.0)
    with pytest.raises(Refused, match=r"1.5 s old \(more than 1 s\)"):
        ctrl.gripper(True, 1.5)
    ctrl.goto([0.0, 0.0, -0.3], 0.0, 0.5)


def test_goto_compensates_with_eq15_and_arrives():
    ctrl = make(depth=10.0)
    target = [0.12, 0.0, -0.30]
    cid, motion = ctrl.goto(target, 0.05, 0.0)
    arm = list(PARAMS.defaults().channels)
    # the first frame at once, at least the head at the mount (the tip is below it)
    assert ctrl.mode == "moving" and ctrl.gauge_pa[arm].min() >= RHO_G * (10.0 + MOUNT) - 1.0
    t = run(ctrl, 0.0, motion.duration_s + 0.1)
    assert ctrl.mode == "at_target" and ctrl.take_events()[-1].ok
    p0 = default_calibration().lengths_to_pressures(inverse(target))
    head = RHO_G * (10.0 + MOUNT + 0.30)  # level: the tip is 0.30 m below the mount
    assert np.allclose(ctrl.gauge_pa[arm], p0 + head, atol=1.0)
    assert np.allclose(ctrl.point_m, target)
    run(ctrl, t, 0.1, depth=20.0)  # deeper: every setpoint follows the water head
    assert np.allclose(ctrl.gauge_pa[arm], p0 + RHO_G * (20.0 + MOUNT + 0.30), atol=1.0)
    assert ctrl.gauge_pa[[5, 6, 7, 8, 9]].max() == 0.0


def test_pitched_20_degrees_the_tip_depth_is_compensated():
    """Nose down 20 degrees at 10 m, the tip at (0.12, 0, -0.30) in arm_mount on the mount at
    (0.20, 0, 0.15) in base_link: body offset (0.32, 0, 0.45); by hand its depth below the
    vehicle is sin(20) 0.32 + cos(20) 0.45 = 0.109446 + 0.422862 = 0.532308 m."""
    ctrl = make(depth=10.0)
    target = [0.12, 0.0, -0.30]
    _, motion = ctrl.goto(target, 0.05, 0.0)
    t = run(ctrl, 0.0, motion.duration_s + 0.1)
    pitch = -np.radians(20.0)  # ArduPilot: positive pitch is nose up
    for _ in range(3):
        t += DT
        ctrl.set_depth(10.0, t, 0.0, 0.0, pitch)
        ctrl.set_measured(ctrl.tick(t), t)
    assert ctrl.arm_depth_m == pytest.approx(10.532308, abs=1e-6)
    p0 = default_calibration().lengths_to_pressures(inverse(target))
    arm = list(PARAMS.defaults().channels)
    assert np.allclose(ctrl.gauge_pa[arm], p0 + RHO_G * 10.532308, atol=0.5)
    ctrl.set_depth(10.0, t + DT, 0.0, 0.0, -pitch)  # nose up: the tip rises
    ctrl.tick(t + DT)
    # -sin(20) 0.32 + cos(20) 0.45 = -0.109446 + 0.422862 = 0.313416 m
    assert ctrl.arm_depth_m == pytest.approx(10.313416, abs=1e-6)


def test_refusals_name_the_reason():
    ctrl = make(depth=40.0)
    with pytest.raises(Refused, match="unreachable: bending angle"):
        ctrl.goto([0.3, 0.0, -0.25], 0.0, 0.0)
    with pytest.raises(
        Refused, match=r"above the 497(\.\d+)? kPa channel maximum.*driver's 500 kPa"
    ):
        ctrl.goto([0.17, 0.0, -0.28], 0.0, 0.0)
    with pytest.raises(Refused, match="speed 0.5 m/s outside"):
        ctrl.goto([0.0, 0.0, -0.3], 0.5, 0.0)
    with pytest.raises(Refused, match="arc takes exactly 2 points"):
        ctrl.trajectory("arc", [[0, 0, -0.3]] * 3, 0.03, 0.0, spacing_m=5e-4)
    ctrl = make(depth=49.0)
    with pytest.raises(Refused, match="gripper needs .* kPa at 49.4 m depth"):
        ctrl.gripper(True, 0.0)


def test_stale_depth_aborts_and_holds_the_setpoints_exactly():
    ctrl = make(depth=5.0)
    cid, motion = ctrl.goto([0.1, 0.05, -0.29], 0.03, 0.0)
    t = last = run(ctrl, 0.0, 0.5)  # moving; the last depth is stamped t
    outputs = []
    for _ in range(100):  # 2 s without a new depth
        t += DT
        outputs.append((t, ctrl.tick(t).copy(), ctrl.mode))
        ctrl.set_depth(30.0, t - 1.5)  # an old depth changes nothing
    fresh = [o for o in outputs if o[0] - last <= 1.0]
    stale = [o for o in outputs if o[0] - last > 1.0]
    assert all(mode == "moving" for _, _, mode in fresh) and ctrl.mode == "holding"
    assert all(np.array_equal(g, fresh[-1][1]) for _, g, _ in stale)  # held exactly
    assert "old" in ctrl.faults["depth"]
    ev = ctrl.take_events()[-1]
    assert ev.command_id == cid and not ev.ok and "old" in ev.detail
    with pytest.raises(Refused, match="old"):
        ctrl.goto([0.0, 0.0, -0.3], 0.0, t)
    ctrl.set_depth(5.0, t)
    assert not ctrl.refusal(t) and "depth" not in (ctrl.tick(t + DT) is not None and ctrl.faults)


def test_link_loss_vents_and_stays_vented():
    ctrl = make(depth=1.0)
    ctrl.goto([0.1, 0.0, -0.3], 0.03, 0.0)
    t = run(ctrl, 0.0, 0.3)
    ctrl.set_link("handshaking")
    assert np.all(ctrl.tick(t + DT) == 0.0) and ctrl.mode == "vented"
    assert "driver link handshaking" in ctrl.take_events()[-1].detail
    ctrl.set_link("connected")
    assert np.all(ctrl.tick(t + 2 * DT) == 0.0) and ctrl.mode == "vented"


def test_descending_too_deep_caps_at_500_kpa_and_aborts():
    ctrl = make(depth=30.0)
    _, motion = ctrl.goto([0.17, 0.0, -0.28], 0.05, 0.0)
    t = run(ctrl, 0.0, motion.duration_s + 0.1)
    t = run(ctrl, t, 0.1, depth=45.0)
    assert ctrl.gauge_pa.max() == 500e3 and "capped at 500 kPa" in ctrl.faults["capped"]
    run(ctrl, t, 0.1, depth=30.0)
    assert "capped" not in ctrl.faults and ctrl.gauge_pa.max() < 500e3


def test_goto_falls_back_to_chamber_space_when_the_line_leaves_the_workspace():
    ctrl = make()
    ctrl.goto([0.1, 0.0, -0.26], 0.05, 0.0)
    t = run(ctrl, 0.0, 3.0)
    _, motion = ctrl.goto([-0.1, 0.0, -0.26], 0.05, t)
    mid = motion.points_m[len(motion) // 2]
    assert mid[2] < -0.262  # dips below the chord, which leaves the workspace
    steps = np.linalg.norm(np.diff(motion.points_m, axis=0), axis=1)
    assert steps.max() <= 0.55e-3


def test_trajectory_approaches_its_start_then_follows_the_path():
    ctrl = make()
    _, motion = ctrl.trajectory(
        "line", [[-0.05, 0, -0.28], [0.05, 0, -0.28]], 0.04, 0.0, spacing_m=5e-4
    )
    assert motion.path_start_s > 0 and ctrl.progress_at(0.01)[0] == "approach"
    assert ctrl.progress_at(motion.path_start_s + 0.1)[0] == "path"
    path = motion.points_m[motion.t_s >= motion.path_start_s]
    assert np.allclose(path[:, 1:], [0.0, -0.28]) and len(path) == 201


def test_vent_zeroes_every_channel_and_supersedes_waits():
    ctrl = make(depth=3.0)
    cid, _ = ctrl.goto([0.05, 0.0, -0.3], 0.03, 0.0)
    gid = ctrl.gripper(True, 0.0)
    ctrl.tick(DT)  # nothing measured yet: both still under way
    assert np.any(ctrl.gauge_pa > 0)
    ctrl.vent("test")
    assert np.all(ctrl.gauge_pa == 0.0), "a state taken before the next tick says vented too"
    events = {e.command_id: e for e in ctrl.take_events()}
    assert not events[cid].ok and not events[gid].ok and "vented: test" in events[cid].detail
    assert np.all(ctrl.tick(0.3) == 0.0) and ctrl.gripper_mode == "open"


# -- properties: the limits are never exceeded ----------------------------------------------
TARGETS = st.tuples(st.floats(-0.22, 0.22), st.floats(-0.22, 0.22), st.floats(-0.36, -0.18))
COMMAND = st.one_of(
    st.tuples(st.just("goto"), TARGETS, st.floats(0.005, 0.1)),
    st.tuples(st.just("line"), st.tuples(TARGETS, TARGETS), st.floats(0.005, 0.1)),
    st.tuples(st.just("gripper"), st.booleans(), st.none()),
    st.tuples(st.just("stop"), st.none(), st.none()),
    st.tuples(st.just("vent"), st.none(), st.none()),
)


def check_limits(ctrl: ArmController, gauge: np.ndarray, true_depth: float) -> None:
    """500 kPa per channel; the chambers' differential at the *true* depth under its limit."""
    assert gauge.min() >= 0.0 and gauge.max() <= 500e3
    head = RHO_G * max(true_depth + MOUNT, 0.0)
    arm = list(ctrl.cfg.arm_channels)
    assert np.all(gauge[arm] - head <= DIFF_MAX), (gauge[arm] - head, true_depth)
    assert gauge[ctrl.cfg.gripper_channel] - head <= ctrl.cfg.gripper_max_pa


def scenario(commands, rng: np.random.Generator, start_depth: float) -> int:
    """Commands at random times (some long holds between them); the depth moves at up to 1 m/s
    (0..45 m); telemetry at 25 Hz, one tick old; ticks at 50 Hz. Checks every tick."""
    ctrl = make(depth=start_depth)
    t, depth, rate, accepted = 0.0, start_depth, 0.0, 0
    queue = list(commands)
    next_cmd = 0.0
    while queue or t < next_cmd + 0.5:
        if queue and t >= next_cmd:
            kind, arg, speed = queue.pop(0)
            try:
                if kind == "goto":
                    ctrl.goto(list(arg), speed, t)
                elif kind == "line":
                    ctrl.trajectory("line", [list(a) for a in arg], speed, t, spacing_m=2e-3)
                elif kind == "gripper":
                    ctrl.gripper(arg, t)
                elif kind == "stop":
                    ctrl.stop()
                else:
                    ctrl.vent()
                accepted += 1
            except Refused as exc:
                assert exc.reason  # every refusal says why
            check_limits(ctrl, ctrl.gauge_pa, depth)
            next_cmd = t + (rng.uniform(0.0, 0.6) if rng.random() < 0.8 else rng.uniform(2.0, 8.0))
        if rng.random() < 0.005:  # sustained ascents and descents of up to 1 m/s, in 0..45 m
            rate = rng.choice([-1.0, -0.6, 0.0, 0.6, 1.0])
            rate = -abs(rate) if depth > 40.0 else abs(rate) if depth < 5.0 else rate
        depth = min(max(depth + rate * DT, 0.0), 45.0)
        t += DT
        if round(t / DT) % 2 == 0:  # telemetry at 25 Hz, one tick old
            ctrl.set_depth(depth - rate * DT, t - DT, rate + rng.normal(0.0, 0.1))
        gauge = ctrl.tick(t)
        ctrl.set_measured(gauge, t)
        check_limits(ctrl, gauge, depth)
    return accepted


@settings(max_examples=15, deadline=None)
@given(st.lists(COMMAND, min_size=5, max_size=20), st.integers(0, 2**32 - 1), st.floats(0.0, 45.0))
def test_random_commands_and_depth_changes_never_exceed_the_limits(commands, seed, depth):
    scenario(commands, np.random.default_rng(seed), depth)


def test_a_thousand_random_commands_never_exceed_the_limits():
    rng = np.random.default_rng(2019)
    kinds = rng.choice(
        ["goto", "line", "gripper", "stop", "vent"], size=1000, p=[0.5, 0.2, 0.15, 0.1, 0.05]
    )

    def point():
        return rng.uniform(-0.22, 0.22), rng.uniform(-0.22, 0.22), rng.uniform(-0.36, -0.18)

    commands = []
    for k in kinds:
        arg = {
            "goto": point,
            "line": lambda: (point(), point()),
            "gripper": lambda: bool(rng.random() < 0.5),
        }
        commands.append((str(k), arg[k]() if k in arg else None, float(rng.uniform(0.02, 0.1))))
    accepted = scenario(commands, rng, 20.0)
    assert 300 < accepted < 1000  # many accepted, some refused (unreachable, too deep)
