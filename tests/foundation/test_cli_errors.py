"""Bad input on the command line: one line on stderr, a non-zero status, never a traceback, a
hang or a runaway (issue 19). Every case runs the real ``seapick`` under a 2 GB address-space
limit."""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from shared import cliargs

REPO = Path(__file__).resolve().parents[2]
SEAPICK = [sys.executable, "-m", "shared.cli"]
MEAS = "shared/kinematics/data/default_measurements.csv"


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2_000_000 * 1024,) * 2)


def seapick(*argv: str, code: str | None = None) -> subprocess.CompletedProcess:
    cmd = [*SEAPICK, *argv] if code is None else [sys.executable, "-c", code, *argv]
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=60, cwd=REPO, preexec_fn=_limit
    )


# (argv, exit status): 2 a usage error, 1 a refused operation
CASES = [
    ("arm trajectory line --speed 0", 2),
    ("arm trajectory line --spacing 0", 2),
    ("arm trajectory line --spacing 1e-9", 2),
    ("arm trajectory line --csv /proc/nonexistent/x.csv", 2),
    ("arm trajectory line --plot /proc/nonexistent/x.png", 2),
    ("arm ik 1e308 0 -0.28", 2),
    ("arm demo fig6 --z nan", 2),
    ("arm ik 0 0 -0.28 --depth -1", 2),
    ("arm fk 1e308 0.1 0.1 0.1", 2),
    ("arm trajectory line --start 0 0 1e308", 2),
    ("arm trajectory arc --center nan 0", 2),
    ("arm trajectory line --mm --speed 1e-300", 2),
    (f"arm calibrate {MEAS} -o /tmp/seapick-never.toml --knots 100000000", 2),
    ("arm workspace --plot /proc/nonexistent/x.png", 2),
    ("arm ik 0.1 0.05 -0.28 --depth 46", 1),
    ("status --window 1e9", 2),
    ("sim vehicle --speed nan", 2),
    ("sim render top --width 1e9", 2),
    ("camera list --timeout -1", 2),
    ("launch deploy/sim.toml --check --speed 0", 2),
    ("log export x.mcap --csv /proc/nonexistent/dir", 2),
    ("dive --sim --log-dir /proc/nonexistent/dir", 2),
    ("mission check missions/collect.py --max-depth 500", 2),
    ("replay x.mcap --rate inf", 2),
]


