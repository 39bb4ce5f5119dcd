"""The teleop service as a real process on a real bus, driven by a simulated gamepad inside
SDL: sticks -> vehicle/manual, the 25 Hz stream, unplug/replug, held buttons, a frozen or
killed station, and the control lease handed over between two stations."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from shared.bus import CommandRejected
from shared.messages import Accepted, CommandError, decode
from shared.messages.arm import ArmCommandReply, ArmGoto
from shared.messages.teleop import LeaseRequest
from shared.topics import topic
from tests.conftest import REPO
from tests.foundation.stack import wait_for

NEUTRAL = (0, 0, 500, 0)
LEASE_CMD = topic("teleop/{station}/lease")


def axes(m) -> tuple[int, int, int, int]:
    return (m.x, m.y, m.z, m.r)


def test_sticks_drive_vehicle_manual_and_the_stream_is_25_hz(stations, recorder):
    a = stations("a")
    wait_for(lambda: recorder.holder() == "a", 5.0, what="a takes the vacant lease")
    t0 = a.pad(axes={"lefty": -1.0, "rightx": 0.5})  # full ahead, half yaw right
    _, m = recorder.wait_manual(lambda m: m.x > 0, t0, what="surge from the stick")
    # Cockpit's ROV mapping at gain 0.5: full stick = 500; half stick through expo 0.3
    ts, m = recorder.wait_manual(lambda m: m.x == 500 and m.r > 0, t0)
    assert m.source == "a" and m.y == 0 and m.z == 500
    assert 100 < m.r < 250, m.r  # 0.5 -> deadzone-rescaled 0.444 -> expo 0.36 -> x 0.5 gain
    assert ts - t0 < 0.5
    a.pad(axes={"righty": -1.0, "leftx": 1.0, "lefty": 0.0, "rightx": 0.0})
    recorder.wait_manual(
        lambda m: m.z == 750 and m.y == 500 and m.x == 0, t0, what="heave up, sway right"
    )
    a.pad(action="centre")
    t1 = time.monotonic()
    time.sleep(1.0)
    window = recorder.manual_since(t1 + 0.2, "a")
    assert 15 <= len(window) <= 25, f"{len(window)} messages in 0.8 s at 25 Hz (20 expected)"
    assert all(axes(m) == NEUTRAL for _, m in window)


def test_unplug_is_neutral_at_once_and_a_replugged_stale_stick_is_ignored(stations, recorder):
    a = stations("a")
    wait_for(lambda: recorder.holder() == "a", 5.0, what="lease")
    t0 = a.pad(axes={"lefty": -1.0})
    recorder.wait_manual(lambda m: m.x == 500, t0, what="driving")
    t_unplug = a.pad(action="unplug")
    ts, _ = recorder.wait_manual(
        lambda m: axes(m) == NEUTRAL, t_unplug, what="neutral after unplug"
    )
    assert ts - t_unplug < 0.5, f"neutral {ts - t_unplug:.3f} s after the unplug"
    # neutral keeps streaming while the pad is gone
    time.sleep(0.5)
    gone = recorder.manual_since(ts + 0.05, "a")
    assert len(gone) >= 5 and all(axes(m) == NEUTRAL for _, m in gone)
    recorder.wait_status("a", lambda s: not s.input_connected, what="status: pad disconnected")
    # Cockpit 2863: the pad comes back still reporting full ahead -> must not drive
    t_replug = a.pad(action="replug")
    recorder.wait_status(
        "a", lambda s: s.input_connected and s.recentre_required, what="recentre required"
    )
    time.sleep(1.0)
    after = recorder.manual_since(t_replug, "a")
    assert len(after) >= 10 and all(axes(m) == NEUTRAL for _, m in after), (
        "a stale stick drove the vehicle"
    )
    # centred, then deflected again: obeyed
    a.pad(action="centre")
    recorder.wait_status("a", lambda s: not s.recentre_required, what="input live after centring")
    t2 = a.pad(axes={"lefty": -1.0})
    recorder.wait_manual(lambda m: m.x == 500, t2, what="driving after centring")


def test_a_killed_or_frozen_station_stops_driving(stations, recorder):
    a = stations("a")
    wait_for(lambda: recorder.holder() == "a", 5.0, what="lease")
    t0 = a.pad(axes={"lefty": -1.0})
    recorder.wait_manual(lambda m: m.x == 500, t0, what="driving")
    # frozen: nothing more is sent; thawed after longer than the lease timeout, it drops the lease
    a.proc.send_signal(signal.SIGSTOP)
    t_stop = time.monotonic()
    time.sleep(1.8)
    a.proc.send_signal(signal.SIGCONT)
    frozen = [m for ts, m in recorder.manual_since(t_stop + 0.1, "a") if ts < t_stop + 1.7]
    assert frozen == [], "a frozen station published"
    wait_for(lambda: recorder.holder() == "", 3.0, what="the lease dropped after the stall")
    t_thaw = time.monotonic()
    time.sleep(0.5)
    assert all(axes(m) == NEUTRAL for _, m in recorder.manual_since(t_thaw - 0.2, "a")), (
        "drove after a stall"
    )
    # killed: the stream ends
    a.proc.kill()
    a.proc.wait(5)
    t_kill = time.monotonic()
    time.sleep(0.5)
    assert recorder.manual_since(t_kill + 0.05, "a") == []


def test_lease_hand_over_between_two_stations(stations, recorder, bus_factory, child_env, router):
    a = stations("a")
    wait_for(lambda: recorder.holder() == "a", 5.0, what="a holds the lease")
    b = stations("b", lease_timeout_s=3.0)  # generous: a loaded machine may delay a's states
    time.sleep(1.5)  # b heard a: it does not take the lease by itself
    assert recorder.holder() == "a"
    t0 = b.pad(axes={"lefty": -1.0})
    a.pad(axes={"lefty": 1.0})
    time.sleep(0.5)
    assert recorder.manual_since(t0, "b") == [], "a station without the lease drove"
    assert any(m.x == -500 for _, m in recorder.manual_since(t0, "a"))
    ctl = bus_factory("lease-cli")
    with pytest.raises(CommandRejected, match="does not hold the lease"):
        ctl.request(LEASE_CMD, LeaseRequest(action="handover", requester="b"), station="b")
    # the explicit request, from the CLI, to station b: b asks a, a hands over and shows it
    env = dict(child_env)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "shared.cli",
            "teleop",
            "lease",
            "take",
            "--station",
            "b",
            "--connect",
            router,
        ],
        env=env,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 0, out.stderr
    assert "holder: b" in out.stdout
    t_hand = time.monotonic()
    wait_for(lambda: recorder.holder() == "b", 3.0, what="b holds the lease")
    st_a = recorder.wait_status("a", lambda s: not s.holds_lease, what="a knows it lost the lease")
    assert st_a.last_error == "" or "lease" not in st_a.last_error
    recorder.wait_manual(lambda m: m.x == 500, t_hand, source="b", what="b drives")
    time.sleep(0.5)
    late_a = recorder.manual_since(time.monotonic() - 0.4, "a")
    assert late_a == [], "a still drove after the hand-over"
    last = [m for _, m in recorder.lease][-1]
    assert last.previous == "a" and "taken over by b" in last.reason
    # the holder saw the request: its page lists it
    import json
    import urllib.request

    state = json.loads(urllib.request.urlopen(a.url + "api/state", timeout=5).read())
    assert any("passed to b" in al["text"] for al in state["alerts"]), state["alerts"]
    assert state["lease"]["holder"] == "b" and not state["lease"]["mine"]
    # bad requests get a reason, never an effect
    key = ctl.key(LEASE_CMD, station="b")
    for payload, words in (
        (b'{"action": "steal"}', b"steal"),
        (b'{"action": "take", "requester": "no spaces allowed"}', b"requester"),
        (b"not json", b"malformed"),
    ):
        replies = list(ctl.session.get(key, payload=payload, timeout=3.0))
        assert replies and replies[0].err is not None, payload
        err = decode(replies[0].err.payload.to_bytes(), CommandError)
        assert err.code == "invalid" and words.decode() in err.reason, err
    with pytest.raises(CommandRejected, match="does not hold the lease"):
        ctl.request(LEASE_CMD, LeaseRequest(action="release"), station="a", timeout=3.0)
    assert recorder.holder() == "b"


def test_a_bad_mapping_file_is_refused_naming_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[buttons]\nstart = "launch_torpedo"\n')
    out = subprocess.run(
        [sys.executable, "-m", "shared.cli", "teleop", "mapping", str(bad)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert out.returncode == 2
    assert "bad.toml: buttons.start: unknown action 'launch_torpedo'" in out.stderr


def test_buttons_held_actions_and_arm_mode(stations, recorder, bus_factory):
    """One station through a session: held arm/disarm, triggers ignored while driving, then
    arm mode jogging the gripper target to the workspace edge, and the gripper."""
    from shared.kinematics import reachable

    served = bus_factory("fake-vehicle-and-arm")
    calls: list[tuple[str, float]] = []
    for name in ("arm", "disarm"):
        served.serve(
            topic(f"vehicle/cmd/{name}"),
            lambda req, n=name: (calls.append((n, time.monotonic())), Accepted(detail=n))[1],
        )
    gotos: list[ArmGoto] = []
    grips: list[str] = []
    served.serve(
        topic("manipulator/cmd/goto"),
        lambda r: (gotos.append(r), ArmCommandReply(command_id=len(gotos)))[1],
    )
    served.serve(
        topic("manipulator/cmd/gripper"), lambda r: (grips.append(r.action), ArmCommandReply())[1]
    )
    a = stations("a", arm_speed_m_s=0.2, gain=1.0)
    wait_for(lambda: recorder.holder() == "a", 5.0, what="lease")
    # held actions: a short press does nothing, a 1 s hold fires once
    a.pad(buttons={"start": True})
    time.sleep(0.5)
    a.pad(buttons={"start": False})
    time.sleep(0.3)
    assert calls == [], "a short press armed"
    t0 = a.pad(buttons={"start": True})
    wait_for(lambda: calls, 3.0, what="arm after holding start")
    held = calls[0][1] - t0
    assert calls[0][0] == "arm" and 0.9 <= held < 2.0, held
    time.sleep(0.8)
    assert len(calls) == 1, "one hold fires once"
    a.pad(buttons={"start": False, "back": True})
    wait_for(lambda: len(calls) == 2, 3.0, what="disarm after holding back")
    assert calls[1][0] == "disarm"
    a.pad(buttons={"back": False})
    # the triggers do nothing while driving the vehicle
    a.pad(axes={"righttrigger": 1.0})
    time.sleep(0.4)
    a.pad(axes={"righttrigger": 0.0})
    assert grips == []
    # arm mode
    a.pad(buttons={"y": True})
    time.sleep(0.1)  # a human press; SDL's virtual pad only reports what lasts past a poll
    a.pad(buttons={"y": False})
    recorder.wait_status("a", lambda s: s.mode == "arm", what="arm mode")
    t1 = a.pad(axes={"lefty": -1.0})  # forward, at 0.2 m/s: out to the workspace edge in ~1 s
    time.sleep(2.0)
    a.pad(axes={"lefty": 0.0})
    assert all(axes(m) == NEUTRAL for _, m in recorder.manual_since(t1, "a")), (
        "arm mode moved the vehicle"
    )
    wait_for(lambda: len(gotos) >= 5, 3.0, what="goto stream")
    xs = [g.point_m[0] for g in gotos]
    assert xs == sorted(xs) and xs[-1] > 0.1, xs  # moved forward (arm_mount +x)
    assert all(bool(reachable(g.point_m)) for g in gotos), "a target outside the workspace"
    # The status (2 Hz) may be older than the last goto: wait for one that has caught up.
    status = recorder.wait_status(
        "a",
        lambda s: (
            s.arm_target_clamped
            and s.arm_target_m is not None
            and abs(s.arm_target_m[0] - gotos[-1].point_m[0]) <= 2e-3
        ),
        what="clamped at the edge, as the last goto",
    )
    assert status.arm_target_m[0] == pytest.approx(gotos[-1].point_m[0], abs=2e-3)
    a.pad(axes={"righttrigger": 1.0})
    wait_for(lambda: grips == ["close"], 3.0, what="gripper close")
    a.pad(axes={"righttrigger": 0.0, "lefttrigger": 1.0})
    wait_for(lambda: grips == ["close", "open"], 3.0, what="gripper open")
