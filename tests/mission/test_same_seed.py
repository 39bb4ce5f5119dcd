"""Same seed, same dive ([sim-time] item 3): one short seeded dive, whole stack, in lockstep,
at --speed 3, at --speed 10 and beside two busy loops (../shared/tools/under-load), run side by
side: the same outcome, counts and species, the dive time within 2 %; their dive logs are on
the sim timeline (log time = sim time) with the same messages per topic."""

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

from shared.runtime.lockstep import LOCKSTEP_EPOCH_NS
from tests.mission.test_dive_cli import ONE as PLAN  # one animal near the start

REPO = Path(__file__).resolve().parents[2]
UNDER_LOAD = REPO.parent / "shared" / "tools" / "under-load"
# what watches the machine runs on its (wall) time: the launcher, the clock and the logger;
# and every process's health: its first one after start-up depends on when the process noticed
# its first step (seen: 58 vs 57 beside busy loops), so health is left out of the comparison
WALL_TIMED = ("/health", "/logger/status")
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


def late_inputs(path: Path) -> dict[str, int]:
    """Each lockstep participant's newest count of inputs that came after the tick they
    should have preceded (shared/runtime/lockstep.py): any at all breaks the order rule."""
    late: dict[str, int] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("/health"):
                health = json.loads(message.data)
                n = health["figures"].get("lockstep.late_inputs")
                if n is not None:
                    late[health["service"]] = n
    return late


def logged(folder: Path) -> tuple[Counter, int, int]:
    """Messages per topic in a dive's MCAP files, and the first and last log time; no
    participant had a late input."""
    counts: Counter = Counter()
    first, last = 1 << 63, 0
    files = sorted((folder / "logs").rglob("*.mcap"))
    assert files, f"no dive log under {folder}"
    for path in files:
        late = late_inputs(path)
        assert late and not any(late.values()), (path, late)
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None and summary.statistics is not None, path
        stats = summary.statistics
        for channel_id, n in stats.channel_message_counts.items():
            counts[summary.channels[channel_id].topic] += n
        first, last = min(first, stats.message_start_time), max(last, stats.message_end_time)
    return counts, first, last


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
    logs = {name: logged(tmp_path / name) for name in runs}
    counts, start_ns, end_ns = logs["3x"]
    # the dive's own timeline: from the sim clock's first tick, as long as the dive
    assert start_ns == LOCKSTEP_EPOCH_NS
    assert (end_ns - start_ns) / 1e9 >= first["dive_time_s"]
    for name, (c, _, _) in logs.items():
        diff = {k: (c[k], counts[k]) for k in c | counts if c[k] != counts[k]}
        assert not {k: v for k, v in diff.items() if not k.endswith(WALL_TIMED)}, (name, diff)
    if not UNDER_LOAD.exists():
        pytest.skip(f"the under-load run needs {UNDER_LOAD} (beside the checkout, as in CI)")
