"""`seapick arm demo`: the paper's lab experiments, end to end (real processes, pty, bus)."""

import json
import subprocess
import sys

import pytest

from tests.manipulator.conftest import REPO


def demo(*args: str, timeout: float = 150.0) -> dict:
    proc = subprocess.run(
        [sys.executable, "-m", "services.manipulator.demo", *args, "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(proc.stdout)


def is_png(path) -> bool:
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_fig8_line_tracks_within_the_papers_error(tmp_path):
    out = demo("fig8-line", "--plot", str(tmp_path / "line.png"))
    assert out["experiment"] == "fig8-line" and out["source"] == "sim/arm/truth"
    assert out["points"] > 200  # truth at 50 Hz over the 8 s line
    assert out["paper_max_error_mm"] == 6.6 and out["max_error_mm"] < 6.6
    assert 0.2 < out["mean_error_mm"] < 3.0
    assert out["duration_s"] == pytest.approx(out["planned_duration_s"], abs=0.5)
    assert is_png(out["plot"])


def test_fig8_arc_at_depth(tmp_path):
    out = demo("fig8-arc", "--depth", "20", "--plot", str(tmp_path / "arc.png"))
    assert out["depth_m"] == 20.0 and 20.15 + 0.18 < out["arm_depth_m"] < 20.15 + 0.40  # the tip
    assert out["speed_mm_s"] == 45.0 and out["path_length_mm"] > 200
    assert 0.5 < out["mean_error_mm"] < 5.0 and out["max_error_mm"] < 13.4
    assert is_png(out["plot"])


def test_fig6_location_error_sweep(tmp_path):
    out = demo("fig6", "--directions", "3", "--plot", str(tmp_path / "fig6.png"))
    by_d = out["by_distance"]
    assert [b["d_mm"] for b in by_d] == list(range(0, 101, 10))
    assert out["points"] == 1 + 3 * 10
    assert by_d[-1]["mean_error_mm"] > by_d[0]["mean_error_mm"]  # grows away from the axis
    assert 0.5 < out["mean_error_mm"] < 13.4 and out["max_error_mm"] < 13.4
    assert is_png(out["plot"])


def test_refusal_is_reported_as_an_error():
    proc = subprocess.run([sys.executable, "-m", "services.manipulator.demo", "fig8-line",
                           "--depth", "49", "--json"], cwd=REPO, capture_output=True, text=True,
                          timeout=150)  # fmt: skip
    assert proc.returncode == 1
    assert "channel maximum" in json.loads(proc.stdout)["error"]
