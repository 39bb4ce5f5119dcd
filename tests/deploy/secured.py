"""The deployed Zenoh configs rendered for a test: deploy/zenoh/render.sh (the real script) on
keys made by `seapick keys init`, with free ports in place of the router's 7447."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import zenoh

from shared.runtime.launchfile import free_port
from shared.security.keys import KeySet

REPO = Path(__file__).resolve().parents[2]
ZENOH_DIR = REPO / "deploy" / "zenoh"
# template -> the identity whose password it takes (None: no password)
TEMPLATES = {"router.json5": None, "vehicle.json5": "vehicle", "surface.json5": "surface",
             "blueos.json5": None}  # fmt: skip


def keys_init(out: Path, vehicle: str = "rov1") -> KeySet:
    """`seapick keys init --out OUT` as a user runs it."""
    run = subprocess.run([sys.executable, "-m", "shared.cli", "keys", "init", "--out", str(out),
                          "--vehicle", vehicle], cwd=REPO, capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 0, run.stderr
    return KeySet(out)


def render(keys: KeySet, name: str, out: Path, port: int | None = None) -> Path:
    """deploy/zenoh/render.sh on a template; ``port`` in place of the router's :7447."""
    env = {**os.environ, "KEYS": str(keys.directory), "TETHER": "127.0.0.1"}
    args = ["sh", str(ZENOH_DIR / "render.sh"), str(ZENOH_DIR / name), str(out)]
    subprocess.run(args + ([TEMPLATES[name]] if TEMPLATES[name] else []), env=env, check=True,
                   capture_output=True)  # fmt: skip
    if port is not None:
        out.write_text(out.read_text().replace(":7447", f":{port}"))
    assert out.stat().st_mode & 0o077 == 0, f"{out} is readable by others"
    return out


def open_router(keys: KeySet, tmp: Path) -> tuple[zenoh.Session, str, str]:
    """The rendered deploy/zenoh/router.json5 run by a Zenoh router session on free ports:
    (session, TLS endpoint for the surface, loopback TCP endpoint for the vehicle)."""
    tls, plain = free_port(), free_port()
    cfg = render(keys, "router.json5", tmp / "router.json5")
    cfg.write_text(cfg.read_text().replace("tls/127.0.0.1:7447", f"tls/127.0.0.1:{tls}")
                   .replace("tcp/127.0.0.1:7447", f"tcp/127.0.0.1:{plain}"))  # fmt: skip
    session = zenoh.open(zenoh.Config.from_file(str(cfg)))
    return session, f"tls/127.0.0.1:{tls}", f"tcp/127.0.0.1:{plain}"
