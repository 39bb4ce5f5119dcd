"""Soak: a long simulated dive faster than real time (issue #10: RSS growth <= 10 %, no growing
lag).

The whole dive stack of tests/deploy/faultstack.py (every service, the sim parts they need, paced
sim time) runs a mission that searches a patch again and again (picking what it finds) for
``--dive-s`` of dive time (default 2 h). Every ``--sample-s`` of wall time it samples each
process's RSS (psutil if installed, else /proc/<pid>/status VmRSS) and the lag figures: the sim
clock's achieved speed over the interval, how far the slowest service lags the clock, the age of
the newest vehicle telemetry (sim time), perception's latency and the logger's queue.

Prints a table over time, each process's RSS growth from the end of the warm-up (first
``--warmup`` of the run) to the end, and whether any lag grew; exits 1 if a target is missed.

    .venv/bin/python tests/bench/soak.py [--dive-s 7200] [--speed 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from shared.topics import CLOCK  # noqa: E402
from tests.deploy.faultstack import FaultStack  # noqa: E402

MISSION = '''
async def mission(rov):
    """soak: search a {size} x {size} m patch again and again for {dive_s:g} s of dive time"""
    await rov.dive(to_altitude=0.6)
    start = rov.now()
    while rov.now() - start < {dive_s}:
        async for target in rov.search(area=rov.patch({size}, {size})):
            if await rov.pick(target):
                await rov.place("basket")
            if rov.now() - start >= {dive_s}:
                break
    await rov.surface()
'''
RSS_LIMIT = 0.10  # growth after warm-up
LAG_GROWTH = 1.5  # a lag figure this much worse at the end than after warm-up is "growing"
LAG_FLOOR = {"tm_age_s": 0.5, "clock_lag_s": 0.5}  # below these (s of sim time): noise


def rss_kib(pid: int) -> int | None:
    try:
        import psutil  # type: ignore[import-not-found]

        return psutil.Process(pid).memory_info().rss // 1024
    except ImportError:
        pass
    except Exception:
        return None
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process so far (/proc/<pid>/stat)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def load_average() -> float:
    return float(Path("/proc/loadavg").read_text().split()[0])


class ClockWatch:
    """The newest sim time (sim/clock) and when it arrived."""

    def __init__(self) -> None:
        self.sim_ns = 0

    def __call__(self, msg) -> None:
        self.sim_ns = msg.stamp_ns


def sample(stack: FaultStack, clock: ClockWatch, last: dict) -> dict:
    now_wall, sim_ns = time.monotonic(), clock.sim_ns
    speed = None
    if last:
        speed = (sim_ns - last["sim_ns"]) / 1e9 / max(now_wall - last["wall"], 1e-6)
    tm = stack.latest_telemetry()
    health = stack.health
    clock_h = health.get("sim.clock")
    perc = health.get("perception")
    logger = health.get("logger")
    return {
        "wall": now_wall,
        "sim_ns": sim_ns,
        "speed": speed,
        "tm_age_s": (sim_ns - tm.stamp_ns) / 1e9 if tm else None,
        "clock_lag_s": clock_h.figures.get("slowest_lag_s") if clock_h else None,
        "perc_ms": perc.figures.get("latency_ms") if perc else None,
        "log_queue": logger.figures.get("queue_fill") if logger else None,
        "load": load_average(),
        "rss": {c.entry.instance: rss_kib(c.pid) for c in stack.launcher.children if c.pid},
        "cpu": {c.entry.instance: cpu_s(c.pid) for c in stack.launcher.children if c.pid},
        "pids": dict(stack.pids()),
    }


def _mean(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return statistics.fmean(vals) if vals else None


def analyse(samples: list[dict], warmup: float) -> dict:
    start = max(1, int(len(samples) * warmup))
    tail = max(2, len(samples) // 10)
    early, late = samples[start : start + tail], samples[-tail:]
    rss = {}
    for name in samples[-1]["rss"]:
        pid = samples[-1]["pids"].get(name)
        same = [s for s in samples[start:] if s["pids"].get(name) == pid]  # no restart between
        if len(same) < 2:
            continue
        a = statistics.median(s["rss"][name] for s in same[:tail] if s["rss"].get(name))
        b = statistics.median(s["rss"][name] for s in same[-tail:] if s["rss"].get(name))
        rss[name] = {"after_warmup_mib": a / 1024, "end_mib": b / 1024, "growth": b / a - 1}
    lag = {}
    for key in ("tm_age_s", "clock_lag_s"):  # staleness in sim time: must not grow
        a, b = _mean([s[key] for s in early]), _mean([s[key] for s in late])
        growing = a is not None and b is not None and b > max(a * LAG_GROWTH, LAG_FLOOR[key])
        lag[key] = {"after_warmup": a, "end": b, "growing": growing}
    # Wall-clock figures (achieved speed, perception's latency per frame) also follow the
    # machine's load (other work on the same cores): they count as growing only when they grow
    # more than the load average did.
    load_a, load_b = _mean([s["load"] for s in early]), _mean([s["load"] for s in late])
    load_ratio = (load_b / load_a) if load_a and load_b else 1.0
    for key, worse in (("perc_ms", lambda a, b: b / a), ("speed", lambda a, b: a / b)):
        a, b = _mean([s[key] for s in early]), _mean([s[key] for s in late])
        ratio = worse(a, b) if a and b else 1.0
        growing = ratio > LAG_GROWTH * max(load_ratio, 1.0)
        lag[key] = {"after_warmup": a, "end": b, "growing": growing, "worse_x": ratio}
    lag["load"] = {"after_warmup": load_a, "end": load_b, "growing": False, "worse_x": load_ratio}
    # The work each process does per second of dive time (informational: the parts that run
    # at wall rates, the clock's ticks and everyone's 1 Hz health, cost more per dive second
    # when the achieved speed drops).
    cost = {}
    for name in samples[-1]["cpu"]:
        a, b = _cost(early, name), _cost(late, name)
        if a is not None and b is not None:
            cost[name] = {"early_ms": a, "late_ms": b}
    speeds = [s["speed"] for s in samples[start:] if s["speed"] is not None]
    return {
        "rss": rss,
        "lag": lag,
        "cost": cost,
        "achieved_speed": _mean(speeds),
        "rss_ok": all(r["growth"] <= RSS_LIMIT for r in rss.values()),
        "lag_ok": not any(v["growing"] for v in lag.values()),
    }


def _cost(window: list[dict], name: str) -> float | None:
    """CPU ms a process spent per second of dive time over a window of samples."""
    first, last = window[0], window[-1]
    a, b = first["cpu"].get(name), last["cpu"].get(name)
    dive_s = (last["sim_ns"] - first["sim_ns"]) / 1e9
    if a is None or b is None or dive_s <= 0 or first["pids"] != last["pids"]:
        return None
    return 1000.0 * (b - a) / dive_s


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def print_table(samples: list[dict], names: list[str], rows: int = 16) -> None:
    step = max(1, len(samples) // rows)
    short = {n: n.replace("sim.", "s.").replace("camera_", "cam_")[:9] for n in names}
    head = f"{'wall s':>7} {'dive s':>7} {'x':>5} {'tm age':>6} {'lag':>5} {'perc':>5} {'load':>5} "
    print(head + " ".join(f"{short[n]:>9}" for n in names) + "   (RSS MiB)")
    t0, s0 = samples[0]["wall"], samples[0]["sim_ns"]
    for s in samples[::step] + ([samples[-1]] if (len(samples) - 1) % step else []):
        line = (
            f"{s['wall'] - t0:7.0f} {(s['sim_ns'] - s0) / 1e9:7.0f} {_fmt(s['speed'], '5.1f')} "
            f"{_fmt(s['tm_age_s'], '6.2f')} {_fmt(s['clock_lag_s'], '5.2f')} "
            f"{_fmt(s['perc_ms'], '5.1f')} {s['load']:5.1f} "
        )
        rss = [s["rss"].get(n) for n in names]
        print(line + " ".join(_fmt(r / 1024 if r else None, "9.1f") for r in rss))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dive-s", type=float, default=7200.0, help="dive time to soak (sim s)")
    p.add_argument("--speed", type=float, default=20.0, help="sim speed asked")
    p.add_argument("--patch-m", type=float, default=6.0, help="side of the searched patch")
    p.add_argument("--sample-s", type=float, default=5.0, help="wall seconds between samples")
    p.add_argument("--warmup", type=float, default=0.15, help="fraction of the run to skip")
    p.add_argument("--wall-limit-s", type=float, default=3600.0, help="give up after this")
    p.add_argument("--workdir", help="where the stack writes (default: a temp dir)")
    p.add_argument("--json", action="store_true", help="also print the figures as JSON")
    args = p.parse_args(argv)

    work = Path(args.workdir or tempfile.mkdtemp(prefix="seapick-soak-"))
    work.mkdir(parents=True, exist_ok=True)
    mission = work / "soak_mission.py"
    mission.write_text(MISSION.format(size=args.patch_m, dive_s=args.dive_s))
    stack = FaultStack(work, mission, speed=args.speed)
    clock = ClockWatch()
    samples: list[dict] = []
    started = time.monotonic()
    stack.start()
    try:
        assert stack.bus is not None
        stack.bus.subscribe(CLOCK, clock)
        stack.wait(lambda: "-> search" in stack.state(), 180.0, "the mission searching")
        dive_start_ns = clock.sim_ns
        last: dict = {}
        while not stack.summaries:
            last = sample(stack, clock, last)
            samples.append(last)
            dive = (clock.sim_ns - dive_start_ns) / 1e9
            if len(samples) % 12 == 1:
                print(
                    f"  {time.monotonic() - started:6.0f} s wall, {dive:6.0f} s dive, "
                    f"{_fmt(last['speed'], '.1f')}x, state {stack.state()}",
                    file=sys.stderr,
                    flush=True,
                )
            if time.monotonic() - started > args.wall_limit_s:
                print("soak: wall limit reached", file=sys.stderr)
                break
            try:
                time.sleep(args.sample_s)
            except KeyboardInterrupt:  # Ctrl-C: the figures so far
                print("soak: interrupted", file=sys.stderr)
                break
        restarts = stack.restarts()
        summary = stack.summaries[-1] if stack.summaries else None
    finally:
        stack.stop()
    wall = time.monotonic() - started
    dive_s = (samples[-1]["sim_ns"] - samples[0]["sim_ns"]) / 1e9 if samples else 0.0
    names = [c.entry.instance for c in stack.launcher.children]
    print(f"\nsoak: {dive_s:.0f} s of dive time in {wall:.0f} s wall, {len(samples)} samples")
    print_table(samples, names)
    res = analyse(samples, args.warmup)
    print(f"\nachieved speed {_fmt(res['achieved_speed'], '.1f')}x ({args.speed:g}x asked)")
    print(f"{'process':<16} {'after warm-up':>14} {'end':>9} {'growth':>8}")
    for name, r in res["rss"].items():
        flag = "" if r["growth"] <= RSS_LIMIT else "  > 10 %"
        print(
            f"{name:<16} {r['after_warmup_mib']:11.1f} MiB {r['end_mib']:6.1f} MiB "
            f"{100 * r['growth']:+7.1f} %{flag}"
        )
    for key, v in res["lag"].items():
        worse = f" ({v['worse_x']:.2f}x)" if "worse_x" in v else ""
        print(
            f"lag {key:<12} after warm-up {_fmt(v['after_warmup'], '.3f')}, "
            f"end {_fmt(v['end'], '.3f')}{worse}{'  GROWING' if v['growing'] else ''}"
        )
    print("CPU ms per dive second (after warm-up -> end):")
    print(
        "  "
        + ", ".join(f"{n} {c['early_ms']:.1f}->{c['late_ms']:.1f}" for n, c in res["cost"].items())
    )
    print(f"restarts {restarts}")
    if summary is not None:
        print(f"mission {summary.outcome}: {summary.reason}, placed {summary.placed}")
    print(
        f"RSS growth <= 10 %: {'yes' if res['rss_ok'] else 'NO'}; "
        f"no growing lag: {'yes' if res['lag_ok'] else 'NO'}"
    )
    if args.json:
        print(json.dumps({"wall_s": wall, "dive_s": dive_s, "restarts": restarts, **res}))
    return 0 if res["rss_ok"] and res["lag_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
