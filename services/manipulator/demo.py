"""``seapick arm demo fig8-line|fig8-arc|fig6 [--depth M] [--json] [--plot out.png]``

Re-runs one of the paper's lab experiments against the model: it launches the simulated
pneumatic driver and soft arm with the real manipulator service (each its own process, talking
over the pty and the bus, on the sim clock), drives it through the bus, measures the tip from
sim/arm/truth, prints the figures beside the paper's and plots them like the paper's figure.
With ``--port`` it drives a real driver on that serial port instead (no simulation; the error
is then the model's own estimate, until cameras publish the true tip).

``--json`` prints one object with at least ``max_error_mm``, ``mean_error_mm``, ``points`` and
``plot``; on failure ``{"error": ...}`` and exit status 1.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from services.manipulator import PARAMS
from services.manipulator.experiments import Result, Rig, fig6, fig8
from shared.bus import Bus, CommandFailed, ZenohSettings
from shared.cliargs import ArgumentParser, finite_in, from_param, int_in, writable_dir
from shared.config import ConfigError
from shared.kinematics.cli_args import plot_path
from shared.kinematics.depth import WORKING_DEPTH_M
from shared.kinematics.geometry import DEFAULT_GEOMETRY
from shared.runtime import launchfile
from shared.runtime.launcher import Launcher

EXPERIMENTS = ("fig8-line", "fig8-arc", "fig6")


def _axis_z_range_m() -> tuple[float, float]:
    """Heights of the arm's axis inside the workspace (fig6 starts every direction there)."""
    g = DEFAULT_GEOMETRY
    top = 2 * g.bending_length_m + g.tool_offset_m
    return -(top + g.elongation_max_m), -(top + g.elongation_min_m)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    z_lo, z_hi = _axis_z_range_m()
    parser.add_argument("experiment", choices=EXPERIMENTS, help="which of the paper's experiments")
    parser.add_argument(
        "--depth",
        type=finite_in(0.0, WORKING_DEPTH_M, "m"),
        default=0.0,
        metavar="M",
        help=f"vehicle depth in m, 0..{WORKING_DEPTH_M:g} (the manipulator compensates with Eq. 15)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--plot", type=plot_path, metavar="PNG", help="write the figure to this PNG file"
    )
    parser.add_argument(
        "--speed",
        type=finite_in(0.1, 20.0, "x"),
        default=2.0,
        help="sim clock speed 0.1..20 (x real time; default 2; 1 on a busy machine)",
    )
    parser.add_argument(
        "--directions", type=int_in(1, 36), default=6, help="fig6: number of directions, 1..36"
    )
    parser.add_argument(
        "--z",
        type=finite_in(z_lo, z_hi, "m"),
        default=-0.28,
        metavar="M",
        help=f"fig6: target height in m, {z_lo:g}..{z_hi:g} (the arm's axis in the workspace)",
    )
    parser.add_argument("--port", help="a real driver's serial port (no simulation)")
    parser.add_argument(
        "--baud",
        type=from_param(PARAMS.by_name["baud"]),
        default=115200,
        help="baud rate with --port",
    )
    parser.add_argument("--log-dir", type=writable_dir, help="keep the components' logs here")
    parser.set_defaults(func=run)  # fmt: skip


def launch_spec(args: argparse.Namespace, port: str) -> launchfile.LaunchSpec:
    real = bool(args.port)
    data = {
        "launch": {"vehicle": "armdemo", "simulation": not real, "speed": args.speed,
                   "restart": False},
        "zenoh": {"listen": ["tcp/127.0.0.1:0"]},
        "services": {"manipulator": {"port": args.port or port, "baud": args.baud}},
    }  # fmt: skip
    if not real:
        data["sim"] = {"clock": {}, "pneumatic": {"port": port}, "arm": {}}
    return launchfile.parse(data, "<seapick arm demo>")


