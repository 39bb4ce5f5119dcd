"""deploy/: the launch files, the Zenoh configs and docs/deploy.md, checked with the project's
own loader and real Zenoh sessions; vehicle.toml switched to its twin runs as real processes
behind the secured router (TLS, user/password, ACL) and the surface sees its telemetry."""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
import zenoh

from shared.bus import Bus, ZenohSettings
from shared.cli import build_parser
from shared.config import ConfigError
from shared.runtime import launchfile
from shared.security.keys import init_keys
from shared.security.zenoh_security import access_control
from shared.topics import alive_key, topic
from tests.deploy.secured import REPO, TEMPLATES, ZENOH_DIR, open_router, render

DEPLOY = REPO / "deploy"
LAUNCH_FILES = sorted(DEPLOY.glob("**/*.toml"))


@pytest.fixture(scope="module")
def keys(tmp_path_factory):
    return init_keys(tmp_path_factory.mktemp("keys"), "rov1")


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_launch_file_and_section_validates(path):
    spec = launchfile.load(path)
    assert spec.entries, f"{path}: no components"
    for entry in spec.entries:  # each section was checked by its component's own params
        assert entry.config is not None


def test_vehicle_file_is_the_real_vehicle_with_security_and_a_twin():
    data = tomllib.loads((DEPLOY / "vehicle.toml").read_text())
    real = launchfile.parse(data, "vehicle.toml")
    assert not real.launch.simulation
    assert {e.instance for e in real.entries} == {"logger", "vehicle", "manipulator",
        "camera_top", "camera_side", "perception", "sequencer"}  # fmt: skip
    assert real.zenoh.config_file.startswith("/etc/seapick/keys/")
    by_name = {e.instance: e.config for e in real.entries}
    assert by_name["manipulator"].port.startswith("/dev/tty")
    assert by_name["camera_top"].source.startswith("/dev/video")
    twin = launchfile.parse(data, "vehicle.toml", {"simulation": True})
    sims = {e.instance: e.config for e in twin.entries if e.kind == "sim"}
    assert set(sims) >= {"sim.clock", "sim.vehicle", "sim.pneumatic", "sim.camera_top"}
    # one setting swaps the hardware for its twins: the pty, the simulated cameras
    served = {e.instance: e.config for e in twin.entries if e.kind == "services"}
    assert served["manipulator"].port == sims["sim.pneumatic"].port
    assert served["camera_top"].source == served["camera_side"].source == "sim"
    # the twin sends to the port the real vehicle service listens on
    port = by_name["vehicle"].mavlink.rsplit(":", 1)[1]
    assert sims["sim.vehicle"].mavlink == f"udpout:127.0.0.1:{port}"
    with pytest.raises(ConfigError, match="simulation"):
        launchfile.parse({**data, "launch": {**data["launch"], "simulation": "yes"}}, "x.toml")
    # the vehicle keeps a history for its restarted logger; the surface, a peer across the
    # tether, does not (it would pull every sample over the tether again)
    assert real.launch.history_s > 0
    assert launchfile.load(DEPLOY / "surface.toml").launch.history_s == 0.0


@pytest.mark.parametrize("name", sorted(TEMPLATES))
def test_zenoh_configs_are_accepted_by_zenoh(keys, tmp_path, name):
    zenoh.Config.from_file(str(ZENOH_DIR / name))  # as shipped
    cfg = zenoh.Config.from_file(str(render(keys, name, tmp_path / name)))
    usrpwd = json.loads(cfg.get_json("transport/auth/usrpwd"))
    if TEMPLATES[name]:
        identity = TEMPLATES[name]
        assert usrpwd["user"] == identity
        assert usrpwd["password"] == keys.password(identity)
        dictionary = Path(usrpwd["dictionary_file"])
        assert dictionary.read_text() == f"{identity}:{keys.password(identity)}\n"
        assert dictionary.stat().st_mode & 0o077 == 0
    retry = json.loads(cfg.get_json("connect/retry"))
    if name != "router.json5":  # a restored tether is retried within 1 s: resync within 2 s
        assert retry["period_max_ms"] <= 1000 and retry["period_init_ms"] <= 500


def test_router_acl_is_the_security_modules(keys, tmp_path):
    cfg = zenoh.Config.from_file(str(render(keys, "router.json5", tmp_path / "r.json5")))
    acl = json.loads(cfg.get_json("access_control"))
    want = json.loads(json.dumps(access_control()))
    for part in ("rules", "subjects", "policies"):
        got = [{k: v for k, v in item.items() if v is not None} for item in acl[part]]
        assert [{k: v for k, v in w.items()} for w in want[part]] == [
            {k: v for k, v in g.items() if k in w} for g, w in zip(got, want[part], strict=True)
        ]
    assert acl["enabled"] and acl["default_permission"] == "deny"
    dictionary = json.loads(cfg.get_json("transport/auth/usrpwd"))["dictionary_file"]
    assert dictionary == str(keys.passwords)


