"""Fault tests on the whole simulated dive (issue #10, "Fault tests"): real processes under the
launcher, paced sim time, a small world with animals near the start (tests/deploy/faultstack.py).

1. One dive, every service killed with SIGKILL in turn: the launcher restarts each within 2 s,
   the vehicle holds its depth while any is down, the arm holds and is vented, the dive goes on
   to its end and surfaces (a killed sequencer's replacement runs the mission again from its
   start), and the logger's MCAP is read back (part 1 recovered, part 2 written by the
   restarted logger, which fetched from the launcher's history what came while it was down:
   the log loses at most a second across the kill).
2. One dive with the hardware faults of docs/manipulator.md, docs/vehicle.md and docs/camera.md
   mid-dive: the pneumatic driver unplugged and plugged back (link lost, arm vented, then
   reconnected), the autopilot rebooted (vehicle link lost, then back), the camera lost (its
   simulator killed: camera degraded, then back); the mission ends safely at the surface.
"""

from __future__ import annotations

import time

import pytest

from shared.messages import PneumaticInject, SimVehicleInject
from tests.deploy.faultstack import SERVICES, VEHICLE, FaultStack, largest_gap_s, read_log

SPEED = 6.0
RESTART_S = 2.0  # the launcher has a replacement running within this (wall)
LOG_LOSS_S = 1.0
DIVE_WALL_S = 170.0  # a whole dive may take this long on a loaded two-core machine
SURFACE_M = 0.5

# Searches (and picks what it finds) until the test has done its faults and says so with a
# file, whatever a search does when it is cut short; then surfaces.
MISSION = '''
import os

async def mission(rov):
    """faults: search a {size} x {size} m patch until told to end, pick and place what is found"""
    await rov.dive(to_altitude=0.6)
    start = rov.now()

    def over():
        return os.path.exists({flag!r}) or rov.now() - start > {max_s}

    while not over():
        async for target in rov.search(area=rov.patch({size}, {size})):
            if await rov.pick(target):
                await rov.place("basket")
            if over():
                break
    await rov.surface()
'''
MAX_DIVE_S = 1200.0  # sim s: the mission's own end should the test never say


# The sequencer first: its replacement starts the mission again (it keeps no state across
# a crash), so the other kills land in the mission that then runs to its end.
KILL_ORDER = ("sequencer", "vehicle", "manipulator", "camera_top", "perception", "logger")
assert set(KILL_ORDER) == set(SERVICES)


def _live(stack: FaultStack) -> bool:
    """The mission is under way (searching or later, not ended)."""
    state = stack.state()
    return "-> search" in state or "-> approach" in state or "-> settle" in state


def _start(tmp_path, size: float) -> FaultStack:
    mission = tmp_path / "mission.py"
    flag = tmp_path / "faults-done"
    mission.write_text(MISSION.format(size=size, flag=str(flag), max_s=MAX_DIVE_S))
    stack = FaultStack(tmp_path, mission, speed=SPEED)
    stack.start()
    return stack


def _finish(stack: FaultStack) -> dict:
    """Tell the mission to end, wait for its summary, then for the vehicle at the surface."""
    (stack.workdir / "faults-done").touch()
    stack.wait(lambda: stack.summaries, DIVE_WALL_S, "the mission's summary")
    stack.wait(
        lambda: stack.truth and stack.truth[-1].msg.depth_m < SURFACE_M,
        30.0,
        "the vehicle at the surface",
    )
    return {"summary": stack.summaries[-1], "events": list(stack.events)}


@pytest.fixture(scope="module")
def killed_dive(tmp_path_factory) -> dict:
    """One dive, each service killed in turn while the mission is live; what was seen."""
    tmp = tmp_path_factory.mktemp("killed")
    stack = _start(tmp, size=5)
    out: dict = {"kills": {}, "outage": {}}
    try:
        for name in KILL_ORDER:
            stack.wait(lambda: _live(stack), 90.0, f"a live mission before killing {name}")
            killed = time.monotonic()
            out["kills"][name] = stack.kill9(name)
            back = time.monotonic()
            out["outage"][name] = (killed, back)
            time.sleep(2.0)  # let it settle before the next one
        out["status"] = stack.status()
        out.update(_finish(stack))
        out["restarts"] = stack.restarts()
        out["truth"] = list(stack.truth)
        out["pneumatic"] = list(stack.pneumatic)
    finally:
        stack.stop()
    out["log"] = read_log(stack.logs, tmp)
    stamps = [t for t, _ in out["log"]["times"][f"seapick/{VEHICLE}/vehicle/telemetry"]]
    t0, t1 = out["outage"]["logger"]
    out["log_gap_s"] = largest_gap_s(stamps, _wall_ns(t0 - 5.0), _wall_ns(t1 + 5.0))
    s = out["summary"]
    print(f"\nkills: {out['kills']}\nlog gap around the logger kill: {out['log_gap_s']:.2f} s")
    print(f"outcome {s.outcome} ({s.reason}), placed {s.placed}, dive {s.dive_time_s} s")
    return out