def run(args: argparse.Namespace) -> int:
    work = Path(tempfile.mkdtemp(prefix="seapick-arm-demo-"))
    try:
        spec = launch_spec(args, str(work / "pneumatic"))
    except ConfigError as exc:
        shutil.rmtree(work, ignore_errors=True)
        return _fail(args, str(exc))
    launcher = Launcher(spec, log_dir=args.log_dir or str(work / "logs"))
    launcher.open_network()
    launcher.start()
    bus = Bus.open(spec.launch.vehicle, "arm-demo", ZenohSettings(connect=tuple(spec.zenoh.listen)))
    rig = Rig(bus, depth_m=args.depth, clock_speed=spec.launch.speed if not args.port else 1.0,
              truth=not args.port)  # fmt: skip
    try:
        rig.start()
        ready = rig.wait_ready(60.0)
        result = _experiment(rig, args)
    except (CommandFailed, TimeoutError, RuntimeError) as exc:
        return _fail(args, str(exc), launcher.log_dir)
    finally:
        rig.close()
        bus.close()
        launcher.stop()
    shutil.rmtree(work, ignore_errors=True)  # kept (with the components' logs) only on failure
    out = result.summary()
    out.update(depth_m=args.depth, arm_depth_m=round(ready.depth_m, 3), link_drops=rig.link_drops,
               link_wait_s=round(rig.link_wait_s, 2),
               source="sim/arm/truth" if not args.port else "model estimate (measured pressures)",
               plot=None)  # fmt: skip
    if args.plot:
        from services.manipulator.demo_plot import plot_fig6, plot_fig8

        try:
            out["plot"] = str(
                (plot_fig6 if result.experiment == "fig6" else plot_fig8)(result, args.plot)
            )
        except OSError as exc:
            return _fail(args, f"cannot write {args.plot}: {exc.strerror or exc}")
    print(json.dumps(out, indent=2) if args.json else _text(out))
    return 0


def _experiment(rig: Rig, args: argparse.Namespace) -> Result:
    if args.experiment == "fig6":
        return fig6(rig, args.directions, args.z)
    return fig8(rig, args.experiment.split("-")[1])


def _text(out: dict) -> str:
    lines = [f"seapick arm demo {out['experiment']} at {out['depth_m']:g} m "
             f"(tip at {out['arm_depth_m']:.2f} m), tip from {out['source']}"]  # fmt: skip
    paper = out.get("paper_max_error_mm")
    if out["experiment"] == "fig6":
        lines.append("  d (mm)  mean error (mm)  max error (mm)")
        lines += [f"  {b['d_mm']:6d}  {b['mean_error_mm']:15.2f}  {b['max_error_mm']:14.2f}"
                  for b in out["by_distance"]]  # fmt: skip
        lines.append("  paper: 2.7 .. 13.4 mm over 0 .. 100 mm")
    else:
        lines.append(
            f"  {out['path_length_mm']:.0f} mm at {out['speed_mm_s']:.0f} mm/s in "
            f"{out['duration_s']:.2f} s (planned {out['planned_duration_s']:.2f} s)"
        )
    lines.append(
        f"  points {out['points']}, max error {out['max_error_mm']:.2f} mm, "
        f"mean {out['mean_error_mm']:.2f} mm"
        + (f" (paper: < {paper} mm)" if paper and out["experiment"] != "fig6" else "")
    )
    if out["plot"]:
        lines.append(f"  plot: {out['plot']}")
    return "\n".join(lines)


def _fail(args: argparse.Namespace, message: str, logs: str | None = None) -> int:
    if getattr(args, "json", False):
        print(json.dumps({"error": message, "logs": logs}))
    else:
        print(
            f"seapick arm demo: {message}" + (f" (component logs: {logs})" if logs else ""),
            file=sys.stderr,
        )
    return 1


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="seapick arm demo", description=__doc__.split("\n\n")[1])
    add_arguments(parser)
    args = parser.parse_args(argv)
    started = time.monotonic()
    try:
        code = args.func(args)
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    if not args.json:
        print(f"  ({time.monotonic() - started:.1f} s wall)", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
