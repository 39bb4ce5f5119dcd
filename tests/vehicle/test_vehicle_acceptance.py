"""Acceptance, through the bus, against sim.vehicle launched as real processes on the sim clock:
dive and hold depth/heading in a current, surge, goto, settle above the seabed, surface; the
GCS and leak failsafes; the autopilot killed and restarted."""

from __future__ import annotations

import math
import os
import signal
import statistics

import pytest

from shared.bus import CommandRejected
from shared.messages import SimVehicleInject
from shared.messages.vehicle import (
    ArmRequest,
    GotoRequest,
    HoldAltitudeRequest,
    HoldDepthRequest,
    HoldHeadingRequest,
    MoveRequest,
    ParamRequest,
    SetModeRequest,
)
from shared.runtime.launchfile import free_port
from shared.topics import topic
from tests.foundation.stack import wait_for
from tests.vehicle.stack import arm_when_ready, start

INJECT = topic("sim/vehicle/cmd/inject")
SPEED = 6.0
# A loaded 2-core machine can stall a process for a few hundred ms of wall time, i.e. seconds of
# sim time at this speed: the flight tests allow the link 5 s of sim time (the loss test keeps 3).
FLIGHT = {"link_timeout_s": 5.0}


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.fixture
def stacks():
    made = []
    yield made
    for s in made:
        out = s.close()
        if os.environ.get("SEAPICK_TEST_VERBOSE"):
            print(out, s.log(), s.log("sim.vehicle"))


def test_dive_hold_in_a_current_surge_goto_settle_and_surface(tmp_path, stacks):
    stack = start(tmp_path, speed=SPEED, service=FLIGHT, sim={"depth_m": 10.0})
    stacks.append(stack)
    stack.bus.request(
        INJECT, SimVehicleInject(current_ned_m_s=(0.15, 0.26, 0.0)), timeout=10
    )  # 0.3 m/s
    arm_when_ready(stack)
    assert stack.request("set_mode", SetModeRequest(mode="ALT_HOLD")).detail.startswith(
        "set_mode ALT_HOLD"
    )
    start_ns = stack.last().stamp_ns
    stack.request(
        "hold_depth", HoldDepthRequest(depth_m=5.0, wait=True, tolerance_m=0.1, timeout_s=20.0)
    )
    took = (stack.last().stamp_ns - start_ns) / 1e9
    assert took <= 20.5, f"5.0 m reached after {took:.1f} s"

    heading = 1.2
    stack.request(
        "hold_heading", HoldHeadingRequest(heading_rad=heading, wait=True, timeout_s=20.0)
    )
    window = stack.last().stamp_ns
    stack.sim_sleep(20.0)
    held = stack.since(window)
    depths = [t.depth_m for t in held]
    errors = [abs(wrap(t.heading_rad - heading)) for t in held]
    assert max(abs(d - 5.0) for d in depths) <= 0.1, f"depth {min(depths):.3f}..{max(depths):.3f}"
    assert math.degrees(max(errors)) <= 3.0, (
        f"heading error up to {math.degrees(max(errors)):.1f} deg"
    )
    truth = stack.truth[-1]
    assert math.hypot(*truth.current_ned_m_s[:2]) == pytest.approx(0.3, abs=0.01)
    assert abs(truth.depth_m - 5.0) <= 0.15
    assert stack.last().depth_target_m == 5.0 and stack.last().heading_target_rad == pytest.approx(
        heading
    )
    tf = stack.tf[-1].transforms[0]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("ned", "base_link") and abs(
        tf.translation.z - 5.0
    ) <= 0.15
    assert 2 * math.atan2(tf.rotation.z, tf.rotation.w) == pytest.approx(heading, abs=0.06)
    for packet in (
        ("rx", "HEARTBEAT"),
        ("rx", "ATTITUDE"),
        ("tx", "HEARTBEAT"),
        ("tx", "MANUAL_CONTROL"),
        ("tx", "SET_POSITION_TARGET_GLOBAL_INT"),
        ("tx", "SET_ATTITUDE_TARGET"),
    ):
        assert stack.packets[packet] > 0, f"no {packet} on vehicle/mavlink"

    def forward_speed(samples):
        return statistics.mean(
            t.velocity_ned_m_s[0] * math.cos(heading) + t.velocity_ned_m_s[1] * math.sin(heading)
            for t in samples
        )

    before = forward_speed(stack.since(stack.last().stamp_ns - int(2e9)))
    move_start = stack.last().stamp_ns
    assert stack.request("move", MoveRequest(x=600, duration_s=6.0)).detail == "moved for 6 s"
    during = forward_speed(
        [t for t in stack.since(move_start + int(3e9)) if t.stamp_ns <= move_start + int(6e9)]
    )
    assert during - before >= 0.25, f"surge adds {during - before:.2f} m/s forward"

    here = stack.last().position_ned_m
    target = (here[0] - 3.0, here[1] + 2.0)
    reply = stack.request(
        "goto",
        GotoRequest(
            north_m=target[0], east_m=target[1], tolerance_m=0.25, timeout_s=60.0, hold=True
        ),
        timeout=40,
    )
    assert reply.detail.startswith("reached") and reply.detail.endswith("holding station")
    stack.sim_sleep(5.0)
    assert (
        math.hypot(
            stack.last().position_ned_m[0] - target[0], stack.last().position_ned_m[1] - target[1]
        )
        <= 0.4
    )
    assert stack.last().motion == "goto" and stack.last().goto_target_ned_m == pytest.approx(target)

    stack.request(
        "hold_altitude",
        HoldAltitudeRequest(altitude_m=0.5, wait=True, tolerance_m=0.1, timeout_s=40.0),
        timeout=40,
    )
    stack.sim_sleep(3.0)
    tm = stack.last()
    assert (
        tm.altitude_valid
        and abs(tm.altitude_m - 0.5) <= 0.1
        and abs(tm.seabed_depth_m - 10.0) <= 0.3
    )
    assert tm.depth_target_m == pytest.approx(tm.seabed_depth_m - 0.5, abs=0.15)

    stack.request("set_mode", SetModeRequest(mode="SURFACE"))
    surfaced = stack.until(
        lambda t: t.depth_m is not None and t.depth_m < 0.3, 30, "the vehicle surfacing"
    )
    assert (
        surfaced.mode == "SURFACE" and surfaced.depth_target_m is None
    )  # the hold ended with ALT_HOLD


