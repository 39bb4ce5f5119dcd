"""`seapick dive --sim --autopilot ardusub-sitl`: the whole stack with the real ArduSub firmware
(SITL, a child of sim.vehicle, on the twin's physics in lockstep) instead of the twin. Needs
ARDUSUB_SITL (.ci/run sets it when ../shared/ardusub/run exists); the refusals run without."""

from __future__ import annotations

import json
import os

import pytest

from shared.sitl import free_instance
from tests.mission.test_dive_cli import KEYS, ONE, REPO, dive
from tests.vehicle.sitl import skip_reason

SITL_SKIP = skip_reason()
TEST_INSTANCES = range(200, 250)  # this test's own (other SITL tests: 1..99; dives: 100..199)


@pytest.mark.skipif(SITL_SKIP is not None, reason=SITL_SKIP or "")
def test_a_short_dive_with_the_real_firmware_completes(tmp_path):
    plan = tmp_path / "one.toml"
    plan.write_text(ONE)
    launch = (REPO / "deploy/sim.toml").read_text()
    assert "\n[services.sequencer]\n" in launch
    short = tmp_path / "sim.toml"  # one try per animal: the test's wall time stays short
    short.write_text(
        launch.replace("\n[services.sequencer]\n", "\n[services.sequencer]\nretries = 0\n")
    )
    logs = tmp_path / "components"  # each component's output; the dive log goes to logs/
    instance = free_instance(TEST_INSTANCES)
    options = f"--autopilot ardusub-sitl --sitl-instance {instance} --speed max --timeout 240"
    r = dive(
        "--sim",
        "--json",
        *options.split(),
        "--launch",
        short,
        "--mission",
        plan,
        "--log-dir",
        logs,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:] + _tail(logs / "sim.vehicle.log")
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary.keys() >= KEYS
    assert summary["outcome"] == "completed"
    assert 9.0 < summary["max_depth_m"] < 10.0  # 0.6 m over a 10 m seabed: the firmware's depth
    # the firmware holds depth and, on SITL's external navigation (as on a DVL), its place:
    # the search flies gotos on its local position, the cameras see the seabed, perception
    # finds an animal and the arm tries it. Whether one try holds is not asserted: hovering in
    # the 0.2 m/s current the vehicle wanders ~15 mm (std) with the firmware as with the twin,
    # and about half the closures hold (docs/sim-vehicle.md has the seeded dive's figures)
    assert summary["navigation"] == "dvl", summary
    assert summary["seen"] >= 1 and summary["attempts"] >= 1
    said = (logs / "sim.vehicle.log").read_text(errors="replace")
    assert f"ArduSub SITL instance {instance} started" in said
    assert "the firmware runs in lockstep" in said and "the firmware's first physics step" in said
    assert f"ArduSub SITL instance {instance} stopped" in said  # by its PID, with the stack


def test_the_firmware_without_a_launcher_is_one_line_naming_what_to_set(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "ARDUSUB_SITL"}
    r = dive("--sim", "--autopilot", "ardusub-sitl", env=env, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "set ARDUSUB_SITL" in r.stderr, r.stderr
    r = dive("--sim", "--autopilot", "twin", "--sitl-instance", "3", env=env, timeout=60)
    assert r.returncode == 2 and "only with --autopilot ardusub-sitl" in r.stderr, r.stderr


def _tail(path, n: int = 40) -> str:
    try:
        return "\n" + "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""