def _wall_ns(monotonic_s: float) -> int:
    """A time.monotonic() instant as wall-clock ns (the logger's log_time)."""
    return time.time_ns() + int((monotonic_s - time.monotonic()) * 1e9)


def test_every_killed_service_is_restarted_within_2_s(killed_dive):
    kills = killed_dive["kills"]
    slow = {n: k for n, k in kills.items() if k["respawn_s"] > RESTART_S}
    assert not slow, f"restarted later than {RESTART_S} s: {slow} (all: {kills})"
    # ... and back on the bus after its start-up (imports, Zenoh, its run()): 1-3 s on an idle
    # machine, up to ~15 s on a two-core one running several suites (kill9 waits 30 s)
    assert all(k["alive_s"] < 30.0 for k in kills.values()), kills
    # the operator's view: every service alive, each restarted exactly once
    services = killed_dive["status"]["services"]
    launcher = services[f"{VEHICLE}/launcher"]["counters"]
    for name in SERVICES:
        assert services[f"{VEHICLE}/{name}"]["alive"], (name, services)
        assert launcher[f"restarts.{name}"] == 1, (name, launcher)
    assert all(killed_dive["restarts"][f"sim.{p}"] == 0 for p in ("clock", "vehicle", "pneumatic"))


def test_the_vehicle_holds_and_the_arm_is_safe_while_a_service_is_down(killed_dive):
    truth, pneumatic = killed_dive["truth"], killed_dive["pneumatic"]
    for name, (t0, t1) in killed_dive["outage"].items():
        during = FaultStack.between(truth, t0, t1)
        assert during, f"no vehicle truth while {name} was down"
        depths = [m.depth_m for m in during]
        assert max(depths) - min(depths) < 0.5, f"depth wandered while {name} was down: {depths}"
        assert not any(m.bottom_contact for m in during), f"hit the seabed while {name} was down"
        assert all(m.armed and m.autopilot_up for m in during), name
    # the manipulator's death: no new command reaches the driver, which holds (its watchdog
    # vents past watchdog_s of silence); its replacement starts vented (docs/manipulator.md)
    t0, t1 = killed_dive["outage"]["manipulator"]
    driver = FaultStack.between(pneumatic, t0, t1 + 5.0)
    assert driver, "no driver truth around the manipulator's kill"
    vented = [m for m in driver if m.vented or max(m.setpoints_pa, default=0.0) < 1000.0]
    assert vented, f"the arm was not vented after its service died: {driver[-1]}"


def test_the_dive_goes_on_to_its_end_after_the_kills(killed_dive):
    events, summary = killed_dive["events"], killed_dive["summary"]
    starts = [e for e in events if e.kind == "state" and "idle -> prepare" in e.detail]
    # the killed sequencer's replacement runs the mission again from its start
    assert len(starts) == 2, [e.detail for e in events if e.kind == "state"]
    assert summary.outcome == "completed", (summary.outcome, summary.reason)
    assert killed_dive["truth"][-1].msg.depth_m < SURFACE_M


def test_the_log_loses_at_most_a_second_across_a_logger_kill(killed_dive):
    log = killed_dive["log"]
    assert len(log["parts"]) == 2 and log["recovered"], log  # part 2 after the restart
    gap = killed_dive["log_gap_s"]
    assert gap <= LOG_LOSS_S, f"vehicle/telemetry has a {gap:.2f} s hole around the logger kill"
    # (that nothing fetched from the launcher is written twice is tests/logger/test_crash.py's:
    # here Zenoh's peer mesh itself delivers a few samples twice, 40 us apart, in the seconds
    # after the logger's new session joins)


