"""Helpers to run real components and launches from tests."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from shared.bus import ZenohSettings
from shared.runtime.service import Common

REPO = Path(__file__).resolve().parents[2]


def spawn_component(
    module: str,
    instance: str,
    router: str,
    env: dict[str, str],
    config: dict | None = None,
    sim_time: bool = False,
    speed: float = 1.0,
    vehicle: str = "rov1",
) -> subprocess.Popen:
    common = Common(
        vehicle=vehicle, zenoh=ZenohSettings(connect=(router,)), sim_time=sim_time, speed=speed
    )
    spec = {
        "module": module,
        "instance": instance,
        "config": config or {},
        "common": common.to_json(),
    }
    env = dict(env)
    env["SEAPICK_SIM_SPEED"] = repr(speed)
    return subprocess.Popen(
        [sys.executable, "-m", "shared.runtime.child", json.dumps(spec)],
        env=env,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )


def wait_for(predicate, timeout: float, interval: float = 0.02, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def stop(proc: subprocess.Popen, timeout: float = 5.0) -> str:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
    return out
