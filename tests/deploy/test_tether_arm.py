"""The arm's tether-loss policy: the manipulator service against the simulated pneumatic driver
(real processes, the pty, the bus); the test stands in for the vehicle and publishes
``vehicle/tether`` (and the depth)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from shared.bus import CommandRejected
from shared.messages import TetherState
from shared.topics import topic
from tests.manipulator.conftest import SPEED, Stack, wait_for

TETHER = topic("vehicle/tether")
TARGET = (0.12, 0.0, -0.30)
HOME = (0.0, 0.0, -0.27)


@pytest.mark.parametrize("policy", ["hold", "vent"])
def test_the_arm_holds_or_vents_on_tether_loss_and_obeys_again_when_back(router, tmp_path, policy):
    stack = Stack(router, tmp_path)
    state = {"link": "linked"}
    stop = threading.Event()

    def publish_tether() -> None:  # as the vehicle does: 2 Hz
        while not stop.wait(0.5):
            lost = state["link"] == "lost"
            stack.bus.publish(
                TETHER,
                TetherState(
                    link=state["link"],  # type: ignore[arg-type]
                    action="hold" if lost else "none",
                    reason="no surface heartbeat from surface for 3 s" if lost else "",
                ),
            )

    threading.Thread(target=publish_tether, daemon=True).start()
    try:
        stack.procs.start("sim.clock", "sim.clock", {"rate_hz": 100.0}, sim_time=True, speed=SPEED)
        stack.procs.start("sim.pneumatic", "sim.pneumatic", {"port": stack.port}, True, SPEED)
        config = {"port": stack.port, "arm_on_tether_loss": policy}
        stack.procs.start("services.manipulator", "manipulator", config, True, SPEED)
        stack.wait_state(lambda s: s.link == "connected" and s.motion_allowed, 30, "the arm ready")
        stack.goto(TARGET)
        before = np.array(stack.states[-1].setpoints_pa)
        assert before.max() > 20_000  # pressurised: venting is visible

        state["link"] = "lost"
        expected = "holding" if policy == "hold" else "vented"
        after = stack.wait_state(lambda s: s.motion == expected, 10, f"the arm {expected}")
        setpoints = np.array(after.setpoints_pa)
        if policy == "hold":
            assert np.allclose(setpoints, before, atol=2_000)  # the same pressures, kept
        else:
            assert setpoints.max() < 1_000  # every channel to 0 kPa
        for send in (lambda: stack.goto(HOME), lambda: stack.goto(TARGET, wait=False)):
            with pytest.raises(CommandRejected, match="tether is lost"):
                send()

        state["link"] = "linked"

        def accepted():
            try:
                return stack.goto(HOME)
            except CommandRejected as exc:
                assert "tether" in str(exc)
                return None

        reply = wait_for(accepted, 15, "a goto accepted with the tether back", interval=0.2)
        assert reply.motion == "at_target"
    except AssertionError:
        print(stack.procs.log("manipulator"))
        raise
    finally:
        stop.set()
        stack.close()
