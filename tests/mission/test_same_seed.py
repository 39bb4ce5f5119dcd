"""Same seed, same dive ([sim-time] item 3): one short seeded dive, whole stack, in lockstep,
at --speed 3, at --speed 10 and beside two busy loops (../shared/tools/under-load), run side by
side: the same outcome, counts and species, the dive time within 2 %."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.mission.test_dive_cli import ONE as PLAN  # one animal near the start

REPO = Path(__file__).resolve().parents[2]
UNDER_LOAD = REPO.parent / "shared" / "tools" / "under-load"
SAME = ("outcome", "seen", "attempts", "grasps", "picked", "placed", "lost", "species_placed")


def start(tmp: Path, name: str, speed: str, wrapper: list[str]) -> subprocess.Popen:
    """A dive with its own logger folder (two dives must not share one)."""
    folder = tmp / name
    folder.mkdir()
    launch = (REPO / "deploy" / "sim.toml").read_text()
    launch = launch.replace('directory = "logs"', f'directory = "{folder / "logs"}"')
    (folder / "sim.toml").write_text(launch)
    cmd = [*wrapper, sys.executable, "-m", "shared.cli", "dive", "--sim", "--json", "--seed", "3",
           "--depth", "4", "--launch", str(folder / "sim.toml"), "--mission", str(tmp / "one.toml"),
           "--speed", speed, "--timeout", "1500", "--log-dir", str(folder / "components")]  # fmt: skip
    out = open(folder / "out.json", "w")  # noqa: SIM115 - closed by the caller via the process
    return subprocess.Popen(cmd, cwd=REPO, stdout=out, stderr=subprocess.PIPE, text=True)


def test_a_seeded_dive_is_the_same_at_any_speed_and_under_load(tmp_path):
    (tmp_path / "one.toml").write_text(PLAN)
    runs = {"3x": start(tmp_path, "3x", "3", []), "10x": start(tmp_path, "10x", "10", [])}
    if UNDER_LOAD.exists():
        runs["loaded"] = start(tmp_path, "loaded", "10", [str(UNDER_LOAD), "-n", "2", "--"])
    summaries = {}
    for name, proc in runs.items():
        _, err = proc.communicate(timeout=1600)
        assert proc.returncode == 0, f"{name}: {err[-2000:]}"
        summaries[name] = json.loads((tmp_path / name / "out.json").read_text().splitlines()[-1])
    first = summaries["3x"]
    assert first["outcome"] == "completed" and first["placed"] >= 1, first
    for name, s in summaries.items():
        assert {k: s[k] for k in SAME} == {k: first[k] for k in SAME}, (name, s, first)
        assert abs(s["dive_time_s"] - first["dive_time_s"]) <= 0.02 * first["dive_time_s"], name
    if not UNDER_LOAD.exists():
        pytest.skip(f"the under-load run needs {UNDER_LOAD} (beside the checkout, as in CI)")
