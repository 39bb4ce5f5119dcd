"""Shared fixtures: a real Zenoh router on a free loopback port, buses joined to it, and
helpers to start real processes. Nothing here fakes the bus."""

from __future__ import annotations

import asyncio
import os
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from shared.bus import Bus, ZenohSettings
from shared.runtime.launchfile import free_port

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def router() -> Iterator[str]:
    """A Zenoh router on a free port; yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(ZenohSettings(mode="router", listen=(endpoint,)).to_config())
    try:
        yield endpoint
    finally:
        session.close()


@pytest.fixture
def bus_factory(router: str):
    """Make Buses (sync callbacks) joined to the test router; closed at the end."""
    made: list[Bus] = []

    def make(service: str = "test", vehicle: str = "rov1", loop=None) -> Bus:
        bus = Bus.open(vehicle, service, ZenohSettings(connect=(router,)), loop=loop)
        made.append(bus)
        return bus

    yield make
    for b in made:
        b.close()


@pytest.fixture
def child_env(router: str) -> dict[str, str]:
    """Environment for a child process: joins the test router, imports tests.* components."""
    env = dict(os.environ)
    env["SEAPICK_ZENOH_CONNECT"] = router
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


class LoopThread:
    """An asyncio loop on its own thread, for buses that dispatch to a loop."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def run(self, coro, timeout: float = 10.0):
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def stop(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(2)


@pytest.fixture
def loop_thread() -> Iterator[LoopThread]:
    lt = LoopThread()
    yield lt
    lt.stop()


PYTHON = sys.executable
