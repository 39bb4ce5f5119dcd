
"""Pure parts of the sequencer: target tracking, pick geometry, the runtime's steps and pause,
and the dry run's surface matching the real API's."""

import asyncio
import inspect
from types import SimpleNamespace

import numpy as np
import pytest

from services.sequencer.checks import MissionError
from services.sequencer.dryrun import CheckArm, CheckRov, CheckVehicle
from services.sequencer.links import WALL_MARGIN_S, ArmLink, VehicleLink, wall_timeout
from services.sequencer.machine import Context
from services.sequencer.picking import plan_grasp, vehicle_goal_ned
from services.sequencer.rov import Rov
from services.sequencer.runtime import MissionRuntime, StepTimeout
from services.sequencer.tracker import Tracker
from shared.clock import WallClock
from shared.frames import DEFAULT_MOUNTS, body_to_ned
from shared.kinematics import reachable


def test_tracker_associates_confirms_and_refinds():
    tr = Tracker(match_radius_m=0.3, min_hits=2, min_confidence=0.7)
    a = tr.update("urchin", 1.0, 2.0, 0.0, confidence=0.6)
    assert tr.ready({"urchin"}) == []  # one sighting is not enough
    assert tr.update("urchin", 1.05, 2.02, 0.2, confidence=0.6) is a
    assert tr.ready({"urchin"}) == []  # nor unsure ones
    tr.update("urchin", 1.025, 2.01, 0.3, confidence=0.8)
    assert tr.ready({"urchin"}) == [a] and tr.ready({"scallop"}) == []
    assert a.position_ned_m == pytest.approx((1.025, 2.01))
    assert a.hits == 3 and a.confidence == 0.8
    b = tr.update("scallop", 1.02, 2.0, 0.3)  # another species at the same place: another track
    assert b is not a
    far = tr.update("urchin", 3.0, 2.0, 0.4)
    assert far is not a
    a.status = "lost"
    tr.update("urchin", 1.0, 2.0, 1.0)
    assert a.status == "new"  # a lost target seen again is offered again
    a.status = "picked"
    tr.update("urchin", 1.5, 2.0, 2.0)  # a handled track does not move
    assert a.position_ned_m == pytest.approx((1.025, 2.01), abs=0.02)
    assert tr.get(a.id) is a and tr.get(999) is None


def test_grasp_plan_is_reachable_and_above_the_animal():
    plan = plan_grasp((0.02, -0.01, -0.33), "urchin", 0.1)
    assert plan.grasp_m[:2] == pytest.approx((0.02, -0.01))
    assert plan.grasp_m[2] == pytest.approx(-0.33 + 0.40 * 0.1 + 0.005)
    assert plan.hover_m[2] > plan.grasp_m[2] and reachable(np.array(plan.hover_m))
    with pytest.raises(MissionError, match="out of reach"):
        plan_grasp((0.25, 0.0, -0.33), "scallop", 0.1)
    with pytest.raises(MissionError, match="not finite"):
        plan_grasp((float("nan"), 0.0, -0.3), "scallop", 0.1)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_vehicle_goal_puts_the_target_under_the_arm(yaw):
    target = (3.0, -1.0)
    goal = vehicle_goal_ned(target, yaw, DEFAULT_MOUNTS.arm_mount_m[:2])
    mount_ned = body_to_ned(np.array(DEFAULT_MOUNTS.arm_mount_m), (*goal, 5.0), 0.0, 0.0, yaw)
    assert mount_ned[:2] == pytest.approx(target)


def _runtime():
    ctx = Context(link="connected", armed=True, depth_m=5.0, altitude_m=0.5)
    events = []
    rt = MissionRuntime(WallClock(), lambda: ctx, events.append)
    return rt, events


def test_steps_time_out_on_the_service_clock():
    rt, _ = _runtime()

    async def main():
        with pytest.raises(StepTimeout, match="slow did not finish within 0.05 s"):
            await rt.step("slow", lambda: asyncio.sleep(5.0), 0.05)
        assert await rt.step("quick", lambda: asyncio.sleep(0.0, result=7), 1.0) == 7
        async with rt.timeout(0.05):
            await asyncio.sleep(0.0)
        with pytest.raises(TimeoutError):
            async with rt.timeout(0.05):
                await asyncio.sleep(5.0)

    asyncio.run(main())


def test_pause_interrupts_the_step_and_resume_runs_it_again():
    rt, events = _runtime()
    runs = []

    async def main():
        rt.enter("prepare")
        rt.enter("search")

        async def leg():
            runs.append(len(runs))
            await asyncio.sleep(0.2)
            return "flown"

        task = asyncio.ensure_future(rt.step("leg", leg))
        await asyncio.sleep(0.05)
        await rt.pause()
        assert rt.state == "paused" and rt.paused
        await asyncio.sleep(0.3)
        assert not task.done()  # waiting for resume, not flying
        rt.resume()
        assert await task == "flown"
        assert rt.state == "search" and runs == [0, 1]
        with pytest.raises(MissionError, match="not paused"):
            rt.resume()

    asyncio.run(main())
    kinds = [e.kind for e in events]
    assert "pause" in kinds and "resume" in kinds
    assert any(e.kind == "state" and "search -> paused" in e.detail for e in events)


def test_a_refused_transition_is_an_error_event_and_a_mission_error():
    rt, events = _runtime()
    with pytest.raises(MissionError, match="not allowed from idle"):
        rt.enter("pick")
    assert events[-1].kind == "error" and rt.state == "idle"


def _public(cls):
    return {n for n, _ in inspect.getmembers(cls) if not n.startswith("_")}


@pytest.mark.parametrize(
    "real,check", [(Rov, CheckRov), (VehicleLink, CheckVehicle), (ArmLink, CheckArm)]
)
def test_the_dry_run_offers_every_call_of_the_real_api(real, check):
    # the service's own machinery need not be in the dry run; every call a script makes must
    missing = _public(real) - _public(check)
    assert missing <= {
        "next_frame",
        "next_servo",
        "context",
        "wait_ready",
        "missing",
        "safe_arm",
        "ascend",
        "hold_here",
    }, missing
    for name in _public(real) & _public(check):
        a, b = getattr(real, name), getattr(check, name)
        if inspect.isfunction(a) and inspect.isfunction(b):
            pa = list(inspect.signature(a).parameters)
            pb = list(inspect.signature(b).parameters)
            assert pa == pb, (name, pa, pb)


def test_a_lockstep_command_waits_as_in_real_time_whatever_the_speed_asked():
    # free running at 10x: 10 s of sim time is 1 s of wall
    assert wall_timeout(SimpleNamespace(speed=10.0, lockstep=None), 10.0) == 1.0 + WALL_MARGIN_S
    # lockstep: 10x is a ceiling a loaded machine may be far from
    lockstep = SimpleNamespace(speed=10.0, lockstep=object())
    assert wall_timeout(lockstep, 10.0) == 10.0 + WALL_MARGIN_S
    slow = SimpleNamespace(speed=0.5, lockstep=object())  # below real time: the speed counts
    assert wall_timeout(slow, 10.0) == 20.0 + WALL_MARGIN_S
