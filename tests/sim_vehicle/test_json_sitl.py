"""The real ArduSub firmware (SITL) flies seapick's world: ``seapick sim vehicle --json-backend``
is its physics (the twin's hull, seabed, current), in lockstep. Needs ARDUSUB_SITL."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from tests.foundation.stack import REPO
from tests.sim_vehicle.sitl_json import ALT_HOLD, JsonSitl, needs_sitl

SEABED_M = 10.0
RANGEFINDER_DOWN_M = 0.15  # shared.frames: the echosounder below base_link
# the first instance tried, 90..99: not the vehicle tests' (1..89, tests/vehicle/sitl.py), which
# may be claiming one while this one starts (dives 100..199, the dive test 200..249, 250..255)
JSON_INSTANCES = 90


@pytest.fixture
def sitl_factory(tmp_path):
    made: list[JsonSitl] = []

    def make(instance: int, *backend_args: str) -> JsonSitl:
        made.append(JsonSitl(instance, tmp_path, backend_args))
        return made[-1]

    yield make
    for s in made:
        s.close()


def held(s: JsonSitl, depth_m: float, band_m: float, for_s: float):
    """until(): the depth has stayed within the band for ``for_s`` of sim time."""
    since = [None]

    def check() -> bool:
        d = s.state.get("depth_m")
        if d is None or abs(d - depth_m) > band_m:
            since[0] = None
            return False
        since[0] = s.state["sim_s"] if since[0] is None else since[0]
        return s.state["sim_s"] - since[0] >= for_s

    return check


@needs_sitl
def test_the_firmware_holds_5_m_over_seapick_s_seabed_and_its_rangefinder_sees_it(
    sitl_factory,
):
    s = sitl_factory(JSON_INSTANCES, "--seabed", str(SEABED_M), "--current", "0")
    s.pump(lambda: "range_m" in s.state and "depth_m" in s.state, 60.0, what="telemetry")
    # afloat: the firmware's depth is the backend's, its rangefinder the backend's rng_1
    assert abs(s.state["depth_m"]) < 0.2
    assert s.state["range_m"] == pytest.approx(SEABED_M - 0.15 - RANGEFINDER_DOWN_M, abs=0.1)
    s.set_mode(ALT_HOLD)
    s.arm()
    target = s.depth_target(5.0)
    s.pump(held(s, 5.0, 0.15, 5.0), 60.0, target, what="5 m held within 0.15 m for 5 s")
    altitude = SEABED_M - s.state["depth_m"] - RANGEFINDER_DOWN_M
    assert s.state["range_m"] == pytest.approx(altitude, abs=0.15)
    assert not any("Failed to parse" in t for t in s.state["texts"])


@needs_sitl
def test_a_current_pushes_the_firmware_s_vehicle(sitl_factory):
    # 0.3 m/s towards the east (1 m above the seabed; ~0.38 m/s at 5 m over a 10 m seabed)
    s = sitl_factory(
        JSON_INSTANCES, "--seabed", str(SEABED_M), "--current", "0.3", "--current-heading", "90"
    )
    s.set_mode(ALT_HOLD)
    s.arm()
    target = s.depth_target(5.0)
    s.pump(held(s, 5.0, 0.3, 2.0), 60.0, target, what="down at 5 m")
    s.pump(lambda: "local_ned" in s.state, 90.0, target, what="a local position (EKF origin)")
    n0, e0, _ = s.state["local_ned"]
    t0 = s.state["sim_s"]
    s.pump(lambda: s.state["sim_s"] - t0 >= 20.0, 30.0, target, what="20 s of drift")
    n1, e1, _ = s.state["local_ned"]
    drift = math.hypot(n1 - n0, e1 - e0)
    heading = math.degrees(math.atan2(e1 - e0, n1 - n0))
    assert drift > 2.0, f"drifted only {drift:.2f} m in 20 s"
    assert 90 - 35 < heading < 90 + 35, f"drifted towards {heading:.0f} deg, not east"


def test_bad_backend_arguments_are_refused_with_the_reason():
    out = subprocess.run(
        [sys.executable, "-m", "shared.cli", "sim", "vehicle", "--json-backend"]
        + ["--instance", "-1"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert out.returncode == 2 and "instance -1: expected 0..255" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