def test_render_refuses_a_missing_secret(tmp_path):
    run = subprocess.run(["sh", str(ZENOH_DIR / "render.sh"), str(ZENOH_DIR / "surface.json5"),
                          str(tmp_path / "s.json5"), "surface"],
                         env={**os.environ, "KEYS": str(tmp_path)}, capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 2 and "surface.secret missing" in run.stderr
    assert not (tmp_path / "s.json5").exists()


def test_vehicle_twin_runs_behind_the_secured_router(keys, tmp_path):
    """vehicle.toml with simulation = true, real processes; the surface reads it over TLS."""
    router, tls_endpoint, plain_endpoint = open_router(keys, tmp_path)
    tls = int(tls_endpoint.rsplit(":", 1)[1])
    vehicle_cfg = render(keys, "vehicle.json5", tmp_path / "vehicle.json5")
    surface_cfg = render(keys, "surface.json5", tmp_path / "surface.json5", port=tls)
    text = (DEPLOY / "vehicle.toml").read_text()
    text = text.replace("simulation = false", "simulation = true")  # the one setting
    # this machine's stand-ins: a free router port, the rendered config, a temporary log folder
    text = text.replace('"tcp/127.0.0.1:7447"', f'"{plain_endpoint}"')
    text = text.replace("/etc/seapick/keys/vehicle.json5", str(vehicle_cfg))
    text = text.replace("/var/lib/seapick/logs", str(tmp_path / "logs"))
    launch = tmp_path / "vehicle.toml"
    launch.write_text(text)
    proc = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "launch", str(launch), "--speed", "2",
         "--no-table", "--log-dir", str(tmp_path / "out")],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    surface = None
    try:
        settings = ZenohSettings(mode="client", listen=(), config_file=str(surface_cfg),
                                 connect=(tls_endpoint,))  # fmt: skip
        surface = Bus(zenoh.open(settings.to_config()), "rov1", "surface")
        seen = []
        surface.subscribe(topic("vehicle/telemetry"), seen.append)
        deadline = time.monotonic() + 45
        while not seen and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        logs = "".join(p.read_text()[-1500:] for p in (tmp_path / "out").glob("*.log"))
        assert seen, f"no vehicle telemetry reached the surface; launcher {proc.poll()}\n{logs}"
        assert seen[-1].stamp_ns > 0
        # liveliness crosses the ACL too (`seapick status` on the surface lists the services)
        alive = surface.session.liveliness().get(alive_key("rov1", "*"), timeout=5.0)
        assert alive_key("rov1", "vehicle") in [str(r.ok.key_expr) for r in alive if r.ok]
    finally:
        if surface is not None:
            surface.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        out = proc.communicate(timeout=30)[0].decode()
        router.close()
    assert "restarts 0" in out.split("\n  vehicle ")[1].splitlines()[0], out


def _doc_commands() -> list[str]:
    text = (REPO / "docs" / "deploy.md").read_text()
    blocks = re.findall(r"```(?:sh|bash|console)?\n(.*?)```", text, re.S)
    lines = [ln.split(" #")[0].strip() for b in blocks for ln in b.splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")]


def test_docs_commands_name_real_commands_and_files():
    commands = _doc_commands()
    seapick = 0
    for line in commands:
        words = shlex.split(line.replace("$(", "( "), comments=True)
        for w in words:  # every repository file the docs name exists
            m = re.match(r"^((?:deploy|docs|missions|services|shared)/[\w./-]+)$", w.strip("'\""))
            if m:
                assert (REPO / m.group(1)).exists(), f"docs/deploy.md names {w}: no such file"
        for i, w in enumerate(words):
            if w.endswith("seapick") and i + 1 < len(words) and not words[i + 1].startswith("-"):
                argv = [a for a in words[i + 1 :] if a not in ("|", "&&", ";")]
                argv = argv[: next((k for k, a in enumerate(argv) if a in ("|", "&&")), None)]
                try:
                    build_parser(argv[0]).parse_args(argv)
                except SystemExit as exc:
                    pytest.fail(f"docs/deploy.md: `{line}` is not a seapick command ({exc})")
                seapick += 1
    assert seapick >= 5, "docs/deploy.md shows fewer seapick commands than expected"
    units = sorted((DEPLOY / "systemd").glob("*.service"))
    assert units
    for unit in units:  # each unit's program names real launch files / configs in the repo
        for ref in re.findall(r"(deploy/[\w./-]+)", unit.read_text()):
            assert (REPO / ref).exists(), f"{unit.name} names {ref}: no such file"
