"""ArduSub SITL (the real firmware) for the tests: one instance per user, stopped by its PID.

``ARDUSUB_SITL`` names the launcher (``../shared/ardusub/run``; .ci/run sets it when it exists).
Each ``Sitl`` takes its own INSTANCE N (MAVLink on tcp 127.0.0.1:5760+10N): a free one, held by
a lock file for its life, so tests (and other people's SITLs) run side by side; its files live
in the test's own temporary folder.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import signal
import socket
import subprocess
import tempfile
from pathlib import Path

ENV = "ARDUSUB_SITL"
INSTANCES = range(1, 90)  # 5770 .. 6650; 0 (5760) is left to people's own runs, 90..99
# to the JSON-backend tests (tests/sim_vehicle/test_json_sitl.py)


def launcher() -> Path | None:
    """The launcher ARDUSUB_SITL names, or None when unset."""
    value = os.environ.get(ENV, "").strip()
    return Path(value).resolve() if value else None


def skip_reason() -> str | None:
    """Why the SITL tests cannot run here (None: they can)."""
    path = launcher()
    if path is None:
        return (
            f"{ENV} is not set (point it at an ArduSub SITL launcher, e.g. ../shared/ardusub/run)"
        )
    if not os.access(path, os.X_OK):
        return f"{ENV} = {path} is not an executable file"
    return None


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


class Sitl:
    """One ArduSub SITL process: ``endpoint`` for the vehicle service, ``close()`` kills it."""

    def __init__(self, folder: Path, speedup: int = 1, params: dict[str, float] | None = None):
        path = launcher()
        if path is None:
            raise RuntimeError(skip_reason())
        self.instance, self._lock = self._claim()
        self.port = 5760 + 10 * self.instance
        self.endpoint = f"tcp:127.0.0.1:{self.port}"
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        args = [f"--param={k}={v:g}" for k, v in (params or {}).items()]
        env = dict(
            os.environ, INSTANCE=str(self.instance), SPEEDUP=str(speedup), TMPDIR=str(folder)
        )
        env.pop("MODEL", None)
        self.output = folder / "sitl.out"
        with self.output.open("wb") as out:
            self.proc = subprocess.Popen(
                [str(path), *args], env=env, stdout=out, stderr=subprocess.STDOUT
            )
        self.pid = self.proc.pid  # the launcher execs the binary: this is SITL's PID

    @staticmethod
    def _claim() -> tuple[int, object]:
        lock_dir = Path(tempfile.gettempdir()) / "seapick-sitl-locks"
        lock_dir.mkdir(exist_ok=True)
        order = list(INSTANCES)
        random.shuffle(order)
        for n in order:
            if not all(_port_free(5760 + 10 * n + k) for k in (0, 2, 3)):
                continue
            f = (lock_dir / f"{n}.lock").open("w")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            return n, f
        raise RuntimeError("no free ArduSub SITL instance (ports 5770..6650 all busy)")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, n: int = 20) -> str:
        with contextlib.suppress(OSError):
            return "\n".join(self.output.read_text(errors="replace").splitlines()[-n:])
        return ""

    def close(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            self.proc.wait(10)
        with contextlib.suppress(Exception):
            self._lock.close()  # type: ignore[attr-defined]