def test_gcs_heartbeat_and_leak_failsafes_take_the_configured_action(tmp_path, stacks):
    stack = start(tmp_path, speed=SPEED, service=FLIGHT)
    stacks.append(stack)
    assert (
        stack.request("param", ParamRequest(name="FS_GCS_ENABLE", value=4.0)).value == 4.0
    )  # surface
    assert stack.request("param", ParamRequest(name="FS_GCS_TIMEOUT", value=3.0)).value == 3.0
    assert (
        stack.request("param", ParamRequest(name="FS_LEAK_ENABLE", value=2.0)).value == 2.0
    )  # surface
    assert stack.request("param", ParamRequest(name="FS_GCS_ENABLE")).value == 4.0
    arm_when_ready(stack)
    stack.request("set_mode", SetModeRequest(mode="ALT_HOLD"))
    stack.request(
        "hold_depth", HoldDepthRequest(depth_m=3.0, wait=True, tolerance_m=0.15, timeout_s=30.0)
    )

    # the GCS goes quiet (the vehicle ignores everything from us for 8 s)
    muted = stack.bus.request(INJECT, SimVehicleInject(mute_gcs_s=8.0), timeout=10).stamp_ns
    fs = stack.until(lambda t: t.mode == "SURFACE", 20, "the GCS failsafe's SURFACE")
    after = (fs.stamp_ns - muted) / 1e9
    # FS_GCS_TIMEOUT after the last heartbeat the vehicle heard, which came up to one heartbeat
    # period (1 s) before the mute (seen beside busy loops: 2.9996 s after it)
    assert 2.0 <= after <= 5.0, (
        f"failsafe {after:.3f} s after the heartbeats stopped (FS_GCS_TIMEOUT 3 s)"
    )
    assert (
        "gcs"
        in stack.until(lambda t: "gcs" in t.failsafe, 10, "failsafe gcs in telemetry").failsafe
    )
    assert any("heartbeat lost" in m.text for m in stack.texts)
    assert fs.armed and fs.link == "connected" and fs.depth_target_m is None
    stack.until(
        lambda t: "gcs" not in t.failsafe, 30, "the GCS failsafe clearing once heartbeats are heard"
    )

    # back down from SURFACE in one request (switch_mode), then a leak with FS_LEAK_ENABLE = 2
    reply = stack.request(
        "hold_depth",
        HoldDepthRequest(
            depth_m=3.0, wait=True, tolerance_m=0.15, timeout_s=30.0, switch_mode=True
        ),
    )
    assert reply.detail.startswith("reached 3.00 m") and stack.last().mode == "ALT_HOLD"
    stack.bus.request(INJECT, SimVehicleInject(leak=True), timeout=10)
    leak = stack.until(lambda t: t.leak and t.mode == "SURFACE", 20, "the leak failsafe's SURFACE")
    assert "leak" in leak.failsafe and leak.system_status == "CRITICAL"
    assert any(m.text == "Leak Detected" for m in stack.texts)
    assert any(
        m.message == "Leak Detected" and m.name == "autopilot" and m.level >= 4 for m in stack.logs
    )
    stack.until(lambda t: t.depth_m < 0.5, 30, "surfacing after the leak")