@pytest.mark.parametrize(("argv", "status"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_a_status(argv: str, status: int) -> None:
    proc = seapick(*argv.split())
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == status, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("seapick "), lines[0]
    assert "array(" not in lines[0]


def test_messages_name_the_limit() -> None:
    err = seapick("arm", "ik", "1e308", "0", "-0.28").stderr
    assert "x = 1e+308 m is far outside the workspace (reach x, y" in err
    err = seapick("arm", "trajectory", "line", "--spacing", "1e-9").stderr
    assert "--spacing must be within 0.0001..0.05 m, got 1e-09" in err
    err = seapick("arm", "trajectory", "line", "--csv", "/proc/nonexistent/x.csv").stderr
    assert "folder /proc/nonexistent does not exist" in err
    err = seapick("arm", "demo", "fig6", "--z", "nan").stderr
    assert "argument --z: expected a finite number, got 'nan'" in err


def test_an_unexpected_error_is_one_line_unless_debug() -> None:
    code = (
        "import sys, shared.cli as c; "
        "c.COMMANDS['boom'] = ('tests.foundation.cli_boom', 'fails'); sys.exit(c.main())"
    )
    proc = seapick("boom", code=code)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == (
        "seapick boom: unexpected error: RuntimeError: boom: an internal bug "
        "(seapick --debug ... shows the traceback)"
    )
    proc = seapick("--debug", "boom", code=code)
    assert proc.returncode == 1 and "Traceback (most recent call last)" in proc.stderr


def test_parse_only_runs_nothing() -> None:
    env_code = (
        "import os, sys; os.environ['SEAPICK_CLI_PARSE_ONLY'] = '1'; import shared.cli as c; "
        "sys.exit(c.main())"
    )
    proc = seapick("dive", "--sim", "--speed", "5", code=env_code)
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""
    proc = seapick("dive", "--sim", "--speed", "0", code=env_code)
    assert proc.returncode == 2 and "argument --speed: must be within 0.01..1000 x" in proc.stderr
    proc = seapick("sim", "vehicle", "--speed", "nan", code=env_code)  # parsed in its func
    assert proc.returncode == 2 and "argument --speed: expected a finite number" in proc.stderr


def test_keys_init_checks_out_before_making_anything(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("")
    for out, reason in (
        ("/proc/nonexistent/keys", "cannot write into /proc/nonexistent/keys: folder /proc is "
                                   "not writable"),
        (str(afile), f"{afile} is a file, not a folder"),
        (str(afile / "keys"), f"{afile} is a file, not a folder"),
        ("", "expected a folder name, got ''"),
    ):  # fmt: skip
        proc = seapick("keys", "init", "--out", out)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert lines[0].startswith("seapick keys init: argument --out: "), lines[0]
        assert reason in lines[0] and "Traceback" not in proc.stderr
    out = tmp_path / "keys"
    assert seapick("keys", "init", "--out", str(out)).returncode == 0
    proc = seapick("keys", "init", "--out", str(out))  # a refused operation: status 1
    assert proc.returncode == 1 and proc.stderr.strip() == (
        f"seapick keys init: {out}: keys exist already (use --force to replace them)"
    )


# --- the validators, in-process -------------------------------------------------------------
def test_validators(tmp_path: Path) -> None:
    parser = cliargs.ArgumentParser(prog="t")
    parser.add_argument("--v", type=cliargs.finite_in(0.0, 50.0, "m"))
    parser.add_argument("--p", type=cliargs.positive_float("m/s"))
    parser.add_argument("--n", type=cliargs.int_in(1, 36))
    parser.add_argument("--o", type=cliargs.writable_path(".csv"))
    parser.add_argument("--d", type=cliargs.writable_dir)
    parser.add_argument("--z", type=cliargs.finite())
    ok = parser.parse_args(
        ["--v", "50", "--p", "1e-9", "--n", "36", "--o", str(tmp_path / "a.csv"),
         "--d", str(tmp_path / "new" / "deeper"), "--z", "-1e-3"]
    )  # fmt: skip
    assert (ok.v, ok.p, ok.n, ok.z, ok.cli_prog) == (50.0, 1e-9, 36, -1e-3, "t")
    assert ok.o == str(tmp_path / "a.csv") and not (tmp_path / "new").exists()
    (tmp_path / "a.csv").write_text("")
    for argv, reason in (
        (["--v", "50.5"], "must be within 0..50 m, got 50.5"),
        (["--v", "-inf"], "expected a finite number, got '-inf'"),
        (["--p", "0"], "must be > 0 m/s, got 0"),
        (["--n", "1.5"], "expected an integer, got '1.5'"),
        (["--o", str(tmp_path / "a.txt")], "must end in .csv"),
        (["--o", str(tmp_path / "no" / "a.csv")], "does not exist"),
        (["--d", str(tmp_path / "a.csv" / "x")], "a.csv is a file, not a folder"),
    ):
        with pytest.raises(argparse.ArgumentTypeError, match=reason):
            parser._option_string_actions[argv[0]].type(argv[1])


def test_from_param_uses_the_declared_bounds() -> None:
    from shared.config import param

    p = cliargs.from_param(param("gain", float, 0.5, min=0.1, max=1.0))
    assert p("1") == 1.0
    with pytest.raises(argparse.ArgumentTypeError, match=r"within 0\.1\.\.1, got 1\.5"):
        p("1.5")
    baud = cliargs.from_param(param("baud", int, 9600, choices=(9600, 115200)))
    with pytest.raises(argparse.ArgumentTypeError, match="one of 9600, 115200"):
        baud("7")
