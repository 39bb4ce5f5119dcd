"""`seapick dive --sim`: the whole stack as processes, a short mission, the JSON summary; and
its refusals (no --sim, a mission that does not check, a bad launch file) before anything runs."""

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
KEYS = {
    "seen",
    "picked",
    "placed",
    "success_rate",
    "dive_time_s",
    "max_depth_m",
    "speed_factor",
    "log",
    "attempts",
    "grasps",
    "distance_m",
    "outcome",
    "keeping_up",
    "animals_in_area",
    "yield",
    "closures",
    "closure_success",
    "stones_tried",
    "stones_placed",
    "landings",
}
ONE = """name = "one animal near the start"

[[step]]
do = "dive"
to_altitude = 0.6

[[step]]
do = "collect"
area = [3, 3]
max_animals = 1
species = ["sea_cucumber", "urchin", "scallop"]

[[step]]
do = "surface"
"""


def dive(*args, cwd=REPO, timeout=400, env=None):
    """``seapick dive ...`` in ``cwd``: a dive writes its log to the launch file's
    ``directory = "logs"`` there, so a test that dives passes its own tmp_path (the repo's
    logs/ is the user's, and tests running side by side must not share a dive folder)."""
    env = dict(os.environ if env is None else env)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return subprocess.run(
        [sys.executable, "-m", "shared.cli", "dive", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def test_a_short_simulated_dive_prints_its_summary(tmp_path):
    plan = tmp_path / "one.toml"
    plan.write_text(ONE)
    r = dive(
        "--sim",
        "--json",
        "--mission",
        str(plan),
        "--speed",
        "10",
        "--timeout",
        "300",
        "--log-dir",
        str(tmp_path / "components"),
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary.keys() >= KEYS
    assert summary["outcome"] == "completed" and summary["mission"].endswith("one.toml")
    assert summary["placed"] >= 1 and summary["attempts"] >= 1
    assert summary["success_rate"] == round(summary["placed"] / summary["attempts"], 4)
    # the world's truth for the searched 3 x 3 m patch, and what the closures held
    assert summary["animals_in_area"] >= summary["placed"]
    assert summary["yield"] == round(summary["placed"] / summary["animals_in_area"], 4)
    assert summary["closures"] == summary["grasps"] >= 1
    assert 0 < summary["closure_success"] <= 1 and summary["stones_placed"] == 0
    assert summary["landings"] == 0  # the default current is weak: the vehicle hovers
    assert 9.0 < summary["max_depth_m"] < 10.0  # 0.6 m over a 10 m seabed
    assert summary["dive_time_s"] > 30 and summary["distance_m"] > 1
    # asked 10x, a ceiling: what the lockstep clock achieved on this machine, never more
    assert 0 < summary["speed_factor"] <= 10.5
    assert summary["log"] and Path(summary["log"]).is_absolute() and Path(summary["log"]).exists()
    assert Path(summary["log"]).is_relative_to(tmp_path / "logs")  # the launch file's, in cwd
    assert summary["keeping_up"]["frames_per_sim_s"]["camera/top/image"] > 0


def test_refusals_name_the_problem(tmp_path):
    r = dive()
    assert r.returncode == 2 and "only --sim" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[[step]]\ndo = 'swim'\n")
    r = dive("--sim", "--mission", str(bad))
    assert r.returncode == 2 and f"{bad}:2: unknown step 'swim'" in r.stderr
    r = dive("--sim", "--launch", str(tmp_path / "none.toml"))
    assert r.returncode == 2 and "no such launch file" in r.stderr
    r = dive("--sim", "--seed", "-3")
    assert r.returncode == 2 and "world_seed" in r.stderr and "below the minimum" in r.stderr


def test_without_a_dvl_the_search_flies_timed_legs_and_says_so(tmp_path):
    launch = (REPO / "deploy/sim.toml").read_text()
    assert "\n[sim.vehicle]\n" in launch
    no_dvl = tmp_path / "no-dvl.toml"
    no_dvl.write_text(launch.replace("\n[sim.vehicle]\n", "\n[sim.vehicle]\ndvl = false\n"))
    plan = tmp_path / "one.toml"
    plan.write_text(ONE)
    logs = tmp_path / "components"  # each component's output; the dive log goes to logs/
    r = dive(
        "--sim",
        "--json",
        "--launch",
        str(no_dvl),
        "--mission",
        str(plan),
        "--timeout",
        "300",
        "--log-dir",
        str(logs),
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["outcome"] == "completed" and summary["navigation"] == "timed"
    assert summary["distance_m"] > 1  # dead-reckoned from the timed legs
    said = (logs / "sequencer.log").read_text()
    assert "no DVL local position: timed legs" in said, said[-2000:]
