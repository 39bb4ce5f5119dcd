"""``seapick dive --sim``: the project's main job — a whole simulated dive.

Launches the stack of ``deploy/sim.toml`` (every component its own process, the same launcher as
``seapick launch``) on a private network (free Zenoh and MAVLink ports, its own pty), waits for
the sequencer's summary, stops the stack and prints the summary (``--json``: one object).

``speed_factor`` is what was achieved: sim time elapsed over wall time elapsed during the
mission, both read from the ``sim/clock`` messages; ``keeping_up`` says whether the parts kept
pace (the simulated vehicle's real-time factor and skipped time, the cameras' frame rates in sim
time, perception's frames).

``--autopilot ardusub-sitl`` flies the real firmware instead of the twin: sim.vehicle's
``autopilot`` (it starts ArduSub SITL, $ARDUSUB_SITL, on a free instance N and steps it in
lockstep) and the vehicle service on SITL's serial0, tcp 127.0.0.1:5760+10N, with SITL's home
(sim.vehicle's origin) as its EKF origin.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

from shared.cliargs import finite_in, int_in, writable_dir
from shared.config import ConfigError
from shared.runtime import launchfile
from shared.runtime.launcher import Launcher
from shared.sitl import MAX_INSTANCE, free_instance, mavlink_endpoint, resolve_launcher

WORLD_KEYS = {"seed": "world_seed", "current": "current_mps", "depth": "depth_m"}
AUTOPILOTS = ("twin", "ardusub-sitl")
ORIGIN_KEYS = ("origin_lat_deg", "origin_lon_deg")  # sim.vehicle's: SITL's home, our EKF origin
MAX_RESTARTS = 3
RESUME_WINDOW_S = 10.0  # wall: the logger's heartbeat (its ACTIVE file) is touched every flush


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--sim", action="store_true", help="dive in the simulator (the only kind here)"
    )
    parser.add_argument("--launch", default="deploy/sim.toml", help="launch file of the stack")
    parser.add_argument(
        "--mission", help="mission file (default: the launch file's, missions/collect.py)"
    )
    # the world's bounds are the sim's declared params, checked with the launch file (services
    # do not import sim); here: finite numbers
    parser.add_argument("--seed", type=int_in(None, None), help="seed of the simulated world")
    parser.add_argument(
        "--speed",
        type=launchfile.parse_speed,
        default=10.0,
        help="sim clock speed asked (x real time; max: as fast as the machine goes)",
    )
    parser.add_argument(
        "--autopilot",
        choices=AUTOPILOTS,
        help="who flies the simulated vehicle: twin (the ArduSub twin, the launch file's "
        "default) or ardusub-sitl (the real firmware in the loop; its launcher from "
        "ARDUSUB_SITL)",
    )
    parser.add_argument(
        "--sitl-instance",
        type=int_in(0, MAX_INSTANCE),
        help="with --autopilot ardusub-sitl: SITL's INSTANCE (default: a free one)",
    )
    parser.add_argument(
        "--video",
        choices=("jpeg", "h264"),
        help="what the simulated cameras send: JPEG frames or an H.264 stream (the launch "
        "file's codec otherwise)",
    )
    parser.add_argument(
        "--current", type=finite_in(0.0, None, "m/s"), help="current 1 m above the seabed (m/s)"
    )
    parser.add_argument("--depth", type=finite_in(0.0, None, "m"), help="seabed depth (m)")
    parser.add_argument(
        "--timeout",
        type=finite_in(0.0, 86400.0, "s", lo_open=True),
        default=900.0,
        help="give up after this many wall seconds",
    )
    parser.add_argument(
        "--log-dir",
        type=writable_dir,
        help="write each component's output to DIR/<name>.log (default: a temp dir)",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(func=run)


def _fail(message: str, code: int = 2) -> int:
    print(f"seapick dive: {message}", file=sys.stderr)
    return code


def prepare(args: argparse.Namespace) -> launchfile.LaunchSpec:
    """The launch spec with the CLI's overrides and a private network (raises ConfigError)."""
    path = Path(args.launch)
    if (
        not path.exists()
        and (launchfile_repo := Path(__file__).resolve().parents[2] / args.launch).exists()
    ):
        path = launchfile_repo
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(str(path), "-", "no such launch file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "-", f"not valid TOML: {exc}") from None
    unique = f"{int(time.time() * 1000) % 10**9}-{id(args) % 10**4}"
    data.setdefault("zenoh", {})["listen"] = ["tcp/127.0.0.1:0"]
    world = {WORLD_KEYS[k]: getattr(args, k) for k in WORLD_KEYS if getattr(args, k) is not None}
    mav_port = launchfile.free_port()
    pty = f"/tmp/seapick-dive-{unique}-pneumatic"
    sitl: dict[str, Any] | None = None  # ardusub-sitl: the instance and sim.vehicle's origin
    for kind in ("sim", "services"):
        for name, section in data.get(kind, {}).items():
            if not isinstance(section, dict):
                continue
            module = section.get("module", f"{kind}.{section.get('component', name)}")
            comp = launchfile.find_component(module, str(path), f"{kind}.{name}")
            keys = comp.params.by_name
            section.update({k: v for k, v in world.items() if k in keys})
            if comp.name == "sim.vehicle" and "autopilot" in keys:
                sitl = _autopilot(args, section, keys, str(path))
            if "mavlink" in keys:  # one private UDP port between the autopilot twin and the service
                section["mavlink"] = (
                    f"udpout:127.0.0.1:{mav_port}"
                    if kind == "sim"
                    else f"udpin:127.0.0.1:{mav_port}"
                )
                if sitl is not None and kind == "services":  # SITL's serial0, the GCS port
                    section["mavlink"] = mavlink_endpoint(sitl["instance"])
                    section.update({k: sitl[k] for k in ORIGIN_KEYS if k in keys})
            if "port" in keys and comp.name in ("sim.pneumatic", "manipulator"):
                section["port"] = pty
            if comp.name == "sim.camera" and getattr(args, "video", None):
                section["codec"] = args.video
            if comp.name == "logger" and "resume_window_s" in keys:
                # a logger killed mid-dive and restarted (within ~3 s) writes part 2 of this
                # dive; a dive left open by an earlier run (its heartbeat older) is not resumed
                section["resume_window_s"] = RESUME_WINDOW_S
            if comp.name == "sequencer":
                if args.current is not None and "current_m_s" in keys:
                    section["current_m_s"] = args.current  # what the operator tells the mission
                if args.mission:
                    section["mission"] = args.mission
                if args.depth is not None and "max_depth_m" in keys:
                    section["max_depth_m"] = max(
                        section.get("max_depth_m", 40.0), min(args.depth + 2.0, 50.0)
                    )
    if getattr(args, "autopilot", None) == "ardusub-sitl" and sitl is None:
        raise ConfigError(str(path), "--autopilot", "ardusub-sitl needs a [sim.vehicle] section")
    return launchfile.parse(data, str(path), {"speed": args.speed, "duration_s": 0.0})


def _autopilot(
    args: argparse.Namespace, section: dict[str, Any], keys: dict[str, Any], source: str
) -> dict[str, Any] | None:
    """Set sim.vehicle's autopilot; for ardusub-sitl its launcher and a free instance (what the
    vehicle service needs: the instance, the origin). Raises ConfigError naming what to set."""
    autopilot, instance = getattr(args, "autopilot", None), getattr(args, "sitl_instance", None)
    if autopilot is not None:
        section["autopilot"] = autopilot
    if section.get("autopilot", keys["autopilot"].default) != "ardusub-sitl":
        if instance is not None:
            raise ConfigError(source, "--sitl-instance", "only with --autopilot ardusub-sitl")
        return None
    try:
        section["sitl_launcher"] = str(resolve_launcher(section.get("sitl_launcher", "")))
        section["sitl_instance"] = free_instance() if instance is None else instance
    except (ValueError, RuntimeError) as exc:
        raise ConfigError(source, "sim.vehicle", str(exc)) from None
    out = {k: section.get(k, keys[k].default) for k in ORIGIN_KEYS}
    out["instance"] = section["sitl_instance"]
    return out


def run(args: argparse.Namespace) -> int:
    if not args.sim:
        return _fail(
            "only --sim is available here (a real dive: seapick launch deploy/vehicle.toml "
            "and seapick mission run FILE)"
        )
    try:
        spec = prepare(args)
    except ConfigError as exc:
        return _fail(str(exc))
    mission = next(
        (e.config.mission for e in spec.entries if e.component.name == "sequencer"), None
    )
    if mission is None:
        return _fail(f"{spec.source} has no [services.sequencer] to run a mission")
    from services.sequencer.loader import check_mission

    issues = check_mission(mission)
    if issues:
        for issue in issues:
            print(issue, file=sys.stderr)
        return _fail(f"the mission {mission} does not check: {len(issues)} problem(s)")
    from services.sequencer.watch import DiveWatch

    log_dir = args.log_dir or tempfile.mkdtemp(prefix="seapick-dive-")
    # SIGTERM (and SIGINT, even where a shell set it to be ignored) stop the stack cleanly
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, _interrupt)
    launcher = Launcher(spec, log_dir=log_dir)
    launcher.open_network()
    watch = DiveWatch(launcher.session, spec.launch.vehicle, progress=not (args.json or args.quiet))
    started = time.monotonic()
    launcher.start()
    reason = ""
    try:
        while True:
            launcher.poll()
            if watch.summary is not None:
                break
            crashed = [c.entry.instance for c in launcher.children if c.restarts > MAX_RESTARTS]
            if crashed:
                reason = f"{', '.join(crashed)} kept failing (see {log_dir})"
                break
            if time.monotonic() - started > args.timeout:
                reason = f"no end of mission after {args.timeout:g} s of wall time"
                break
            time.sleep(0.1)
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        wall = time.monotonic() - started
        for sig in (signal.SIGTERM, signal.SIGINT):  # the stop itself must not be cut short
            signal.signal(sig, signal.SIG_IGN)
        watch.freeze()
        launcher.stop()
        watch.close()
    summary = watch.result(
        wall,
        spec.launch.speed,
        log_dir,
        {c.entry.instance: c.restarts for c in launcher.children},
        reason,
    )
    _print(summary, args.json)
    if summary["outcome"] != "completed":
        return _fail(
            f"the mission did not complete: {summary['outcome']}"
            f"{': ' + summary['reason'] if summary['reason'] else ''}",
            1,
        )
    return 0


