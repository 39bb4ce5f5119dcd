"""Vehicle-side CPU budget (issue 15 item 7): launch deploy/sim.toml at --speed 1 and measure
how much CPU every process of the stack takes.

How to run (from the repository root; ~30 s to start, then --seconds of measuring)::

    .venv/bin/python tests/bench/cpu.py                 # the vehicle's cameras, 60 s
    .venv/bin/python tests/bench/cpu.py --small         # sim.toml's own small cameras
    .venv/bin/python tests/bench/cpu.py --seconds 120 --speed 1 --json

What it does: a temp copy of deploy/sim.toml with free ports ([zenoh] listen, the MAVLink UDP
port between sim.vehicle and the vehicle service, its own pneumatic pty, as `seapick dive`
does) and, unless --small, the vehicle's camera settings (deploy/vehicle.toml: top 1280x720 @
15 fps, side 640x480 @ 10 fps) in both [sim.camera_*] and [services.camera_*]; `seapick launch`
on it; once every component has a PID (from the launcher's health) and the sim clock ticks, a
warm-up (--warmup, 10 s), then each process's CPU time (user + system, its descendants
included; psutil if installed, else /proc/<pid>/stat) at the start and the end of --seconds of
wall time. Printed: CPU % of one core per process, the vehicle-side total (vehicle,
manipulator, camera_top, camera_side, perception, sequencer, logger), the sim-side total (every
sim.*), the launcher (it runs the Zenoh router), and the sim/wall speed reached over the window
(from sim/clock on the bus; the clock is lockstep, so --speed is a ceiling). The "at 1x"
column divides by that speed: CPU % of one core per sim second, what real time would cost
(a busy machine slows the lockstep clock, so compare that column across runs). A process that
restarted during the window is marked: its figure is not meaningful.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from shared.bus import Bus, ZenohSettings  # noqa: E402
from shared.config import ConfigError  # noqa: E402
from shared.runtime import launchfile  # noqa: E402
from shared.topics import CLOCK, HEALTH  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
VEHICLE_SIDE = (
    "vehicle",
    "manipulator",
    "camera_top",
    "camera_side",
    "perception",
    "sequencer",
    "logger",
)
VEHICLE_CAMERAS = {  # deploy/vehicle.toml
    "camera_top": {"width": 1280, "height": 720, "fps": 15.0},
    "camera_side": {"width": 640, "height": 480, "fps": 10.0},
}
TICKS_PER_S = os.sysconf("SC_CLK_TCK")


# -- the launch file -----------------------------------------------------------------------
def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string is a JSON string
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def dump_toml(data: dict[str, Any], prefix: str = "") -> str:
    """TOML for what tomllib gives (tables, scalars, lists of scalars, inline tables)."""
    lines = [f"{json.dumps(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    out = ("\n".join(lines) + "\n") if lines else ""
    for key, sub in data.items():
        if isinstance(sub, dict):
            path = f"{prefix}.{json.dumps(key)}" if prefix else json.dumps(key)
            out += f"\n[{path}]\n" + dump_toml(sub, path)
    return out


def launch_file(source: Path, small: bool, workdir: Path) -> tuple[dict[str, Any], str]:
    """(the launch data, its Zenoh endpoint): private ports and pty, the cameras asked."""
    data = tomllib.loads(source.read_text())
    zenoh = f"tcp/127.0.0.1:{launchfile.free_port()}"
    data.setdefault("zenoh", {})["listen"] = [zenoh]
    mav_port = launchfile.free_port()
    pty = f"/tmp/seapick-bench-cpu-{os.getpid()}-pneumatic"
    spec = launchfile.load(str(source), {"speed": None, "duration_s": None})
    for e in spec.entries:
        sim = e.instance.startswith("sim.")
        kind, name = ("sim", e.instance[4:]) if sim else ("services", e.instance)
        section = data.get(kind, {}).get(name)
        if not isinstance(section, dict):
            continue
        comp, keys = e.component, e.component.params.by_name
        if "mavlink" in keys:
            section["mavlink"] = f"{'udpout' if sim else 'udpin'}:127.0.0.1:{mav_port}"
        if "port" in keys and comp.name in ("sim.pneumatic", "manipulator"):
            section["port"] = pty
        if comp.name == "logger" and "directory" in keys:
            section["directory"] = str(workdir / "dive-logs")  # not in the checkout
        if not small and name in VEHICLE_CAMERAS:
            section.update({k: v for k, v in VEHICLE_CAMERAS[name].items() if k in keys})
    return data, zenoh


# -- CPU time ------------------------------------------------------------------------------
def _proc_tree() -> dict[int, tuple[int, float]]:
    """pid -> (parent pid, CPU s of user + system) of every process, from /proc."""
    out: dict[int, tuple[int, float]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue  # gone meanwhile
            out[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / TICKS_PER_S)
    return out


def _psutil_tree() -> dict[int, tuple[int, float]] | None:
    try:
        import psutil
    except ImportError:
        return None
    out: dict[int, tuple[int, float]] = {}
    for p in psutil.process_iter(["ppid", "cpu_times"]):
        t = p.info["cpu_times"]
        if t is not None:
            out[p.pid] = (p.info["ppid"] or 0, t.user + t.system)
    return out


def cpu_seconds(pids: dict[str, int]) -> dict[str, float | None]:
    """CPU s (user + system) of each process plus its descendants that are not measured
    themselves (the launcher's own time excludes its children); None if it is gone."""
    tree = _psutil_tree()
    if tree is None:
        tree = _proc_tree()
    owner = {pid: name for name, pid in pids.items()}
    out: dict[str, float | None] = {
        name: (tree[pid][1] if pid in tree else None) for name, pid in pids.items()
    }
    for pid, (ppid, cpu) in tree.items():
        if pid in owner:
            continue
        seen = set()
        while ppid not in owner and ppid in tree and ppid not in seen:
            seen.add(ppid)
            ppid = tree[ppid][0]
        name = owner.get(ppid)
        if name is not None and out[name] is not None:
            out[name] += cpu
    return out


# -- the bus -------------------------------------------------------------------------------
class Watch:
    """PIDs from the launcher's health; the newest sim/clock (sim ns, wall monotonic)."""

    def __init__(self, vehicle: str, zenoh: str) -> None:
        self.bus = Bus.open(vehicle, "bench-cpu", ZenohSettings(connect=(zenoh,)))
        self.lock = threading.Lock()
        self.pids: dict[str, int] = {}
        self.clock: tuple[int, float] | None = None
        self.bus.subscribe(HEALTH, self._on_health, service="launcher")
        self.bus.subscribe(CLOCK, self._on_clock)

    def _on_health(self, h: Any) -> None:
        pids = {k[4:]: int(v) for k, v in h.counters.items() if k.startswith("pid.")}
        with self.lock:
            self.pids = pids

    def _on_clock(self, msg: Any) -> None:
        with self.lock:
            self.clock = (msg.stamp_ns, time.monotonic())

    def snapshot(self) -> tuple[dict[str, int], tuple[int, float] | None]:
        with self.lock:
            return dict(self.pids), self.clock

    def close(self) -> None:
        self.bus.close()


def wait(what: str, wall_s: float, proc: subprocess.Popen, check) -> Any:
    deadline = time.monotonic() + wall_s
    while not (got := check()):
        if proc.poll() is not None:
            raise RuntimeError(f"seapick launch exited with status {proc.returncode}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what}: not within {wall_s:g} s")
        time.sleep(0.2)
    return got


def measure(args: argparse.Namespace, workdir: Path) -> dict[str, Any]:
    data, zenoh = launch_file(REPO / args.launch, args.small, workdir)
    path = workdir / "bench-cpu.toml"
    path.write_text(dump_toml(data))
    expected = {
        e.instance
        for e in launchfile.load(str(path), {"speed": args.speed, "duration_s": None}).entries
    }
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("SEAPICK_ZENOH_CONNECT", None)
    cmd = [sys.executable, "-m", "shared.cli", "launch", str(path), "--no-table"]
    cmd += ["--speed", str(args.speed), "--log-dir", str(workdir / "logs")]
    log = (workdir / "launch.out").open("w")
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT)
    watch = None
    try:
        watch = Watch(data.get("launch", {}).get("vehicle", "rov1"), zenoh)
        wait(
            "every component running",
            120,
            proc,
            lambda: expected <= {k for k, v in watch.snapshot()[0].items() if v},
        )
        wait("the sim clock", 120, proc, lambda: watch.snapshot()[1])
        time.sleep(args.warmup)
        pids, clock0 = watch.snapshot()
        pids = {k: v for k, v in pids.items() if v} | {"launcher": proc.pid}
        cpu0, wall0 = cpu_seconds(pids), time.monotonic()
        time.sleep(args.seconds)
        cpu1, wall1 = cpu_seconds(pids), time.monotonic()
        pids1, clock1 = watch.snapshot()
    finally:
        if watch is not None:
            watch.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    wall = wall1 - wall0
    rows: dict[str, dict[str, Any]] = {}
    for name, pid in pids.items():
        a, b = cpu0.get(name), cpu1.get(name)
        restarted = name != "launcher" and pids1.get(name) != pid
        rows[name] = {
            "pid": pid,
            "cpu_pct": None if a is None or b is None else 100.0 * (b - a) / wall,
            "restarted": restarted or b is None,
        }
    speed = None
    if clock0 and clock1 and clock1[1] > clock0[1]:
        speed = (clock1[0] - clock0[0]) / 1e9 / (clock1[1] - clock0[1])
    return {
        "cameras": "small (sim.toml)" if args.small else "vehicle",
        "wall_s": wall,
        "speed_asked": args.speed,
        "sim_wall_speed": speed,
        "processes": rows,
    }


