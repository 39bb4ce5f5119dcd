"""End to end on the simulated stack (real processes, real MAVLink, real pty): a simulated
gamepad inside SDL arms the vehicle, its stick becomes MANUAL_CONTROL and the simulated vehicle
moves; unplugging it or killing the teleop process gives neutral within 0.5 s; arm mode moves
the simulated arm and closes its gripper."""

from __future__ import annotations

import math
import os
import time

import pytest

from tests.foundation.stack import wait_for
from tests.teleop.stack import TeleopStack

NEUTRAL = (0, 0, 500, 0)


@pytest.fixture
def stack(tmp_path):
    s = TeleopStack(tmp_path)
    yield s
    out = s.close()
    if os.environ.get("SEAPICK_TEST_VERBOSE"):
        print(out, s.log("teleop_a"), s.log("vehicle"), s.log("manipulator"))


def test_pad_drives_the_simulated_vehicle_and_arm(stack):
    try:
        wait_for(
            lambda: stack.telemetry and stack.telemetry[-1].link == "connected",
            60,
            what="vehicle connected",
        )
        wait_for(lambda: stack.sent, 20, what="MANUAL_CONTROL from the vehicle service")
        stack.pad()  # the station answers: it is up
        # a held action fires once; fired before the station holds the lease it is refused
        wait_for(lambda: stack.status and stack.status[-1].holds_lease, 20, what="the lease")
        # arm with the pad: start held (for its hold time of a second) until the vehicle arms
        stack.hold_until("start", lambda: stack.telemetry[-1].armed, 20, "armed by the pad")
        # stick ahead: MANUAL_CONTROL x = 500 (gain 0.5) and the vehicle moves ahead
        start_n = stack.truth[-1].position_ned_m[0]
        heading = stack.truth[-1].yaw_rad
        t0 = stack.pad(axes={"lefty": -1.0})
        ts, axes = stack.first_sent(lambda a: a[0] == 500, t0, 3.0, "MANUAL_CONTROL x=500")
        assert axes == (500, 0, 500, 0)
        wait_for(
            lambda: math.hypot(*stack.truth[-1].velocity_ned_m_s[:2]) > 0.1,
            10,
            what="the vehicle moving",
        )
        wait_for(
            lambda: abs(stack.truth[-1].position_ned_m[0] - start_n) > 0.2, 10, what="0.2 m forward"
        )
        moved = stack.truth[-1].position_ned_m[0] - start_n
        assert moved * math.cos(heading) > 0, "moved backwards"
        # unplug: neutral within 0.5 s at the vehicle
        t_un = stack.pad(action="unplug")
        ts, _ = stack.first_sent(lambda a: a == NEUTRAL, t_un, 2.0, "neutral after the unplug")
        assert ts - t_un < 0.5, f"neutral {ts - t_un:.3f} s after the unplug"
        # replugged still deflected (a stale Bluetooth reconnect): stays neutral
        t_re = stack.pad(action="replug")
        time.sleep(1.0)
        after = stack.sent_since(t_re + 0.1)
        assert len(after) >= 10 and all(a == NEUTRAL for _, a in after), (
            "a stale stick drove the vehicle"
        )
        stack.pad(action="centre")
        time.sleep(0.4)
        # arm mode: the stick moves the gripper target forward, the simulated arm follows
        stack.hold("y", 0.15)
        wait_for(
            lambda: stack.arm_state and stack.arm_state[-1].link == "connected",
            20,
            what="manipulator linked",
        )
        tip0 = stack.arm_truth[-1].tip_m[0] if stack.arm_truth else 0.0
        stack.pad(axes={"lefty": -1.0})
        wait_for(
            lambda: stack.arm_truth and stack.arm_truth[-1].tip_m[0] > tip0 + 0.03,
            15,
            what="the simulated arm reaching forward",
        )
        stack.pad(axes={"lefty": 0.0, "righttrigger": 1.0})
        wait_for(lambda: stack.arm_truth[-1].gripper_closed, 10, what="the gripper closed")
        stack.pad(axes={"righttrigger": 0.0})
        # back to the vehicle; killed while driving: the vehicle service goes neutral in 0.5 s
        stack.hold("y", 0.15)
        t1 = stack.pad(axes={"lefty": -1.0})
        stack.first_sent(lambda a: a[0] == 500, t1, 3.0, "driving again")
        pid = stack.pid("teleop_a")
        t_kill = time.monotonic()
        os.kill(pid, 9)
        ts, _ = stack.first_sent(lambda a: a == NEUTRAL, t_kill, 3.0, "neutral after the kill")
        # the service's 0.5 s input timeout plus one 25 Hz period (and scheduling slack)
        assert ts - t_kill < 0.5 + 0.04 + 0.15, f"neutral {ts - t_kill:.3f} s after the kill"
    except BaseException:
        print(
            stack.log("teleop_a")[-4000:],
            stack.log("vehicle")[-2000:],
            stack.log("manipulator")[-2000:],
        )
        raise