def _interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def _print(summary: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(summary))
        return
    s = summary
    print(f"seapick dive: {s['outcome']} — {s['mission']}")
    print(
        f"  animals      seen {s['seen']}, picked {s['picked']}, placed {s['placed']} "
        f"({s['attempts']} tried, {s['grasps']} grasps)"
    )
    print(
        f"  success      {100 * s['success_rate']:.0f} % placed/tried, "
        f"{100 * s['grasp_rate']:.0f} % per grasp"
    )
    in_area, got = s.get("animals_in_area"), s.get("yield")
    print(
        f"  yield        {'-' if got is None else f'{100 * got:.0f} %'} of "
        f"{'?' if in_area is None else in_area} animals in the searched area; "
        f"{s['closures']} closures, {100 * s['closure_success']:.0f} % held; "
        f"stones {s['stones_tried']} tried, {s['stones_placed']} placed; {s['landings']} landings"
    )
    print(
        f"  dive         {s['dive_time_s']:.0f} s, max depth {s['max_depth_m']:.2f} m, "
        f"distance {s['distance_m']:.1f} m ({s['navigation']})"
    )
    print(
        f"  speed        {s['speed_factor']:.1f}x real time achieved ({s['requested_speed']:g}x asked), "
        f"{s['wall_time_s']:.0f} s wall"
    )
    print(f"  log          {s['log'] or '(no logger)'}")
    print(f"  components   {s['component_logs']}")
