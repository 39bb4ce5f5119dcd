"""Benchmark: fuzz every ``seapick`` command's numeric options and every launch-file key.

    .venv/bin/python tests/bench/cli_fuzz.py [--seed 1] [--per-key 3] [--jobs 2] [--only arm]

Each case is one ``seapick`` process under ``ulimit -v 2000000`` (RLIMIT_AS, 2 GB) with a 20 s
timeout; a value is random finite, huge, negative, nan/inf, of the wrong type or missing.
Commands that finish on their own run in full; the ones that start a stack or need a live one
(``PARSE`` below) run with ``SEAPICK_CLI_PARSE_ONLY=1`` (arguments and checks only). Launch-file
keys (deploy/sim.toml, every declared param of every section, [launch] and [zenoh]) are fuzzed
through ``seapick launch FILE --check``. Prints, per command and in total: successes,
refusals (non-zero exit, one line on stderr), multi-line errors, tracebacks (a Python traceback
or the CLI's "unexpected error"), hangs (killed at the timeout, or > 10 s of CPU: wall time
on a shared machine says little), and the peak RSS. Goal: 0 tracebacks, 0 hangs,
0 multi-line errors, peak RSS < 1 GB.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import resource
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from collections import Counter, defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

SEAPICK = [sys.executable, "-m", "shared.cli"]
LIMIT_AS = 2_000_000 * 1024  # ulimit -v 2000000 (KiB)
HANG_S = 10.0
TIMEOUT_S = 20.0
MEAS = "shared/kinematics/data/default_measurements.csv"

# (mode, argv with one "{}" per value slot). "run": the whole command; "parse": arguments only.
COMMANDS: list[tuple[str, str]] = [
    ("run", "arm ik {} 0 -0.28"),
    ("run", "arm ik 0.05 0.03 {}"),
    ("run", "arm ik 0.05 0.03 -0.29 --depth {}"),
    ("run", "arm ik 0.05 0.03 -0.29 --density {}"),
    ("run", "arm fk {} 0.1 0.1 0.1"),
    ("run", "arm fk 0.1 0.1 0.1 {} --mm"),
    ("run", "arm trajectory line --speed {}"),
    ("run", "arm trajectory line --spacing {}"),
    ("run", "arm trajectory line --spacing {} --mm"),
    ("run", "arm trajectory line --start {} 0 -0.28"),
    ("run", "arm trajectory line --end 0.05 {} -0.3"),
    ("run", "arm trajectory line --depth {}"),
    ("run", "arm trajectory arc --center {} 0"),
    ("run", "arm trajectory arc --speed {} --mm"),
    ("run", "arm trajectory arc --density {}"),
    ("run", f"arm calibrate {MEAS} -o {{tmp}}/c.toml --no-plot --degree {{}}"),
    ("run", f"arm calibrate {MEAS} -o {{tmp}}/c.toml --no-plot --knots {{}}"),
    ("run", f"arm calibrate {MEAS} -o {{tmp}}/c.toml --no-plot --max-differential-kpa {{}} 150"),
    ("run", f"arm calibrate {MEAS} -o {{tmp}}/c.toml --no-plot --monotone-tolerance-mm {{}}"),
    ("parse", "arm demo fig6 --depth {}"),
    ("parse", "arm demo fig6 --speed {}"),
    ("parse", "arm demo fig6 --directions {}"),
    ("parse", "arm demo fig6 --z {}"),
    ("parse", "arm demo fig8-line --baud {}"),
    ("run", "sim render top -o {tmp}/f.jpg --width 64 --height 48 --seed {}"),
    ("run", "sim render top -o {tmp}/f.jpg --width {} --height 48"),
    ("run", "sim render top -o {tmp}/f.jpg --width 64 --height {}"),
    ("run", "sim render side -o {tmp}/f.jpg --width 64 --height 48 --hfov {}"),
    ("run", "sim render top -o {tmp}/f.jpg --width 64 --height 48 --animal {}"),
    ("run", "sim render top -o {tmp}/f.jpg --width 64 --height 48 --north {} --east 0"),
    ("run", "sim render top -o {tmp}/f.jpg --width 64 --height 48 --altitude {}"),
    ("run", "sim render top -o {tmp}/f.jpg --width 64 --height 48 --yaw {}"),
    ("run", "sim render top -o {tmp}/f.jpg --width 64 --height 48 --quality {}"),
    ("parse", "sim vehicle --speed {}"),
    ("parse", "sim vehicle --seabed {}"),
    ("parse", "sim vehicle --current {}"),
    ("parse", "sim vehicle --current-heading {}"),
    ("parse", "sim vehicle --duration {}"),
    ("run", "launch deploy/sim.toml --check --speed {}"),
    ("run", "launch deploy/sim.toml --check --duration {}"),
    ("parse", "status --window {}"),
    ("parse", "camera list --timeout {}"),
    ("parse", "camera snapshot top -o {tmp}/s.jpg --timeout {}"),
    ("run", "log export {tmp}/none.mcap --csv {tmp}/csv --start {}"),
    ("run", "log frames {tmp}/none.mcap --camera top -o {tmp}/f.mp4 --fps {}"),
    ("parse", "replay {tmp}/none.mcap --rate {}"),
    ("parse", "replay {tmp}/none.mcap --clock-hz {}"),
    ("parse", "replay {tmp}/none.mcap --delay {}"),
    ("parse", "foxglove --port {}"),
    ("parse", "foxglove --duration {}"),
    ("run", "mission check missions/collect.py --max-depth {}"),
    ("parse", "mission run missions/collect.py --max-depth {}"),
    ("parse", "mission run missions/collect.py --ready-timeout {}"),
    ("parse", "dive --sim --seed {}"),
    ("parse", "dive --sim --speed {}"),
    ("parse", "dive --sim --current {}"),
    ("parse", "dive --sim --depth {}"),
    ("parse", "dive --sim --timeout {}"),
    ("parse", "teleop --input none --port {}"),
    ("parse", "teleop --input none --gain {}"),
]


def values(rng: random.Random) -> list[tuple[str, str | None]]:
    """(category, text) per fuzz value; text None: the value is missing."""
    finite = [f"{rng.choice((-1, 1)) * 10 ** rng.uniform(-6, 6):.6g}" for _ in range(3)]
    return [
        *(("finite", v) for v in finite),
        ("zero", "0"),
        ("huge", "1e308"),
        ("huge", str(2**63)),
        ("negative", "-1"),
        ("negative", "-1e308"),
        ("nan/inf", "nan"),
        ("nan/inf", "inf"),
        ("nan/inf", "-inf"),
        ("wrong type", "abc"),
        ("wrong type", "1,5"),
        ("wrong type", ""),
        ("missing", None),
    ]


def argv_for(template: str, value: str | None, tmp: str) -> list[str]:
    parts = template.replace("{tmp}", tmp).split()
    slot = parts.index("{}")
    if value is None:  # missing: the option without its value (a positional: dropped)
        return parts[:slot] + parts[slot + 1 :]
    return parts[:slot] + [value] + parts[slot + 1 :]


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_AS, LIMIT_AS))


def run_case(argv: list[str], parse_only: bool) -> tuple[str, float, float, str]:
    """(kind, CPU seconds, peak RSS MiB, last stderr line) of one ``seapick`` process."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", MPLBACKEND="Agg")
    if parse_only:
        env["SEAPICK_CLI_PARSE_ONLY"] = "1"
    proc = subprocess.Popen(
        [*SEAPICK, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=REPO,
        env=env,
        preexec_fn=_limit,
    )
    out: dict[str, bytes] = {}
    readers = [
        threading.Thread(target=lambda n=n, f=f: out.__setitem__(n, f.read()), daemon=True)
        for n, f in (("out", proc.stdout), ("err", proc.stderr))
    ]
    for t in readers:
        t.start()
    timer = threading.Timer(TIMEOUT_S, proc.kill)
    timer.start()
    _, status, usage = os.wait4(proc.pid, 0)  # this child's own CPU time and peak RSS
    timer.cancel()
    proc.returncode = os.waitstatus_to_exitcode(status)
    for t in readers:
        t.join()
    cpu_s = usage.ru_utime + usage.ru_stime
    rss_mib = usage.ru_maxrss / 1024
    err = out.get("err", b"").decode(errors="replace").strip()
    last = err.splitlines()[-1] if err else ""
    if proc.returncode == -9 or cpu_s > HANG_S:  # killed at the timeout, or 10 s of CPU
        return "hang", cpu_s, rss_mib, last
    if "Traceback (most recent call last)" in err or "unexpected error:" in err:
        kind = "traceback"
    elif proc.returncode == 0:
        kind = "success"
    elif len([ln for ln in err.splitlines() if ln.strip()]) == 1:
        kind = "refusal"
    else:
        kind = "multi-line error"
    return kind, cpu_s, rss_mib, last


# --- launch-file keys ----------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan"
            if math.isnan(v)
            else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
        )
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dump_toml(data: dict) -> str:
    out: list[str] = []

    def table(name: str, body: dict) -> None:
        plain = {k: v for k, v in body.items() if not isinstance(v, dict) or not _is_table(k, name)}
        out.append(f"[{name}]")
        out.extend(f"{k} = {_toml_value(v)}" for k, v in plain.items())
        for k, v in body.items():
            if k not in plain:
                table(f"{name}.{k}", v)

    for name, body in data.items():
        table(name, body)
    return "\n".join(out) + "\n"


