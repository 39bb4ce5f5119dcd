"""Fixtures of the vehicle tests: a scripted MAVLink peer and the service as a real process."""

from __future__ import annotations

import os

import pytest

from tests.foundation.stack import spawn_component, stop
from tests.vehicle.peer import UdpPeer


@pytest.fixture
def peer():
    p = UdpPeer()
    yield p
    p.close()


@pytest.fixture
def service(router, child_env, peer):
    """``start(**config)``: the vehicle service on ``peer`` (``sim_time``/``speed``: follow a
    sim clock)."""
    procs = []

    def start(sim_time: bool = False, speed: float = 1.0, **config):
        config.setdefault("mavlink", peer.endpoint)
        proc = spawn_component(
            "services.vehicle", "vehicle", router, child_env, config, sim_time=sim_time, speed=speed
        )
        procs.append(proc)
        return proc

    yield start
    for p in procs:
        out = stop(p)
        if os.environ.get("SEAPICK_TEST_VERBOSE"):
            print(out)