def test_the_log_spans_the_dive_in_two_parts(killed_dive):
    log = killed_dive["log"]
    assert len(log["parts"]) == 2, log["parts"]
    first, second = (p.name for p in log["parts"])
    assert log["recovered"] == [first]  # part 1 was cut by the kill, recovered whole
    assert log["messages"][first] > 1000 and log["messages"][second] > 1000, log["messages"]
    stamps = [t for t, _ in log["times"][f"seapick/{VEHICLE}/vehicle/telemetry"]]
    t0, t1 = killed_dive["outage"]["logger"]
    assert stamps[0] < _wall_ns(t0) < _wall_ns(t1) < stamps[-1]  # before and after the kill


@pytest.fixture(scope="module")
def hardware_dive(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("hardware")
    stack = _start(tmp, size=4)
    out: dict = {}
    try:
        stack.wait(lambda: _live(stack), 90.0, "a live mission")
        out["unplug"] = _unplug(stack)
        out["reboot"] = _reboot(stack)
        out["camera"] = _camera_lost(stack)
        out.update(_finish(stack))
        out["arm_final"] = stack.latest_arm()
    finally:
        stack.stop()
    s = out["summary"]
    print(f"\nhardware faults: {out['unplug']}, {out['reboot']}, {out['camera']}")
    print(f"outcome {s.outcome} ({s.reason}), placed {s.placed}, dive {s.dive_time_s} s")
    return out


def _unplug(stack: FaultStack) -> dict:
    def link() -> str:
        arm = stack.latest_arm()
        return arm.link if arm else "none"

    stack.wait(lambda: link() == "connected", 20.0, "the driver link up")
    stack.request("sim/pneumatic/inject", PneumaticInject(action="unplug"))
    lost = stack.wait(lambda: link() != "connected" and link(), 10.0, "the driver link lost")
    stack.wait(lambda: stack.pneumatic and stack.pneumatic[-1].msg.vented, 10.0, "the arm vented")
    time.sleep(2.0)
    stack.request("sim/pneumatic/inject", PneumaticInject(action="replug"))
    stack.wait(lambda: link() == "connected", 20.0, "the driver link back")
    return {"lost": lost, "vented": True}


def _reboot(stack: FaultStack) -> dict:
    def link() -> str:
        tm = stack.latest_telemetry()
        return tm.link if tm else "none"

    before = stack.latest_telemetry().autopilot_reboots
    stack.request("sim/vehicle/cmd/inject", SimVehicleInject(reboot_s=12.0))
    stack.wait(lambda: link() == "lost", 20.0, "the autopilot link lost")
    stack.wait(lambda: link() == "connected", 30.0, "the autopilot link back")
    stack.wait(
        lambda: stack.latest_telemetry().autopilot_reboots > before, 10.0, "the reboot noticed"
    )
    return {"reboots": stack.latest_telemetry().autopilot_reboots - before}


def _camera_lost(stack: FaultStack) -> dict:
    def state() -> str:
        h = stack.health.get("camera_top")
        return h.state if h else ""

    stack.wait(lambda: state() == "ok", 20.0, "the camera ok")
    stack.kill9("sim.camera_top")  # the camera gone; the launcher brings its simulator back
    degraded = stack.wait(
        lambda: state() == "degraded" and stack.health["camera_top"].last_error,
        10.0,
        "the camera degraded",
    )
    stack.wait(lambda: state() == "ok", 20.0, "the camera back")
    return {"degraded": degraded}


def test_an_unplugged_driver_vents_the_arm_and_reconnects(hardware_dive):
    assert hardware_dive["unplug"]["lost"] in ("lost", "disconnected", "handshaking")
    assert hardware_dive["arm_final"].link == "connected"


def test_a_rebooted_autopilot_is_lost_then_back(hardware_dive):
    assert hardware_dive["reboot"]["reboots"] >= 1


def test_a_lost_camera_degrades_then_comes_back(hardware_dive):
    assert "frame" in hardware_dive["camera"]["degraded"]


def test_the_dive_with_hardware_faults_ends_safely(hardware_dive):
    summary = hardware_dive["summary"]
    # completed, or made safe (aborted by a failsafe: surfaced with the arm vented)
    assert summary.outcome in ("completed", "aborted"), (summary.outcome, summary.reason)
