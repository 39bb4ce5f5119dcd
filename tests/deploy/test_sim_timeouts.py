"""deploy/sim.toml runs the real vehicle's timeouts: the lockstep clock holds time for a slow
process, so no sim-time timeout needs relaxing (issue [sim-time] item 2)."""

import re
from pathlib import Path

from shared.runtime import launchfile

REPO = Path(__file__).resolve().parents[2]
TIMING = re.compile(r"(timeout|max_age|watchdog|_age_s$)")


def timing_keys(path: Path) -> dict[tuple[str, str], object]:
    """Every timeout / max-age key of every component, as it runs (defaults filled in),
    and the twin's ArduSub failsafe parameters."""
    spec = launchfile.load(path, {"simulation": True})  # the vehicle file's twins too
    out: dict[tuple[str, str], object] = {}
    for entry in spec.entries:
        for key, value in dict(entry.config).items():
            if TIMING.search(key):
                out[(entry.instance, key)] = value
            elif key == "ardusub":
                for name, v in dict(value).items():
                    if name.startswith("FS_"):
                        out[(entry.instance, f"ardusub.{name}")] = v
    return out


def test_sim_and_vehicle_launch_files_agree_on_every_shared_timeout():
    sim = timing_keys(REPO / "deploy" / "sim.toml")
    vehicle = timing_keys(REPO / "deploy" / "vehicle.toml")
    shared = sorted(sim.keys() & vehicle.keys())
    assert len(shared) >= 15, shared  # the vehicle's, the arm's, the twins' and the failsafe
    assert ("vehicle", "link_timeout_s") in shared
    assert ("sim.vehicle", "ardusub.FS_GCS_TIMEOUT") in shared
    differ = {k: (sim[k], vehicle[k]) for k in shared if sim[k] != vehicle[k]}
    assert not differ, f"sim.toml relaxes the vehicle's timeouts (sim, vehicle): {differ}"


def test_the_simulation_runs_in_lockstep():
    spec = launchfile.load(REPO / "deploy" / "sim.toml")
    assert spec.lockstep and spec.common().zenoh.mode == "client"
    phases = dict(spec.lockstep_participants())
    assert phases["sim.vehicle"] == "sim" and phases["vehicle"] == "service"
    assert "sim.clock" not in phases  # the clock is not one of those it waits for