def total(rows: dict[str, dict[str, Any]], names) -> float:
    return sum(rows[n]["cpu_pct"] or 0.0 for n in names if n in rows)


def table(result: dict[str, Any]) -> str:
    rows = result["processes"]
    vehicle = [n for n in VEHICLE_SIDE if n in rows]
    sim = sorted(n for n in rows if n.startswith("sim."))
    other = sorted(set(rows) - set(vehicle) - set(sim) - {"launcher"}) + ["launcher"]
    speed = result["sim_wall_speed"]
    scale = 1.0 / speed if speed else None  # CPU % of one core per sim s: the cost at 1x

    def at_1x(pct: float | None) -> str:
        return "-" if pct is None or scale is None else f"{pct * scale:.1f}"

    lines = [f"{'process':22s} {'pid':>8s} {'CPU % of one core':>18s} {'at 1x (per sim s)':>18s}"]
    for group in (vehicle, sim, other):
        for n in group:
            r = rows[n]
            pct = "-" if r["cpu_pct"] is None else f"{r['cpu_pct']:.1f}"
            mark = "  (restarted: not meaningful)" if r["restarted"] else ""
            lines.append(f"{n:22s} {r['pid']:>8d} {pct:>18s} {at_1x(r['cpu_pct']):>18s}{mark}")
        lines.append("")
    missing = [n for n in VEHICLE_SIDE if n not in rows]
    for label, names in (
        ("vehicle-side total", vehicle),
        ("sim-side total", sim),
        ("everything", rows),
    ):
        pct = total(rows, names)
        lines.append(f"{label:22s} {'':8s} {pct:>18.1f} {at_1x(pct):>18s}")
    lines.append(
        f"cameras: {result['cameras']}; {result['wall_s']:.1f} s of wall time at --speed "
        f"{result['speed_asked']:g}; sim/wall speed reached: "
        + ("-" if speed is None else f"{speed:.2f}")
    )
    if missing:
        lines.append(f"not in this launch: {', '.join(missing)}")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measured wall seconds")
    parser.add_argument("--warmup", type=float, default=10.0, help="wall seconds before it")
    parser.add_argument("--speed", type=launchfile.parse_speed, default=1.0, help="sim speed")
    parser.add_argument("--small", action="store_true", help="sim.toml's own small cameras")
    parser.add_argument("--launch", default="deploy/sim.toml", help="the launch file to copy")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    if not (args.seconds > 0 and args.warmup >= 0):
        parser.error("--seconds must be > 0 and --warmup >= 0")
    with tempfile.TemporaryDirectory(prefix="bench-cpu-") as tmp:
        try:
            result = measure(args, Path(tmp))
        except (RuntimeError, ConfigError) as exc:
            logs = Path(tmp) / "launch.out"
            tail = logs.read_text(errors="replace")[-2000:] if logs.exists() else ""
            print(f"bench cpu: {exc}\n{tail}", file=sys.stderr)
            return 1
    print(json.dumps(result, indent=1) if args.json else table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
