"""`seapick launch` and `seapick status` as a user runs them: real processes, real Zenoh."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from shared.runtime.launchfile import free_port
from tests.foundation.stack import REPO, wait_for

SEAPICK = [sys.executable, "-m", "shared.cli"]


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO)
    e.pop("SEAPICK_ZENOH_CONNECT", None)
    return e


def write(tmp_path, text: str) -> str:
    p = tmp_path / "launch.toml"
    p.write_text(text)
    return str(p)


def status(endpoint: str) -> dict:
    out = subprocess.run(
        [*SEAPICK, "status", "--connect", endpoint, "--json", "--window", "1"],
        capture_output=True,
        text=True,
        env=env(),
        timeout=30,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_kill_9_is_restarted_within_2_s_and_status_shows_it(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    path = write(
        tmp_path,
        f"""
[launch]
vehicle = "rovk"
simulation = false
[zenoh]
listen = ["{endpoint}"]
[services.pinger]
module = "tests.components.pinger"
timer_hz = 5
[services.listener]
module = "tests.components.listener"
""",
    )
    launcher = subprocess.Popen(
        [*SEAPICK, "launch", path, "--no-table"],
        env=env(),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:

        def pinger_pid():
            s = status(endpoint)["services"]
            pid = s.get("rovk/launcher", {}).get("counters", {}).get("pid.pinger")
            return pid if pid and s.get("rovk/pinger", {}).get("alive") else None

        pid = wait_for(pinger_pid, 30, interval=0.2, what="pinger live")
        os.kill(pid, signal.SIGKILL)
        killed = time.monotonic()

        def new_pid():
            s = status(endpoint)["services"]["rovk/launcher"]["counters"]
            p = s.get("pid.pinger")
            return p if p and p != pid else None

        # status itself takes ~1 s a call, so poll the process table for the restart time.
        def restarted():
            out = subprocess.run(
                ["pgrep", "-f", "tests.components.pinger"], capture_output=True, text=True
            )
            pids = [int(x) for x in out.stdout.split()]
            return [p for p in pids if p != pid]

        wait_for(restarted, 5, interval=0.05, what="a new pinger process")
        assert time.monotonic() - killed <= 2.0
        wait_for(new_pid, 15, interval=0.2, what="launcher reporting the new pid")
        report = status(endpoint)
        assert report["services"]["rovk/launcher"]["counters"]["restarts.pinger"] == 1
        assert report["services"]["rovk/launcher"]["counters"]["restarts.listener"] == 0
        assert any(k.endswith("/pinger/ticks") for k in report["topics"])
    finally:
        launcher.send_signal(signal.SIGINT)
        out, _ = launcher.communicate(timeout=15)
    assert launcher.returncode == 0
    assert "pinger" in out and "restarts 1" in out


@pytest.mark.parametrize(
    "body, where, reason",
    [
        ("[services.flux]\n", "services.flux", "unknown component"),
        (
            '[services.pinger]\nmodule = "tests.components.pinger"\ntimer_hz = "fast"\n',
            "timer_hz",
            "expected a number",
        ),
        (
            '[services.pinger]\nmodule = "tests.components.pinger"\ntimer_hzz = 3\n',
            "timer_hzz",
            "unknown key",
        ),
        ("[launch]\nspeed = 0\n", "speed", "below the minimum"),
        ("[lunch]\n", "lunch", "unknown table"),
        ("[launch\n", "-", "not valid TOML"),
    ],
)
def test_launch_file_errors_name_file_key_and_reason(tmp_path, body, where, reason):
    path = write(tmp_path, body)
    out = subprocess.run(
        [*SEAPICK, "launch", path], capture_output=True, text=True, env=env(), timeout=30
    )
    assert out.returncode == 2
    assert path in out.stderr and where in out.stderr and reason in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_help_and_version():
    for args in (["--help"], ["launch", "--help"], ["status", "--help"], ["run", "--help"]):
        out = subprocess.run(
            [*SEAPICK, *args], capture_output=True, text=True, env=env(), timeout=30
        )
        assert out.returncode == 0 and "usage:" in out.stdout
    out = subprocess.run(
        [*SEAPICK, "--version"], capture_output=True, text=True, env=env(), timeout=30
    )
    assert out.returncode == 0 and out.stdout.startswith("seapick ")


def test_a_value_checked_by_its_component_is_refused_before_start(tmp_path):
    path = write(tmp_path, "[sim.vehicle]\nardusub = {FS_GCS_ENABLEX = 3}\n")
    out = subprocess.run(
        [*SEAPICK, "launch", path], capture_output=True, text=True, env=env(), timeout=30
    )
    assert out.returncode == 2
    assert "ardusub" in out.stderr and "FS_GCS_ENABLEX" in out.stderr, out.stderr


def test_plain_sim_keys_are_shared_by_every_sim_section_that_takes_them(tmp_path):
    from shared.runtime import launchfile

    path = write(
        tmp_path,
        """
[sim]
rate_hz = 20.0
[sim.clock]
[sim.other_clock]
component = "clock"
rate_hz = 30.0
""",
    )
    spec = launchfile.load(path)
    rates = {e.instance: e.config.rate_hz for e in spec.entries}
    assert rates == {"sim.clock": 20.0, "sim.other_clock": 30.0}
    bad = write(tmp_path, "[sim]\nrate_hzz = 1.0\n[sim.clock]\n")
    out = subprocess.run(
        [*SEAPICK, "launch", bad, "--check"], capture_output=True, text=True, env=env(), timeout=30
    )
    assert (
        out.returncode == 2
        and "sim.rate_hzz" in out.stderr
        and "no [sim.*] component" in out.stderr
    )


def test_a_services_sim_table_replaces_its_keys_only_with_the_simulator(tmp_path):
    """One launch graph: [services.<name>.sim] keys apply when simulation = true, and are
    checked either way (a bad twin key fails a real launch's check too)."""
    from shared.config import ConfigError
    from shared.runtime import launchfile

    text = """
[launch]
simulation = {sim}
[services.pinger]
module = "tests.components.pinger"
timer_hz = 5.0
sim = {{ timer_hz = 50.0 }}
"""
    for sim, rate in (("true", 50.0), ("false", 5.0)):
        spec = launchfile.load(write(tmp_path, text.format(sim=sim)))
        assert spec.entries[0].config.timer_hz == rate
    bad = text.format(sim="false").replace("timer_hz = 50.0", "timer_hz = -1.0")
    with pytest.raises(ConfigError, match=r"services.pinger.sim"):
        launchfile.load(write(tmp_path, bad))
