"""Tether loss across two Linux network namespaces joined by a veth pair.

The vehicle host (namespace V): ``seapick launch`` of the Zenoh router, sim.clock, sim.vehicle,
sim.pneumatic, the vehicle and manipulator services, at 5x. The surface host (namespace S): the
teleop service (its surface heartbeat) and a probe, Zenoh clients of the vehicle's router over
the veth. A second probe on the vehicle host sees what happens while the link is down.

Mid-dive the surface's end of the veth goes down (``ip link set ... down``): the vehicle holds
its depth in ALT_HOLD, refuses motion, stops its GCS HEARTBEAT/MANUAL_CONTROL (the simulated
ArduSub's FS_GCS then fires), vents the arm, and surfaces after ``surface_after_s``; with the
link up again the surface sees fresh telemetry, arm and tether state within 2 s.

A probe is this module run as a script: ``python -m tests.deploy.test_tether_netns probe
ENDPOINT`` prints what it hears as JSON lines and runs the commands it reads on stdin.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
SPEED = 5.0
PORT = 7447
SURFACE_AFTER_S = 20.0  # sim time: 4 s of wall time at 5x
TETHER_TIMEOUT_S = 1.5  # wall time
DIVE_DEPTH_M = 3.0
# the surface's Zenoh clients retry the router fast, so a restored tether resyncs within 2 s
# The vehicle's router: a BLOCK sample towards a dead tether would stall its forwarding to
# every onboard service for wait_before_close (Zenoh's default 5 s): close that link after 0.3 s.
VEHICLE_ZENOH = (
    "{transport: {link: {tx: {queue: {congestion_control: {block: {wait_before_close: 300000}}}}}}}"
)
SURFACE_ZENOH = (
    "{connect: {retry: {period_init_ms: 200, period_max_ms: 400, period_increase_factor: 1.5}}}"
)


# -- the probe (runs in a namespace) ---------------------------------------------------------
def probe(endpoint: str) -> int:
    from shared.bus import Bus, CommandFailed, ZenohSettings
    from shared.messages import (
        ArmGoto,
        ArmRequest,
        HoldDepthRequest,
        MoveRequest,
        SetModeRequest,
    )
    from shared.topics import topic

    bus = Bus.open(
        "rov1",
        f"probe-{os.getpid()}",
        ZenohSettings(
            mode="client",
            connect=(endpoint,),
            listen=(),
            config_file=os.environ.get("SEAPICK_ZENOH_CONFIG") or None,
        ),
    )
    lock = threading.Lock()

    def emit(kind: str, **fields: Any) -> None:
        with lock:
            print(json.dumps({"k": kind, "w": time.time(), **fields}), flush=True)

    bus.subscribe(
        topic("vehicle/telemetry"),
        lambda m: emit(
            "tm",
            stamp=m.stamp_ns,
            armed=m.armed,
            mode=m.mode,
            depth=m.depth_m,
            failsafe=m.failsafe,
            link=m.link,
        ),
    )
    bus.subscribe(
        topic("vehicle/tether"),
        lambda m: emit("tether", link=m.link, action=m.action, gcs=m.gcs_heartbeat),
    )
    bus.subscribe(topic("manipulator/state"), lambda m: emit("arm", motion=m.motion))
    bus.subscribe(topic("vehicle/statustext"), lambda m: emit("text", text=m.text))
    requests = {
        "arm": (topic("vehicle/cmd/arm"), lambda a: ArmRequest()),
        "set_mode": (topic("vehicle/cmd/set_mode"), lambda a: SetModeRequest(mode=a["mode"])),
        "hold_depth": (
            topic("vehicle/cmd/hold_depth"),
            lambda a: HoldDepthRequest(depth_m=a["depth_m"], wait=True, timeout_s=60.0),
        ),
        "move": (topic("vehicle/cmd/move"), lambda a: MoveRequest(x=300, duration_s=2.0)),
        "arm_goto": (
            topic("manipulator/cmd/goto"),
            lambda a: ArmGoto(point_m=a["point_m"], speed_m_s=0.06, wait=True),
        ),
    }

    def run(cmd: dict[str, Any]) -> None:
        t, make = requests[cmd["cmd"]]
        try:
            reply = bus.request(t, make(cmd), timeout=cmd.get("timeout", 30.0))
            emit("reply", id=cmd["id"], ok=True, detail=getattr(reply, "detail", ""))
        except CommandFailed as exc:
            emit("reply", id=cmd["id"], ok=False, detail=str(exc))

    emit("ready")
    for line in sys.stdin:
        if line.strip():
            threading.Thread(target=run, args=(json.loads(line),), daemon=True).start()
    bus.close()
    return 0


# -- the test's side -------------------------------------------------------------------------
def sh(*args: str) -> None:
    out = subprocess.run(args, capture_output=True, text=True, timeout=20)
    if out.returncode != 0:
        raise OSError(f"{' '.join(args)}: {out.stderr.strip() or out.returncode}")


class Probe:
    """A probe process in a namespace; ``seen`` collects its lines."""

    def __init__(self, ns: str, endpoint: str, env: dict[str, str]) -> None:
        self.proc = subprocess.Popen(
            ["ip", "netns", "exec", ns, sys.executable, "-m", "tests.deploy.test_tether_netns"]
            + ["probe", endpoint],
            cwd=REPO,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        self.seen: list[dict[str, Any]] = []
        self._ids = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with contextlib.suppress(json.JSONDecodeError):
                self.seen.append(json.loads(line))

    def of(self, kind: str, since: float = 0.0) -> list[dict[str, Any]]:
        return [m for m in list(self.seen) if m["k"] == kind and m["w"] >= since]

    def last(self, kind: str) -> dict[str, Any] | None:
        got = self.of(kind)
        return got[-1] if got else None

    def request(self, cmd: str, timeout: float = 30.0, **args: Any) -> dict[str, Any]:
        self._ids += 1
        ident = self._ids
        assert self.proc.stdin is not None
        self.proc.stdin.write(
            json.dumps({"id": ident, "cmd": cmd, "timeout": timeout, **args}) + "\n"
        )
        self.proc.stdin.flush()
        return wait(
            lambda: next((m for m in self.of("reply") if m["id"] == ident), None),
            timeout + 10,
            f"the reply to {cmd}",
        )

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def wait(predicate, timeout: float, what: str, interval: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def launch_file(tmp: Path) -> Path:
    mav = 14550 + os.getpid() % 1000
    text = f"""
