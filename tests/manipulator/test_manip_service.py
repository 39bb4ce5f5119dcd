"""The manipulator service against the simulated driver and arm: real processes on the sim
clock, the pty serial line, the bus. Tests run in file order on one stack (the last one kills
the service and starts it again)."""

import time

import numpy as np
import pytest

from shared.bus import CommandRejected
from shared.kinematics.depth import G0
from shared.messages import (
    ArmGripper,
    ArmStop,
    ArmTrajectory,
    ArmVent,
    CommandError,
    PneumaticInject,
    decode,
)
from shared.topics import topic
from tests.manipulator.conftest import GOTO, wait_for

TRAJECTORY = topic("manipulator/cmd/trajectory")
GRIPPER = topic("manipulator/cmd/gripper")
STOP = topic("manipulator/cmd/stop")
VENT = topic("manipulator/cmd/vent")
INJECT = topic("sim/pneumatic/inject")
SCENE = topic("manipulator/scene")
TF = topic("manipulator/tf")
RHO_G = 1025.0 * G0
TARGET = (0.12, 0.0, -0.30)  # max p0 68 kPa: allowed down to 40 m
BIG = (0.17, 0.0, -0.28)  # max p0 128 kPa: refused at 40 m
HOME = (0.0, 0.0, -0.27)


def rate(msgs, stamp) -> float:
    return (len(msgs) - 1) / ((stamp(msgs[-1]) - stamp(msgs[0])) / 1e9)


def test_streams_state_and_setpoints_fast_enough(stack):
    scenes, tfs = [], []
    stack.bus.subscribe(SCENE, scenes.append)
    stack.bus.subscribe(TF, tfs.append)
    t0 = stack.sim_s
    wait_for(lambda: stack.sim_s > t0 + 2.0, 10, "2 s of sim time")
    states = [s for s in list(stack.states) if s.stamp_ns > t0 * 1e9]
    assert rate(states, lambda s: s.stamp_ns) >= 20.0
    pn = [p for p in list(stack.pneumatic) if p.stamp_ns > t0 * 1e9]
    frames = (pn[-1].frames_ok - pn[0].frames_ok) / ((pn[-1].stamp_ns - pn[0].stamp_ns) / 1e9)
    assert frames >= 50.0  # SETPOINTS frames accepted by the driver per second of sim time
    s = states[-1]
    assert s.link == "connected" and "firmware 1.0.0" in s.driver and "ARMED" in s.driver_status
    assert len(s.setpoints_pa) == 10 and len(s.measured_pa) == 10
    assert s.depth_m == pytest.approx(0.15 - s.setpoint_m[2])  # level: mount + tip below it
    assert 0 <= s.depth_age_s < 1.0
    assert scenes and scenes[-1].entities[0].frame_id == "arm_mount"
    assert [t.child_frame_id for t in tfs[-1].transforms] == ["arm_mount", "gripper"]


def test_goto_reaches_the_target_within_the_model_error(stack):
    reply = stack.goto(TARGET, wait=True)
    assert reply.motion == "at_target" and reply.points > 100 and reply.detail == "arrived"
    s = stack.wait_state(lambda s: s.motion == "at_target", 2, "at_target in the state")
    assert np.allclose(s.setpoint_m, TARGET)
    tip = stack.settled_tip()
    assert np.linalg.norm(tip - TARGET) < 8e-3  # the sim's true arm differs from the model
    estimate = np.array(stack.states[-1].tip_estimate_m)  # from the measured pressures
    assert np.linalg.norm(estimate - TARGET) < 2.5e-3  # the model believes it is there


def test_commands_are_refused_with_the_reason(stack):
    with pytest.raises(CommandRejected, match="unreachable: bending angle"):
        stack.goto((0.3, 0.0, -0.25))
    with pytest.raises(CommandRejected, match="speed 0.9 m/s outside"):
        stack.goto(HOME, speed=0.9)
    with pytest.raises(CommandRejected, match="a line takes exactly 2 points"):
        stack.request(
            TRAJECTORY, ArmTrajectory(kind="line", points_m=[list(HOME)] * 3, speed_m_s=0.03)
        )
    key = stack.bus.key(GOTO)
    replies = list(
        stack.bus.session.get(key, payload=b'{"point_m": [0, 0], "speed": 1}', timeout=5)
    )
    err = decode(replies[0].err.payload.to_bytes(), CommandError)
    assert err.code == "invalid" and "point_m" in err.reason or "speed" in err.reason


def test_gripper_closes_and_opens(stack):
    reply = stack.request(GRIPPER, ArmGripper(action="close", wait=True))
    assert reply.detail == "gripper closed"
    assert stack.next_truths(3)[-1].gripper_closed
    # the state stream says so too (its next sample: the reply can come before it, loaded)
    stack.wait_state(lambda s: s.gripper == "closed", 10, "a closed gripper in the state")
    stack.request(GRIPPER, ArmGripper(action="open", wait=True))
    assert stack.next_truths(3)[-1].gripper_closure < 0.1


def test_trajectory_stop_and_supersede(stack):
    reply = stack.request(
        TRAJECTORY,
        ArmTrajectory(
            kind="arc", points_m=[[-0.055, -0.035, -0.285], [0.055, 0.035, -0.320]], speed_m_s=0.045
        ),
    )
    assert reply.motion == "moving" and reply.duration_s > 4.0
    stack.wait_state(
        lambda s: s.command_id == reply.command_id and s.phase == "path", 10, "on the arc"
    )
    stop = stack.request(STOP, ArmStop(reason="test"))
    assert stop.motion == "holding" and stop.command_id == reply.command_id
    held = stack.wait_state(lambda s: s.motion == "holding", 5, "holding").setpoint_m
    time.sleep(0.3)
    assert stack.states[-1].setpoint_m == held
    slow = stack.goto(HOME, speed=0.01, wait=False)
    fast = stack.goto(HOME, speed=0.08, wait=True)
    assert fast.command_id == slow.command_id + 1 and fast.motion == "at_target"