@pytest.mark.parametrize("transport", ["udpin", "udpout", "tcp"])
def test_autopilot_killed_and_restarted_link_loss_reported_and_recovered(
    tmp_path, stacks, transport
):
    port = free_port()
    links = {
        "udpin": ({"mavlink": f"udpout:127.0.0.1:{port}"}, {"mavlink": f"udpin:127.0.0.1:{port}"}),
        "udpout": ({"mavlink": f"udpin:127.0.0.1:{port}"}, {"mavlink": f"udpout:127.0.0.1:{port}"}),
        "tcp": (
            {"mavlink": f"tcpin:127.0.0.1:{port}"},  # like ArduSub SITL's tcp 5760
            {"mavlink": f"tcp:127.0.0.1:{port}", "reconnect_s": 0.2},
        ),
    }[transport]
    stack = start(tmp_path, speed=4.0, sim=links[0], service=links[1])
    stacks.append(stack)
    arm_when_ready(stack)
    os.kill(stack.pid("sim.vehicle"), signal.SIGKILL)
    lost = stack.until(lambda t: t.link == "lost", 15, "link lost")
    assert lost.heartbeat_age_s >= 3.0
    with pytest.raises(
        CommandRejected, match=r"autopilot link lost \(no HEARTBEAT for \d+\.\d s\)"
    ):
        stack.request("arm", ArmRequest(), timeout=10)
    back = stack.until(
        lambda t: t.link == "connected" and t.attitude_valid and t.depth_m is not None,
        40,
        "telemetry resuming from the restarted autopilot",
    )
    assert not back.armed and back.mode == "MANUAL"  # a fresh autopilot
    assert stack.health["launcher"].counters.get("restarts.sim.vehicle", 0) >= 1
    wait_for(
        lambda: stack.health["vehicle"].counters.get("link.losses", 0) >= 1,
        10,
        what="the loss counted",
    )

    # the autopilot reboots in place (stops answering for 5 s, then boots afresh)
    stack.bus.request(INJECT, SimVehicleInject(reboot_s=5.0), timeout=10)
    stack.until(lambda t: t.link == "lost", 15, "link lost during the reboot")
    back = stack.until(
        lambda t: t.link == "connected" and t.attitude_valid, 30, "link back after the reboot"
    )
    assert back.autopilot_reboots >= 1 and not back.armed
    arm_when_ready(stack)
    stack.until(lambda t: t.armed, 10, "armed again")
