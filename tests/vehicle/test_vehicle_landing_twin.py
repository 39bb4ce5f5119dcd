"""Landing through the bus, against sim.vehicle (the twin, with bottom contact in its physics)
launched as real processes on the sim clock: land on its seabed, stay held down, lift again."""

from __future__ import annotations

import os

import pytest

from shared.bus import CommandRejected
from shared.frames import DEFAULT_MOUNTS
from shared.messages.vehicle import HoldAltitudeRequest, SetModeRequest, VehicleLand
from tests.vehicle.stack import arm_when_ready, start

SPEED = 5.0
SEABED_M = 10.0
MOUNT_M = DEFAULT_MOUNTS.rangefinder_m[2]


@pytest.fixture
def stack(tmp_path):
    s = start(
        tmp_path,
        speed=SPEED,
        service={"link_timeout_s": 5.0},
        sim={"depth_m": SEABED_M, "start_depth_m": 8.5},
        # lockstep: pressing down must follow the landing in sim time whatever the machine's
        # load (free running, a loaded run once saw the twin float 0.18 m up after "landed")
        clock={"lockstep": True},
    )
    yield s
    out = s.close()
    if os.environ.get("SEAPICK_TEST_VERBOSE"):
        print(out, s.log(), s.log("sim.vehicle"))


def test_land_on_the_twins_seabed_hold_down_and_lift(stack):
    with pytest.raises(CommandRejected, match="needs the vehicle armed"):
        stack.request("land", VehicleLand(action="land"))
    arm_when_ready(stack)
    stack.request("set_mode", SetModeRequest(mode="ALT_HOLD"))
    stack.until(lambda t: t.altitude_valid, 30, "the echosounder in range")
    stack.request(
        "hold_altitude",
        HoldAltitudeRequest(altitude_m=0.6, wait=True, tolerance_m=0.1, timeout_s=60),
        timeout=70,
    )
    reply = stack.request("land", VehicleLand(action="land", down_thrust=0.3))
    assert reply.detail.startswith("descending from")
    stack.until(lambda t: t.landing == "descending", 10, "descending")
    landed = stack.until(lambda t: t.landing == "landed", 90, "landed on the seabed")
    assert landed.bottom_contact and landed.mode == "STABILIZE"
    assert landed.altitude_valid and landed.altitude_source == "seabed_memory"
    # depth is base_link's; the sounder (altitude 0 when resting) sits at the frame's bottom
    assert landed.altitude_m <= 0.12 and abs(landed.seabed_depth_m - (SEABED_M - MOUNT_M)) <= 0.05
    # pressing down: the sample that says "landed" may predate the next MANUAL_CONTROL sent
    stack.until(lambda t: t.landing == "landed" and t.manual_sent[2] < 500, 10, "pressing down")
    truth = stack.truth[-1]
    assert truth.bottom_contact, f"the twin is {truth.altitude_m:.2f} m up, not on its seabed"

    window = stack.last().stamp_ns
    stack.sim_sleep(10.0)
    held = stack.since(window)
    assert all(t.landing == "landed" and t.bottom_contact for t in held)
    assert max(t.depth_m for t in held) - min(t.depth_m for t in held) <= 0.05
    truths = [t for t in list(stack.truth) if t.stamp_ns >= window]
    assert truths and all(t.bottom_contact for t in truths), "lifted off while held down"

    reply = stack.request("land", VehicleLand(action="lift"))
    assert "0.60 m above the seabed" in reply.detail
    hover = stack.until(lambda t: t.landing == "hover", 60, "hovering again")
    assert hover.mode == "ALT_HOLD" and not hover.bottom_contact
    assert abs(hover.altitude_m - 0.6) <= 0.1 and hover.altitude_target_m == 0.6
    assert not stack.truth[-1].bottom_contact
    log = stack.log()
    assert "seabed contact seen" in log and "landed: pressing down" in log