def test_depth_sweep_same_tip_at_every_depth_and_refused_where_past_500_kpa(stack):
    tips = {}
    for depth in (0.0, 10.0, 20.0, 30.0, 40.0):
        stack.request(VENT, ArmVent(reason="next depth"))  # the same history at every depth
        stack.set_depth(depth)
        stack.goto(HOME)
        stack.goto(TARGET)
        tips[depth] = stack.settled_tip()
        head = RHO_G * (depth + 0.15)
        s = stack.states[-1]
        assert min(s.setpoints_pa[:4]) >= head - 1.0 and max(s.setpoints_pa) <= 500e3
    spread = max(np.linalg.norm(t - tips[0.0]) for t in tips.values())
    assert spread < 1.5e-3, {d: t * 1e3 for d, t in tips.items()}
    with pytest.raises(
        CommandRejected, match=r"needs .* kPa at 40\.\d+ m depth .* channel maximum"
    ):
        stack.goto(BIG)
    stack.request(VENT, ArmVent())
    stack.set_depth(30.0)  # vented: the ascent is harmless
    stack.goto(BIG)  # allowed at 30 m


def test_ascent_and_descent_at_1_m_s_keep_every_limit(stack):
    if stack.depth != 30.0:  # the sweep above failed part-way: start from its end state
        stack.request(VENT, ArmVent())
        stack.set_depth(30.0)
        stack.goto(BIG)
    stack.wait_state(lambda s: s.motion == "at_target", 2, "at_target")
    before = stack.settled_tip()
    t0 = stack.sim_ns
    stack.ramp_depth(25.0, 1.0)
    stack.ramp_depth(30.0, 1.0)
    stack.next_truths(5)
    truths = [t for t in list(stack.truths) if t.stamp_ns > t0]
    pn = [p for p in list(stack.pneumatic) if p.stamp_ns > t0]
    assert len(truths) > 300 and len(pn) > 300
    assert max(max(t.differential_pa[:4]) for t in truths) <= 150e3  # 128 kPa + lag
    assert max(max(p.pressures_pa) for p in pn) <= 500e3
    drift = max(np.linalg.norm(np.array(t.tip_m) - before) for t in truths)
    # the pose holds while the water head changes by 50 kPa: ~1 mm on a quiet machine, a few mm
    # when this test's depth publisher is starved (the sim arm's depth then moves in steps);
    # without the re-compensation it would move by centimetres
    assert drift < 10e-3
    assert all(s.motion == "at_target" for s in list(stack.states)[-50:])


def test_stale_depth_holds_and_refuses(stack):
    since = stack.sim_ns  # states from before (the start-up's "no depth yet") are not this test's
    stack.publishing.clear()
    try:
        s = stack.wait_state(lambda s: any("old" in f for f in s.faults), 10, "stale depth")
        assert not s.motion_allowed and "old" in s.refuse_reason

        def held():
            states = list(stack.states)
            return [
                x.setpoints_pa for x in states if x.stamp_ns > since and "old" in x.refuse_reason
            ]

        wait_for(lambda: len(held()) > 10, 20, what="ten states refusing on the stale depth")
        kept = held()
        assert all(h == kept[0] for h in kept)
        with pytest.raises(CommandRejected, match=r"vehicle depth is .* s old"):
            stack.goto(HOME)
    finally:
        stack.publishing.set()
    stack.wait_state(lambda s: s.motion_allowed, 10, "depth fresh again")
    stack.request(VENT, ArmVent())
    stack.set_depth(0.0)


def test_unplug_replug_reconnects_and_refuses_meanwhile(stack):
    stack.goto(TARGET)
    stack.request(INJECT, PneumaticInject(action="unplug"))
    s = stack.wait_state(lambda s: s.link == "disconnected", 10, "link disconnected")
    assert s.motion == "vented" and "driver link disconnected" in s.refuse_reason
    with pytest.raises(CommandRejected, match="driver link disconnected"):
        stack.goto(HOME)
    wait_for(
        lambda: stack.pneumatic[-1].vent_reason == "watchdog", 10, "the driver's watchdog vent"
    )
    stack.request(INJECT, PneumaticInject(action="replug"))
    stack.wait_state(lambda s: s.link == "connected" and s.motion_allowed, 20, "reconnected")
    assert stack.goto(HOME).motion == "at_target"


def test_driver_vents_within_500_ms_when_the_service_is_killed(stack):
    reply = stack.goto(TARGET, speed=0.01, wait=False)  # a slow motion under way
    stack.wait_state(lambda s: s.command_id == reply.command_id and s.progress > 0.05, 10, "moving")
    assert not stack.pneumatic[-1].vented
    trips = stack.pneumatic[-1].watchdog_trips
    kill_ns = stack.sim_ns
    stack.procs.kill("manipulator")
    vent = wait_for(
        lambda: next((p for p in list(stack.pneumatic) if p.watchdog_trips > trips), None),
        10,
        "watchdog vent",
    )
    assert vent.vented and vent.vent_reason == "watchdog"
    assert 0.5 <= vent.last_watchdog_delay_s <= 0.505  # from the last frame (driver time)
    assert (vent.stamp_ns - kill_ns) / 1e9 <= 0.5 + 0.1  # and so within 500 ms of the kill
    stack.start_manipulator()
