"""`seapick arm ...` through the installed entry point (subprocess), JSON output parsed."""

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shared.kinematics import forward, inverse
from shared.kinematics.calibration import DEFAULT_MEASUREMENTS_FILE, data_path, load_calibration

SEAPICK = [sys.executable, "-m", "shared.cli"]


def run(*args, ok=True):
    proc = subprocess.run(
        [*SEAPICK, "arm", *map(str, args)], capture_output=True, text=True, timeout=120
    )
    if ok:
        assert proc.returncode == 0, proc.stderr
    return proc


def run_json(*args, ok=True):
    proc = run(*args, "--json", ok=ok)
    return proc.returncode, json.loads(proc.stdout)


def test_ik_json_mm_and_depth(geometry):
    rc, out = run_json("ik", -110, -64, -270, "--mm", "--depth", 10)
    target = np.array([-0.110, -0.064, -0.270])
    np.testing.assert_allclose(out["target_m"], target)
    np.testing.assert_allclose(out["lengths_m"], inverse(target, geometry), atol=1e-12)
    assert math.degrees(out["phi_rad"]) == pytest.approx(210.19, abs=0.01)
    assert out["radius_m"] * out["theta_rad"] == pytest.approx(out["centre_length_m"])
    head = 1025 * 9.80665 * 10
    assert out["water_head_pa"] == pytest.approx(head)
    np.testing.assert_allclose(
        np.array(out["channel_pressures_pa"]) - out["differential_pressures_pa"], head
    )
    assert out["initial_chamber"] == 2 and out["differential_pressures_pa"][1] == 0.0


def test_ik_on_the_axis_has_no_phi_and_infinite_radius():
    rc, out = run_json("ik", 0, 0, -0.3)
    assert out["theta_rad"] == 0.0 and out["phi_rad"] is None and out["radius_m"] is None
    assert out["lengths_m"] == pytest.approx([0.1, 0.1, 0.1, 0.1], abs=1e-15)


def test_ik_text_output():
    proc = run("ik", 0.1, 0.05, -0.28, "--depth", 10)
    assert "theta" in proc.stdout and "channel p_d" in proc.stdout and "kPa" in proc.stdout


def test_ik_unreachable_and_deep_water_fail_clearly():
    rc, out = run_json("ik", 0.3, 0, -0.2, ok=False)
    assert rc == 1 and out["kind"] == "unreachable" and out["limit"] == "bending angle"
    assert len(out["nearest_m"]) == 3 and out["distance_m"] > 0.1
    proc = run("ik", 0, 0, -0.2, ok=False)
    assert (
        proc.returncode == 1
        and "elongation range" in proc.stderr
        and "nearest reachable" in proc.stderr
    )
    rc, out = run_json("ik", 0.1, 0.05, -0.28, "--depth", 46, ok=False)
    assert rc == 1 and out["kind"] == "pressure_limit" and out["limit"] == "channel maximum"
    assert out["max_depth_m"] < 46


def test_fk_json(geometry):
    rc, out = run_json("fk", 100, 130, 130, 100, "--mm")
    np.testing.assert_allclose(out["tip_m"], forward([0.1, 0.13, 0.13, 0.1], geometry))
    assert math.degrees(out["phi_rad"]) == pytest.approx(90.0) and out["violations"] == []
    rc, out = run_json("fk", 0.1, 0.2, 0.1, 0.2)
    assert out["violations"]


def test_workspace_json_and_plot(tmp_path):
    png = tmp_path / "ws.png"
    rc, out = run_json("workspace", "--plot", png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out["paper_fig7"] == {"diameter_m": 0.4, "height_m": 0.1}
    assert 0.34 < out["size"]["diameter_m"] < 0.44
    assert out["paths"]["Fig. 8 line"]["reachable"] and out["paths"]["Fig. 8 arc"]["reachable"]
    assert "paper Fig. 7" in run("workspace").stdout


def test_trajectory_line_and_arc(tmp_path):
    png, csv = tmp_path / "line.png", tmp_path / "line.csv"
    rc, out = run_json("trajectory", "line", "--plot", png, "--csv", csv)
    assert png.stat().st_size > 1000
    assert out["points"] == 513 and out["max_spacing_m"] <= 0.5e-3
    assert out["duration_s"] == pytest.approx(out["path_length_m"] / 0.032)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape == (513, 12)
    rc, out = run_json("trajectory", "arc", "--depth", 10)
    assert out["points"] == 417 and out["duration_s"] == pytest.approx(4.617, abs=1e-3)
    assert min(out["pressures_min_pa"]) >= 1025 * 9.80665 * 10 - 1e-6
    rc, out = run_json(
        "trajectory",
        "line",
        "--mm",
        "--start",
        -50,
        0,
        -280,
        "--end",
        250,
        0,
        -280,
        "--speed",
        30,
        ok=False,
    )
    assert rc == 1 and out["kind"] == "unreachable" and "trajectory refused: point" in out["error"]


def test_calibrate(tmp_path):
    out_toml = tmp_path / "cal.toml"
    proc = run("calibrate", data_path(DEFAULT_MEASUREMENTS_FILE), "-o", out_toml)
    assert "residual rms" in proc.stdout and "covers the default arm" in proc.stdout
    assert out_toml.with_suffix(".png").stat().st_size > 1000
    cal = load_calibration(out_toml)
    assert cal.bending.rest_length_m == pytest.approx(0.1)
    rc, out = run_json(
        "calibrate", data_path(DEFAULT_MEASUREMENTS_FILE), "-o", out_toml, "--no-plot"
    )
    assert out["chambers"]["bending"]["residual_rms_m"] < 0.3e-3 and out["plot"] is None
    # the written calibration drives ik
    rc, out = run_json("ik", 0, 0, -0.3, "--calibration", out_toml)
    assert out["lengths_m"] == pytest.approx([0.1, 0.1, 0.1, 0.1], abs=1e-15)


def test_calibrate_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("chamber,pressure_kpa,length_m\nbending,0,100\n")
    proc = run("calibrate", bad, "-o", tmp_path / "x.toml", ok=False)
    assert proc.returncode == 1 and "implausible" in proc.stderr and "unit" in proc.stderr
    proc = run("calibrate", tmp_path / "missing.csv", "-o", tmp_path / "x.toml", ok=False)
    assert proc.returncode == 1 and "cannot read" in proc.stderr
    assert not (tmp_path / "x.toml").exists()


def test_help_and_demo_extension_point():
    proc = subprocess.run([*SEAPICK, "arm"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "calibrate" in proc.stdout
    from shared.kinematics import cli

    parser = argparse.ArgumentParser()
    sub = cli.add_subcommands(parser)
    demo = sub.add_parser("demo")
    demo.set_defaults(func=lambda args: 7)
    args = parser.parse_args(["demo"])
    assert args.func(args) == 7
    args = parser.parse_args(["fk", "0.1", "0.1", "0.1", "0.1", "--json"])
    assert callable(args.func)


def test_entry_point_script_exists():
    exe = Path(sys.executable).with_name("seapick")
    proc = subprocess.run(
        [str(exe), "arm", "fk", "0.1", "0.1", "0.1", "0.1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0 and "tip" in proc.stdout
