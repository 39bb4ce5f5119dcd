"""The mission on the whole simulated stack (real processes, Zenoh, MAVLink, a pty), one
sequencer process per scenario: a failed grasp is retried, a target that drifts away is
searched again, an abort mid-pick leaves the vehicle safe, a leak ends the mission and
surfaces, pause holds and resume goes on."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from shared.frames import DEFAULT_MOUNTS, body_to_ned
from shared.messages import AbortRequest, Empty, SimVehicleInject, SimWorldInject
from shared.topics import topic
from tests.foundation.stack import stop
from tests.mission.simstack import Observer, SimStack, write_mission

PICK_ONE = '''
async def mission(rov):
    """pick one: the first animal found on a 3 x 3 m patch"""
    await rov.dive(to_altitude=0.6)
    async for target in rov.search(area=rov.patch(3, 3)):
        if await rov.pick(target):
            await rov.place("basket")
            break
    await rov.surface()
'''
URCHINS = '''
async def mission(rov):
    """the urchins of a 3 x 3 m patch, in close lanes, searched again for those that moved"""
    await rov.dive(to_altitude=0.6)
    for _ in range(2):
        async for target in rov.search(area=rov.patch(3, 3), species={"urchin"}, spacing_m=0.5):
            if await rov.pick(target):
                await rov.place("basket")
            if rov.basket.count >= 2:
                break
        if rov.basket.count >= 2:
            break
    await rov.surface()
'''
SEARCH_LONG = '''
async def mission(rov):
    """search a large patch (to be interrupted)"""
    await rov.dive(to_altitude=0.6)
    async for target in rov.search(area=rov.patch(30, 30)):
        pass
    await rov.surface()
'''
# a bound only (each wait is for an event): lockstep sim time runs up to 10x, as fast as the
# machine allows, which on a busy two-core machine can be slower than real time
WALL_S = 600.0
pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = SimStack(str(tmp_path_factory.mktemp("simstack")))
    s.start()
    yield s
    s.stop()


@pytest.fixture
def observer(stack):
    bus = stack.bus("observer")
    obs = Observer(bus)
    yield obs
    bus.close()


def _seen_position(obs: Observer, target_id: int):
    seen = obs.kinds("target_seen", target_id=target_id)
    return seen[0].position_ned_m if seen else None


def _finish(obs: Observer, proc) -> None:
    obs.wait(lambda: obs.summary, WALL_S, "the mission's summary")
    stop(proc)
    obs.check_hooks()


def test_a_failed_grasp_is_retried(stack, observer, tmp_path):
    obs, bus = observer, observer.bus
    moved: dict[int, int] = {}

    def nudge(e) -> None:  # just before the first grasp, slide the animal 5 cm away
        # (every time try 1 starts: a reach abandoned before closing, the vehicle having
        # drifted, is looked at again and tried as try 1 once more)
        first = "-> pick" in e.detail and "try 1 of" in e.detail
        if e.kind == "state" and first and set(moved) <= {e.target_id}:
            # the animal of the target's species nearest to the point under the arm
            t = obs.telemetry
            under = body_to_ned(
                np.array([*DEFAULT_MOUNTS.arm_mount_m[:2], 0.0]),
                tuple(t.position_ned_m), t.roll_rad, t.pitch_rad, t.yaw_rad,
            )  # fmt: skip
            species = obs.kinds("target_seen", target_id=e.target_id)[0].species
            a = stack.animal_near(float(under[0]), float(under[1]), species)
            moved[e.target_id] = a.id
            bus.request(
                topic("sim/world/cmd/inject"),
                SimWorldInject(animal_id=a.id, offset_ne_m=(0.05, 0.0)),
            )

    obs.on_event.append(nudge)
    proc = stack.sequencer(write_mission(tmp_path, "retry", PICK_ONE))
    try:
        _finish(obs, proc)
    finally:
        stop(proc)
    (tid,) = moved
    results = obs.kinds("pick_result", target_id=tid)
    attempts = obs.kinds("pick_attempt", target_id=tid)
    grasps = [w for w in obs.world if w.kind == "grasp"]
    assert results[0].ok is False and results[0].attempt == 1, (moved, grasps)  # the old spot
    assert any(a.attempt == 2 for a in attempts)  # ... and was tried again
    assert obs.summary.attempts == 1 and obs.summary.grasps >= 2


def test_a_target_that_drifts_away_is_searched_again(stack, observer, tmp_path):
    obs, bus = observer, observer.bus
    drifted: dict[str, object] = {}

    def drift(e) -> None:  # while the vehicle approaches its first target, the animal drifts
        if e.kind == "state" and "-> approach" in e.detail and not drifted:
            pos = _seen_position(obs, e.target_id)
            a = stack.animal_near(pos[0], pos[1], "urchin")
            # 0.7 m on along the lane the vehicle was flying: out of view when it settles to
            # pick, ahead of the search when it goes on
            v = obs.telemetry.velocity_ned_m_s
            speed = math.hypot(v[0], v[1]) or 1.0
            to = tuple(
                max(-1.3, min(1.3, c + 0.7 * d / speed))
                for c, d in zip((a.north_m, a.east_m), v[:2], strict=True)
            )
            drifted.update(target=e.target_id, animal=a, to=to, at=e.stamp_ns)
            bus.request(
                topic("sim/world/cmd/inject"), SimWorldInject(animal_id=a.id, to_ne_m=drifted["to"])
            )

    obs.on_event.append(drift)
    proc = stack.sequencer(write_mission(tmp_path, "drift", URCHINS))
    try:
        _finish(obs, proc)
    finally:
        stop(proc)
    lost = obs.kinds("target_lost", target_id=drifted["target"])
    assert lost, "the drifted target was not reported lost"
    # the search found it again where it went, and it was picked and put in the basket
    animal = drifted["animal"].id
    assert any(e.kind == "basket" and e.animal_id == animal for e in obs.world), (
        "the drifted animal did not end in the basket"
    )
    grasps = [e for e in obs.world if e.kind == "grasp" and e.animal_id == animal]
    # where it went (failed grasps nudge it a few cm along the current)
    assert grasps and all(math.dist((g.north_m, g.east_m), drifted["to"]) < 0.15 for g in grasps)


def test_abort_mid_pick_leaves_the_vehicle_safe(stack, observer, tmp_path):
    obs, bus = observer, observer.bus
    asked: list = []

    def abort(e) -> None:
        if e.kind == "state" and "-> pick" in e.detail and not asked:
            asked.append(
                bus.request(topic("sequencer/cmd/abort"), AbortRequest(reason="test abort"))
            )

    obs.on_event.append(abort)
    proc = stack.sequencer(write_mission(tmp_path, "abort", PICK_ONE))
    try:
        obs.wait(lambda: obs.summary, WALL_S, "the summary after the abort")
        obs.check_hooks()
        assert obs.summary.outcome == "aborted" and obs.summary.reason == "test abort"
        assert obs.kinds("abort")
        assert obs.arm.motion == "vented"  # the arm stopped and vented
        obs.wait(lambda: obs.telemetry.depth_m < 0.5, WALL_S, "the vehicle at the surface")
        assert obs.telemetry.mode == "SURFACE" or not obs.telemetry.armed
        with pytest.raises(Exception, match="has ended"):
            bus.request(topic("sequencer/cmd/abort"), AbortRequest())
    finally:
        stop(proc)


def test_pause_resume_and_a_leak_that_ends_the_mission(stack, observer, tmp_path):
    obs, bus = observer, observer.bus
    proc = stack.sequencer(write_mission(tmp_path, "leak", SEARCH_LONG))
    try:
        obs.wait(lambda: any(s.state == "search" for s in obs.states), WALL_S, "the search")
        reply = bus.request(topic("sequencer/cmd/pause"), Empty())
        assert "paused in search" in reply.detail
        obs.wait(lambda: obs.states[-1].state == "paused" and obs.states[-1].paused, 10, "paused")
        time.sleep(1.0)  # 10 s of sim time holding station
        v = obs.telemetry.velocity_ned_m_s
        assert math.hypot(v[0], v[1]) < 0.2
        with pytest.raises(Exception, match="cannot pause"):
            bus.request(topic("sequencer/cmd/pause"), Empty())
        bus.request(topic("sequencer/cmd/resume"), Empty())
        obs.wait(lambda: obs.states[-1].state == "search", 10, "searching again")
        obs.wait(lambda: obs.kinds("resume"), 5, "the resume event")
        assert obs.kinds("pause")
        bus.request(topic("sim/vehicle/cmd/inject"), SimVehicleInject(leak=True))
        obs.wait(lambda: obs.summary, WALL_S, "the summary after the leak")
        assert obs.summary.outcome == "aborted" and "leak" in obs.summary.reason
        assert obs.kinds("failsafe")
        obs.wait(lambda: obs.telemetry.depth_m < 0.5, WALL_S, "the vehicle at the surface")
    finally:
        bus.request(topic("sim/vehicle/cmd/inject"), SimVehicleInject(leak=False))
        stop(proc)


def test_the_api_drives_the_stack_from_outside(stack):
    """``services.sequencer.api.connect``: what tests outside the project use."""
    import asyncio

    from services.sequencer.api import connect
    from shared.bus import ZenohSettings

    async def drive():
        async with connect(
            "rov1", zenoh=ZenohSettings(connect=(stack.endpoint,)), name="outside"
        ) as rov:
            assert rov.telemetry.link == "connected" and rov.vehicle.has_dvl
            await rov.dive(to_depth=1.5)
            assert abs(rov.depth_m - 1.5) < 0.3
            async with rov.timeout(5.0):
                await rov.wait(1.0)  # 1 s of sim time, well within 5
            with pytest.raises(TimeoutError):
                async with rov.timeout(1.0):
                    await rov.wait(10.0)
            await rov.surface()
            return rov.depth_m, rov.telemetry.armed

    depth, armed = asyncio.run(drive())
    assert depth < 0.5 and not armed


def test_mission_run_from_the_command_line(stack, observer, tmp_path):
    """``seapick mission run FILE`` hosts the mission in its own process, serves the surface
    commands, and exits 0 when the mission completes."""
    import subprocess
    import sys

    from tests.mission.simstack import REPO

    plan = tmp_path / "down_up.toml"
    plan.write_text(
        '[[step]]\ndo = "dive"\nto_depth = 1.0\n\n[[step]]\ndo = "wait"\nseconds = 5\n\n'
        '[[step]]\ndo = "surface"\n'
    )
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "mission",
            "run",
            str(plan),
            "--json",
            "--connect",
            stack.endpoint,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=WALL_S,
    )
    assert r.returncode == 0, r.stderr[-1500:]
    assert '"outcome":"completed"' in r.stdout.replace(" ", "")
    assert any(s.state == "descend" for s in observer.states)