[launch]
vehicle = "rov1"
simulation = true
speed = {SPEED}
restart = false

[zenoh]
listen = ["tcp/0.0.0.0:{PORT}"]
config_file = "{tmp / "vehicle-zenoh.json5"}"

[sim.clock]
lockstep = true  # a loaded machine slows the dive down, never skips its physics

[sim.vehicle]
mavlink = "udpout:127.0.0.1:{mav}"
ahrs_init_s = 0.0
# ArduSub's own GCS failsafe: depth hold 5 s of sim time after the last GCS heartbeat
ardusub = {{ FS_GCS_ENABLE = 3, FS_GCS_TIMEOUT = 5.0 }}

[sim.pneumatic]
port = "{tmp / "pneumatic"}"
watchdog_s = 5.0

[services.vehicle]
mavlink = "udpin:127.0.0.1:{mav}"
link_timeout_s = 6.0
telemetry_rate_hz = 10.0
fast_stream_hz = 10.0
publish_mavlink = false
tether_timeout_s = {TETHER_TIMEOUT_S}
tether_policy = "hold_then_surface"
surface_after_s = {SURFACE_AFTER_S}
require_surface = true

[services.manipulator]
port = "{tmp / "pneumatic"}"
readback_timeout_s = 5.0
depth_max_age_s = 5.0
arm_on_tether_loss = "vent"
"""
    (tmp / "vehicle-zenoh.json5").write_text(VEHICLE_ZENOH)
    path = tmp / "vehicle.toml"
    path.write_text(text)
    return path


def teleop_spec(endpoint: str, zenoh_config: Path) -> str:
    from shared.bus import ZenohSettings
    from shared.runtime.service import Common

    zenoh = ZenohSettings(
        mode="client", connect=(endpoint,), listen=(), config_file=str(zenoh_config)
    )
    common = Common(vehicle="rov1", zenoh=zenoh)
    return json.dumps(
        {
            "module": "services.teleop",
            "instance": "teleop",
            "config": {"station": "surface", "input": "none", "page": False},
            "common": common.to_json(),
        }
    )


def test_tether_cut_mid_dive_holds_surfaces_and_resyncs(tmp_path):
    tag = uuid.uuid4().hex[:6]
    ns_v, ns_s = f"sp-veh-{tag}", f"sp-srf-{tag}"
    veth_v, veth_s = f"spv{tag}", f"sps{tag}"
    octet = int(tag[:2], 16) % 250 + 1
    addr_v, addr_s = f"10.213.{octet}.1", f"10.213.{octet}.2"
    made: list[str] = []
    procs: list[Any] = []
    try:
        try:
            for ns in (ns_v, ns_s):
                sh("ip", "netns", "add", ns)
                made.append(ns)
            sh(
                "ip",
                "link",
                "add",
                veth_v,
                "netns",
                ns_v,
                "type",
                "veth",
                "peer",
                "name",
                veth_s,
                "netns",
                ns_s,
            )
            for ns, dev, addr in ((ns_v, veth_v, addr_v), (ns_s, veth_s, addr_s)):
                sh("ip", "-n", ns, "addr", "add", f"{addr}/30", "dev", dev)
                sh("ip", "-n", ns, "link", "set", dev, "up")
                sh("ip", "-n", ns, "link", "set", "lo", "up")
        except (OSError, FileNotFoundError, subprocess.TimeoutExpired) as exc:
            pytest.skip(f"cannot make network namespaces here: {exc}")

        env = dict(os.environ, PYTHONPATH=str(REPO))
        for key in ("SEAPICK_ZENOH_CONNECT", "SEAPICK_ZENOH_CONFIG"):
            env.pop(key, None)
        surface_cfg = tmp_path / "surface-zenoh.json5"
        surface_cfg.write_text(SURFACE_ZENOH)
        surface_env = dict(env, SEAPICK_ZENOH_CONFIG=str(surface_cfg))
        tether = f"tcp/{addr_v}:{PORT}"
        logs = tmp_path / "logs"
        launcher = subprocess.Popen(
            ["ip", "netns", "exec", ns_v, sys.executable, "-m", "shared.cli", "launch"]
            + [str(launch_file(tmp_path)), "--no-table", "--log-dir", str(logs)],
            cwd=REPO,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.STDOUT,
        )
        procs.append(launcher)
        onboard = Probe(ns_v, f"tcp/127.0.0.1:{PORT}", env)
        procs.append(onboard)
        teleop_log = open(tmp_path / "teleop.log", "wb")  # noqa: SIM115 - closed below
        teleop = subprocess.Popen(
            ["ip", "netns", "exec", ns_s, sys.executable, "-m", "shared.runtime.child"]
            + [teleop_spec(tether, surface_cfg)],
            cwd=REPO,
            env=surface_env,
            stdout=teleop_log,
            stderr=subprocess.STDOUT,
        )
        procs.append(teleop)
        surface = Probe(ns_s, tether, surface_env)
        procs.append(surface)

        def logs_of(*names: str) -> str:
            out = []
            for name in names:
                p = logs / f"{name}.log"
                if p.exists():
                    out.append(f"--- {name}\n" + p.read_text(errors="replace")[-2500:])
            return "\n".join(out)

        t0 = time.time()
        try:
            # -- the dive, commanded from the surface over the tether ---------------------
            wait(
                lambda: (
                    (t := surface.last("tm"))
                    and t["link"] == "connected"
                    and t["depth"] is not None
                ),
                60,
                "telemetry at the surface",
            )
            wait(
                lambda: (t := onboard.last("tether")) and t["link"] == "linked",
                20,
                "the tether linked",
            )
            wait(
                lambda: surface.request("arm_goto", point_m=[0.12, 0.0, -0.30], timeout=20.0)["ok"],
                60,
                "the arm at a pressurised target",
                interval=0.5,
            )
            wait(lambda: surface.request("arm", timeout=5.0)["ok"], 30, "armed", interval=0.3)
            assert surface.request("set_mode", mode="ALT_HOLD")["ok"]
            reply = surface.request("hold_depth", depth_m=DIVE_DEPTH_M, timeout=60.0)
            assert reply["ok"], reply
            assert surface.last("arm")["motion"] in ("at_target", "holding", "settling")

            # -- cut the tether -------------------------------------------------------------
            t_cut = time.time()
            sh("ip", "-n", ns_s, "link", "set", veth_s, "down")
            lost = wait(
                lambda: next((m for m in onboard.of("tether", t_cut) if m["link"] == "lost"), None),
                TETHER_TIMEOUT_S + 5,
                "the vehicle to call the tether lost",
            )
            assert lost["action"] == "hold" and lost["gcs"] is False
            assert lost["w"] - t_cut >= TETHER_TIMEOUT_S - 0.6  # heartbeats judged on wall time
            wait(
                lambda: (a := onboard.last("arm")) and a["motion"] == "vented",
                5,
                "the arm vented (arm_on_tether_loss = vent)",
            )
            refused = onboard.request("move", timeout=5.0)  # an onboard client, still connected
            assert not refused["ok"] and "tether is lost" in refused["detail"]
            # ArduSub's own GCS failsafe fires: no GCS heartbeat reaches it any more
            wait(
                lambda: (
                    any("heartbeat lost" in m["text"] for m in onboard.of("text", t_cut))
                    or any("gcs" in m["failsafe"] for m in onboard.of("tm", t_cut))
                ),
                15,
                "the simulated ArduSub's GCS failsafe",
            )
            # holding depth until surface_after_s of sim time, then SURFACE
            surfacing = wait(
                lambda: next(
                    (m for m in onboard.of("tether", t_cut) if m["action"] == "surface"), None
                ),
                SURFACE_AFTER_S / SPEED + 10,
                "the switch to surfacing",
            )
            held = [m for m in onboard.of("tm", lost["w"] + 1.0) if m["w"] < surfacing["w"]]
            assert held, "no telemetry while holding"
            assert all(m["mode"] == "ALT_HOLD" and m["armed"] for m in held)
            assert max(abs(m["depth"] - DIVE_DEPTH_M) for m in held) < 0.3
            wait(
                lambda: (
                    (t := onboard.last("tm"))
                    and t["mode"] == "SURFACE"
                    and t["depth"] < DIVE_DEPTH_M - 1.0
                ),
                60,  # a bound (the event is awaited): a loaded machine runs the sim slower
                "the vehicle rising in SURFACE",
            )

            # -- restore: the surface resyncs within 2 s ---------------------------------------
            t_up = time.time()
            sh("ip", "-n", ns_s, "link", "set", veth_s, "up")
            fresh = {
                kind: wait(lambda k=kind: surface.of(k, t_up), 10, f"{kind} at the surface again")[
                    0
                ]
                for kind in ("tm", "arm", "tether")
            }
            delays = {kind: round(m["w"] - t_up, 2) for kind, m in fresh.items()}
            print("resync delays (s):", delays)
            # SURFACE, or ALT_HOLD once there (ArduSub's SURFACE ends at the surface)
            assert fresh["tm"]["mode"] in ("SURFACE", "ALT_HOLD") and fresh["tm"]["armed"]
            assert fresh["tm"]["depth"] < DIVE_DEPTH_M - 1.0 and fresh["arm"]["motion"] == "vented"
            assert max(delays.values()) <= 2.0, delays
            back = wait(
                lambda: next(
                    (m for m in surface.of("tether", t_up) if m["link"] == "linked"), None
                ),
                5,
                "the tether linked again",
            )
            assert back["gcs"] is True and back["w"] - t_up <= 2.5
        except AssertionError:
            for who, p in (("onboard", onboard), ("surface", surface)):
                kinds = [(round(m["w"] - t0, 2), m["k"], m.get("link")) for m in p.seen[-40:]]
                print(who, kinds)
            print(logs_of("vehicle", "manipulator", "sim.vehicle", "launcher"))
            print((tmp_path / "teleop.log").read_text(errors="replace")[-2000:])
            raise
        finally:
            teleop_log.close()
    finally:
        for p in reversed(procs):
            if isinstance(p, Probe):
                p.close()
            elif p.poll() is None:
                p.terminate()
                try:
                    p.wait(20)
                except subprocess.TimeoutExpired:
                    p.kill()
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)


if __name__ == "__main__":
    if sys.argv[1:2] == ["probe"]:
        sys.exit(probe(sys.argv[2]))
    sys.exit(f"usage: python -m {__spec__.name if __spec__ else __file__} probe ENDPOINT")
