"""The launcher: one OS process per component, restarted with backoff, stopped in reverse.

It also runs the Zenoh router the components join (unless told to join another network) and
publishes its own health, whose counters hold each child's restart count
(``restarts.<instance>``), so ``seapick status`` shows them from any machine.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

import zenoh

from shared.bus import Bus, ZenohSettings
from shared.runtime.health import Health
from shared.runtime.history import HistoryServer
from shared.runtime.launchfile import Entry, LaunchSpec
from shared.runtime.lockstep import (
    ENV_EPOCH,
    ENV_PARTICIPANTS,
    LOCKSTEP_EPOCH_NS,
    format_participants,
)
from shared.topics import HEALTH

log = logging.getLogger("seapick.launch")

FIRST_BACKOFF_S = 0.5
MAX_BACKOFF_S = 10.0
STABLE_S = 30.0  # up this long: the next crash restarts quickly again
STOP_TIMEOUT_S = 3.0
MIB = 1 << 20


@dataclass
class Child:
    entry: Entry
    proc: subprocess.Popen | None = None
    restarts: int = 0
    started_at: float = 0.0
    backoff_s: float = FIRST_BACKOFF_S
    restart_at: float | None = None
    last_exit: int | None = None
    state: str = "starting"
    log_path: str = ""
    _log_file: object = field(default=None, repr=False)

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc and self.proc.poll() is None else None

    def uptime(self) -> float:
        return time.monotonic() - self.started_at if self.pid else 0.0


class Launcher:
    def __init__(self, spec: LaunchSpec, log_dir: str | None = None) -> None:
        self.spec = spec
        self.common = spec.common()
        self.children = [Child(e) for e in spec.entries]
        self.log_dir = log_dir
        self.session: zenoh.Session | None = None
        self.bus: Bus | None = None
        self.history: HistoryServer | None = None
        self.health = Health("launcher")
        self._stopping = False
        # lockstep: every run of a dive starts at the same sim time (the world's currents and
        # gusts follow it, and so does float rounding), so a seed gives the same dive any day
        self.epoch_ns = LOCKSTEP_EPOCH_NS if spec.lockstep else time.time_ns()

    # -- network ------------------------------------------------------------------------
    def open_network(self) -> None:
        z = self.spec.zenoh
        settings = ZenohSettings(
            mode=z.mode,
            listen=tuple(z.listen),
            connect=tuple(z.connect),
            config_file=z.config_file or None,
        )
        self.session = zenoh.open(settings.to_config())
        self.bus = Bus(self.session, self.common.vehicle, "launcher")
        self.bus.declare_alive()
        launch = self.spec.launch
        recorders = [e for e in self.spec.entries if e.component.history_exclude_param]
        if launch.history_s > 0 and recorders:  # it outlives them: it keeps what they miss
            # what every recorder leaves out is not kept either (a sim's clock acks, truths)
            left_out = set.intersection(
                *(set(e.config[e.component.history_exclude_param]) for e in recorders)
            )
            self.history = HistoryServer(
                self.session,
                self.common.vehicle,
                launch.history_s,
                int(launch.history_mib * MIB),
                sorted(left_out),
                lockstep_epoch_ns=self.epoch_ns if self.spec.lockstep else 0,
            )

    # -- processes ----------------------------------------------------------------------
    def _spawn(self, child: Child) -> None:
        e = child.entry
        spec = {
            "module": e.module,
            "instance": e.instance,
            "config": dict(e.config),
            "common": self.common.to_json(),
        }
        env = dict(os.environ)
        env.update(self.common.zenoh.env())
        env["SEAPICK_SIM_SPEED"] = repr(self.common.speed)
        env[ENV_EPOCH] = str(self.epoch_ns)
        env[ENV_PARTICIPANTS] = format_participants(self.spec.lockstep_participants())
        out = None
        if self.log_dir:
            os.makedirs(self.log_dir, exist_ok=True)
            child.log_path = os.path.join(self.log_dir, f"{e.instance}.log")
            out = open(child.log_path, "ab")  # noqa: SIM115 - kept open for the child's life
            child._log_file = out
        child.proc = subprocess.Popen(
            [sys.executable, "-m", "shared.runtime.child", json.dumps(spec)],
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT if out else None,
            start_new_session=True,
        )  # Ctrl-C reaches the launcher only; it stops them in order
        child.started_at = time.monotonic()
        child.restart_at = None
        child.state = "running"

    def start(self) -> None:
        for child in self.children:
            self._spawn(child)

    def poll(self) -> None:
        """Notice exits and restart with backoff; call often (every 0.1 s)."""
        now = time.monotonic()
        for child in self.children:
            proc = child.proc
            if proc is not None and proc.poll() is not None and child.restart_at is None:
                child.last_exit = proc.returncode
                up = now - child.started_at
                if up > STABLE_S:
                    child.backoff_s = FIRST_BACKOFF_S
                if self._stopping or not self.spec.launch.restart:
                    child.state = (
                        "exited" if proc.returncode == 0 else f"failed ({proc.returncode})"
                    )
                    continue
                child.restart_at = now + child.backoff_s
                child.state = f"restarting (exit {proc.returncode})"
                log.warning(
                    "%s exited with %s after %.1f s; restart in %.1f s",
                    child.entry.instance,
                    proc.returncode,
                    up,
                    child.backoff_s,
                )
                child.backoff_s = min(child.backoff_s * 2, MAX_BACKOFF_S)
            if child.restart_at is not None and now >= child.restart_at and not self._stopping:
                child.restarts += 1
                self._spawn(child)
        self.publish_health()

    def publish_health(self) -> None:
        if self.bus is None:
            return
        self.health.state = "stopping" if self._stopping else "ok"
        self.health.counters.clear()
        for c in self.children:
            self.health.counters[f"restarts.{c.entry.instance}"] = c.restarts
            self.health.counters[f"pid.{c.entry.instance}"] = c.pid or 0
        if self.history is not None:
            h = self.history
            self.health.counters["history.served"] = h.served
            self.health.counters["history.refused"] = h.refused
            self.health.counters["history.busy"] = h.busy
            self.health.counters["history.cut"] = h.cut
            self.health.figures["history.samples"] = float(len(self.history.recent))
            self.health.figures["history.mib"] = round(self.history.recent.bytes / MIB, 2)
        try:
            self.bus.publish(HEALTH, self.health.message(time.time_ns()), service="launcher")
        except Exception:  # health is best effort, never stops supervision
            log.debug("launcher health publish failed", exc_info=True)

    def all_exited(self) -> bool:
        return all(
            c.proc is None or (c.proc.poll() is not None and c.restart_at is None)
            for c in self.children
        )

    def stop(self) -> None:
        """SIGTERM in reverse start order, each given STOP_TIMEOUT_S, then SIGKILL."""
        self._stopping = True
        for child in reversed(self.children):
            proc = child.proc
            if proc is None or proc.poll() is not None:
                continue
            child.state = "stopping"
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                log.warning(
                    "%s did not stop in %.0f s: killed", child.entry.instance, STOP_TIMEOUT_S
                )
                proc.kill()
                proc.wait()
            child.last_exit = proc.returncode
            child.state = "stopped"
        for child in self.children:
            if child._log_file is not None:
                child._log_file.close()  # type: ignore[attr-defined]
        if self.history is not None:
            self.history.close()
            self.history = None
        if self.bus is not None:
            self.bus.close()
            self.bus = None