def _is_table(key: str, parent: str) -> bool:
    # sections ([sim.<name>], [services.<name>], [services.<name>.sim]) are tables; any
    # other dict value (a param that is a table, e.g. ardusub) is written inline
    return parent in ("sim", "services") or key == "sim"


def launch_cases(rng: random.Random, per_key: int) -> list[tuple[str, dict]]:
    from shared.runtime import launchfile

    base = tomllib.loads((REPO / "deploy/sim.toml").read_text())
    sections: list[tuple[tuple[str, ...], object]] = [
        (("launch",), launchfile.LAUNCH_PARAMS),
        (("zenoh",), launchfile.ZENOH_PARAMS),
    ]
    for kind in ("sim", "services"):
        for name, section in base.get(kind, {}).items():
            if not isinstance(section, dict):
                continue
            module = section.get("module", f"{kind}.{section.get('component', name)}")
            comp = launchfile.find_component(module, "deploy/sim.toml", f"{kind}.{name}")
            sections.append(((kind, name), comp.params))
    bad = [
        ("finite", lambda: rng.choice((-1, 1)) * 10 ** rng.uniform(-6, 6)),
        ("huge", lambda: 1e308),
        ("huge", lambda: 2**63 - 1),
        ("negative", lambda: -1.0),
        ("nan/inf", lambda: math.nan),
        ("nan/inf", lambda: math.inf),
        ("wrong type", lambda: "abc"),
        ("wrong type", lambda: [1, "x"]),
        ("wrong type", lambda: {"a": 1}),
        ("missing", lambda: None),
    ]
    cases = []
    for path, params in sections:
        for p in params.items:
            for category, make in rng.sample(bad, min(per_key, len(bad))):
                data = tomllib.loads((REPO / "deploy/sim.toml").read_text())
                node = data
                for part in path:
                    node = node.setdefault(part, {})
                value = make()
                if value is None:
                    node.pop(p.name, None)
                else:
                    node[p.name] = value
                cases.append((f"{'.'.join(path)}.{p.name} {category}", data))
    return cases


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--per-key", type=int, default=3, help="fuzz values per launch-file key")
    ap.add_argument("--jobs", type=int, default=2, help="processes at once")
    ap.add_argument("--only", default="", help="only command templates starting with this")
    ap.add_argument("--no-launch", action="store_true", help="skip the launch-file keys")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    tmp = tempfile.mkdtemp(prefix="seapick-cli-fuzz-")
    Path(tmp, "none.mcap").write_bytes(b"not an mcap file")
    jobs: list[tuple[str, str, list[str], bool]] = []
    for mode, template in COMMANDS:
        if not template.startswith(args.only):
            continue
        cmd = " ".join(template.split()[:2])
        for category, value in values(rng):
            jobs.append((cmd, category, argv_for(template, value, tmp), mode == "parse"))
    if not args.no_launch and "launch".startswith(args.only[:6]):
        for i, (label, data) in enumerate(launch_cases(rng, args.per_key)):
            f = Path(tmp, f"launch-{i}.toml")
            f.write_text(dump_toml(data))
            jobs.append(("launch-file key", label, ["launch", str(f), "--check"], False))
    counts: dict[str, Counter[str]] = defaultdict(Counter)
    peak_mib = slowest = 0.0
    worst: dict[str, list[str]] = defaultdict(list)
    t0 = time.monotonic()
    print(f"{len(jobs)} cases, {args.jobs} at a time, RLIMIT_AS 2 GB, timeout {TIMEOUT_S:g} s")
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [(job, pool.submit(run_case, job[2], job[3])) for job in jobs]
        for (cmd, category, argv, _), fut in futures:
            kind, cpu_s, rss_mib, last = fut.result()
            counts[cmd][kind] += 1
            peak_mib = max(peak_mib, rss_mib)
            slowest = max(slowest, cpu_s)
            if kind in ("traceback", "hang", "multi-line error"):
                worst[kind].append(f"[{category}] {' '.join(argv)}  ->  {last}")
    kinds = ("success", "refusal", "multi-line error", "traceback", "hang")
    print(f"\n{'command':22} " + " ".join(f"{k:>17}" for k in kinds))
    total: Counter[str] = Counter()
    for cmd, c in counts.items():
        total.update(c)
        print(f"{cmd:22} " + " ".join(f"{c[k]:17d}" for k in kinds))
    print(f"{'total':22} " + " ".join(f"{total[k]:17d}" for k in kinds))
    print(
        f"\npeak RSS of a case: {peak_mib:.0f} MiB; most CPU of a case: {slowest:.1f} s; "
        f"{time.monotonic() - t0:.0f} s wall"
    )
    for kind, items in worst.items():
        print(f"\n{kind} ({len(items)}):")
        for line in items[:30]:
            print("  " + line)
    bad = total["traceback"] + total["hang"] + total["multi-line error"]
    return 1 if bad or peak_mib >= 1024 else 0


if __name__ == "__main__":
    sys.exit(main())
