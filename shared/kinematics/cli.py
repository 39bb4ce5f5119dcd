"""`seapick arm ...`: kinematics, workspace, trajectories and calibration from the shell.

Values are SI (m, m/s) unless ``--mm`` is given (then positions, lengths and speeds are in mm
and mm/s). ``--json`` prints one JSON object whose keys carry SI units; an error then prints
``{"error": ...}`` and exits with status 1, like the text form.

Sub-commands are created in :func:`add_subcommands`; add new ones (e.g. ``demo``) there.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from shared.cliargs import writable_path

from . import calibration as calib
from . import cli_args
from . import measurements as meas_mod
from .cli_args import common, depth_args, plot_path
from .depth import DepthCompensation, PressureLimitError
from .forward import arc_parameters, forward
from .forward import check_lengths as _check_lengths
from .geometry import DEFAULT_GEOMETRY, ArmGeometry
from .inverse import UnreachableError, solve
from .trajectory import (
    PAPER_ARC_END_M,
    PAPER_ARC_SPEED_M_S,
    PAPER_ARC_START_M,
    PAPER_LINE_END_M,
    PAPER_LINE_SPEED_M_S,
    PAPER_LINE_START_M,
    SPACING_M,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Entry point used by ``shared/cli.py`` for ``seapick arm``."""
    parser.set_defaults(func=lambda _args: (parser.print_help(), 2)[1])
    add_subcommands(parser)


def add_subcommands(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    """Create the sub-parsers of ``seapick arm`` and return the sub-parser group.

    Each sub-command sets ``func(args) -> int``. To add one (``demo``), add a ``_add_demo(sub)``
    call below, or call ``add_parser`` on the returned group.
    """
    sub = parser.add_subparsers(dest="arm_command", metavar="SUBCOMMAND")
    _add_ik(sub)
    _add_fk(sub)
    _add_workspace(sub)
    _add_trajectory(sub)
    _add_calibrate(sub)
    return sub


# --- shared helpers --------------------------------------------------------------------------
def _setup(args: argparse.Namespace) -> tuple[ArmGeometry, calib.Calibration]:
    if getattr(args, "calibration", None):
        cal = calib.load_calibration(args.calibration)
        geometry = calib.calibrated_geometry(cal, DEFAULT_GEOMETRY)
    else:
        cal = calib.default_calibration()
        geometry = DEFAULT_GEOMETRY
    cal.check_geometry(geometry)
    return geometry, cal


def _fmt(values: Any, scale: float = 1e3, digits: int = 2) -> str:
    return ", ".join(f"{v * scale:.{digits}f}" for v in np.atleast_1d(values))


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> int:
    print(json.dumps(data, indent=2) if args.json else text)
    return 0


def _fail(args: argparse.Namespace, command: str, exc: Exception) -> int:
    if args.json:
        data: dict[str, Any] = {"error": str(exc), "kind": type(exc).__name__}
        if isinstance(exc, UnreachableError):
            data.update(
                kind="unreachable",
                limit=exc.limit,
                limits=list(exc.limits),
                nearest_m=exc.nearest.tolist(),
                distance_m=exc.distance_m,
                index=exc.index,
            )
        elif isinstance(exc, PressureLimitError):
            data.update(
                kind="pressure_limit",
                limit=exc.limit,
                channel=exc.channel,
                value_pa=exc.value_pa,
                max_pa=exc.max_pa,
                depth_m=exc.depth_m,
                max_depth_m=exc.max_depth_m,
            )
        print(json.dumps(data, indent=2))
    else:
        print(f"seapick arm {command}: {exc}", file=sys.stderr)
    return 1


# --- ik ----------------------------------------------------------------------------------------
def _add_ik(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ik",
        help="inverse kinematics: tip position -> theta, phi, r, chamber lengths, pressures",
        description="Inverse kinematics (Eq. 11-14) of one target, with the pressures from the "
        "calibration and the depth compensation of Eq. 15. Frame: origin at the arm mount, z up, "
        "the arm hangs towards -z.",
    )
    p.add_argument("x", type=cli_args.coordinate, help="target x (m, or mm with --mm)")
    p.add_argument("y", type=cli_args.coordinate, help="target y")
    p.add_argument("z", type=cli_args.coordinate, help="target z (negative: below the mount)")
    common(p)
    depth_args(p)
    p.set_defaults(func=_run_ik, cli_check=cli_args.check_ik)


def _run_ik(args: argparse.Namespace) -> int:
    try:
        geometry, cal = _setup(args)
        s = cli_args.scale(args)
        sol = solve((args.x * s, args.y * s, args.z * s), geometry)
        comp = DepthCompensation.from_calibration(cal, density_kg_m3=args.density)
        differential = cal.lengths_to_pressures(np.array(sol.lengths_m))
        channel = comp.compensate(differential, args.depth)
    except (ValueError, OSError) as exc:
        return _fail(args, "ik", exc)
    head = float(comp.hydrostatic_pa(args.depth))
    straight = sol.theta_rad == 0.0
    data = {
        "target_m": list(sol.point_m),
        "theta_rad": sol.theta_rad,
        "phi_rad": None if straight else sol.phi_rad,
        "radius_m": _finite(sol.radius_m),
        "centre_length_m": sol.centre_length_m,
        "initial_chamber": sol.initial_chamber,
        "lengths_m": list(sol.lengths_m),
        "differential_pressures_pa": differential.tolist(),
        "depth_m": args.depth,
        "density_kg_m3": args.density,
        "water_head_pa": head,
        "channel_pressures_pa": channel.tolist(),
        "max_depth_m": float(comp.max_depth_m(differential)),
    }
    phi = "undefined (on the axis)" if straight else f"{math.degrees(sol.phi_rad):.2f} deg"
    r = "inf (straight)" if straight else f"{sol.radius_m * 1e3:.2f} mm"
    text = "\n".join(
        [
            f"target     ({_fmt(sol.point_m)}) mm",
            f"theta      {math.degrees(sol.theta_rad):.3f} deg per segment",
            f"phi        {phi}",
            f"r          {r}   (L = {sol.centre_length_m * 1e3:.3f} mm per segment)",
            f"lengths    l1, l2, l3, le = {_fmt(sol.lengths_m, digits=3)} mm "
            f"(chamber {sol.initial_chamber} at its initial length)",
            f"pressures  differential p0 = {_fmt(differential, 1e-3, 2)} kPa",
            f"           channel p_d = p0 + rho g h = {_fmt(channel, 1e-3, 2)} kPa "
            f"(depth {args.depth:g} m, +{head / 1e3:.2f} kPa; "
            f"allowed down to {data['max_depth_m']:.1f} m)",
        ]
    )
    return _emit(args, data, text)


# --- fk ----------------------------------------------------------------------------------------
def _add_fk(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fk",
        help="forward kinematics: chamber lengths -> tip position",
        description="Forward kinematics (Eq. 1-10) of chamber lengths l1 l2 l3 (bending chambers "
        "of segment 1, equal in segment 2) and le (elongation).",
    )
    for name in ("l1", "l2", "l3", "le"):
        p.add_argument(name, type=cli_args.length, help=f"{name} (m, or mm with --mm)")
    common(p, calibration=False)
    p.set_defaults(func=_run_fk, cli_check=cli_args.check_fk)


def _run_fk(args: argparse.Namespace) -> int:
    s = cli_args.scale(args)
    lengths = np.array([args.l1, args.l2, args.l3, args.le]) * s
    try:
        tip = forward(lengths, DEFAULT_GEOMETRY)
        theta, phi, centre = (float(v) for v in arc_parameters(lengths, DEFAULT_GEOMETRY))
        problems = _check_lengths(lengths, DEFAULT_GEOMETRY)
    except ValueError as exc:
        return _fail(args, "fk", exc)
    radius = centre / theta if theta > 0 else math.inf
    data = {
        "lengths_m": lengths.tolist(),
        "tip_m": tip.tolist(),
        "theta_rad": theta,
        "phi_rad": None if theta == 0 else phi % (2 * math.pi),
        "radius_m": _finite(radius),
        "centre_length_m": centre,
        "violations": problems,
    }
    text = "\n".join(
        [
            f"tip        ({_fmt(tip)}) mm",
            f"theta      {math.degrees(theta):.3f} deg per segment, phi "
            + (
                "undefined (straight)"
                if theta == 0
                else f"{math.degrees(phi % (2 * math.pi)):.2f} deg"
            ),
            f"r          {'inf (straight)' if theta == 0 else f'{radius * 1e3:.2f} mm'}"
            f"   (L = {centre * 1e3:.3f} mm)",
            "limits     " + ("ok" if not problems else "VIOLATED: " + "; ".join(problems)),
        ]
    )
    return _emit(args, data, text)


# --- workspace -------------------------------------------------------------------------------
def _add_workspace(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "workspace",
        help="size of the reachable set (vs the paper's Fig. 7) and a plot",
        description="Sample the workspace, print its size beside the paper's Fig. 7 and check that "
        "the Fig. 8 line and arc lie inside.",
    )
    p.add_argument(
        "--plot", type=plot_path, metavar="PNG", help="write a Fig. 7-like plot (3-D, front, top)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    p.set_defaults(func=_run_workspace)


def _run_workspace(args: argparse.Namespace) -> int:
    from .trajectory import arc_points, line_points
    from .workspace import (
        PAPER_FIG7_DIAMETER_M,
        PAPER_FIG7_HEIGHT_M,
        path_margins,
        sample_workspace,
        workspace_size,
    )

    g = DEFAULT_GEOMETRY
    size = workspace_size(g)
    paths = {
        "Fig. 8 line": line_points(PAPER_LINE_START_M, PAPER_LINE_END_M),
        "Fig. 8 arc": arc_points(PAPER_ARC_START_M, PAPER_ARC_END_M),
    }
    margins = {k: path_margins(v, g) for k, v in paths.items()}
    data: dict[str, Any] = {
        "size": size.to_dict(),
        "paper_fig7": {"diameter_m": PAPER_FIG7_DIAMETER_M, "height_m": PAPER_FIG7_HEIGHT_M},
        "geometry": g.to_dict(),
        "paths": margins,
    }
    lines = [
        f"{'workspace':42s}{'ours':>12s}{'paper Fig. 7':>16s}",
        f"{'  diameter (widest, through the axis)':42s}{size.diameter_m * 1e3:9.1f} mm"
        f"{'~' + format(PAPER_FIG7_DIAMETER_M * 1e3, '.0f') + ' mm':>16s}",
        f"{'  narrowest diameter':42s}{size.min_diameter_m * 1e3:9.1f} mm",
        f"{'  height (z extent)':42s}{size.height_m * 1e3:9.1f} mm"
        f"{'~' + format(PAPER_FIG7_HEIGHT_M * 1e3, '.0f') + ' mm':>16s}",
        f"{'  shell thickness (elongation stroke)':42s}{size.thickness_m * 1e3:9.1f} mm",
        f"{'  z range':42s}{size.z_top_m * 1e3:.1f} .. {size.z_bottom_m * 1e3:.1f} mm",
    ]
    for name, m in margins.items():
        state = "inside" if m["reachable"] else "NOT inside"
        lines.append(
            f"{name}: {state} (margins: elongation {m['elongation_min_margin_m'] * 1e3:.1f} mm above min, "
            f"{m['elongation_max_margin_m'] * 1e3:.1f} mm below max; bending "
            f"{math.degrees(m['bending_margin_rad']):.1f} deg; strain {m['strain_margin']:.2f})"
        )
    if args.plot:
        from .plots import plot_workspace

        pts = sample_workspace(g)
        try:
            plot_workspace(
                pts,
                args.plot,
                g,
                paths,
                title=f"workspace: {size.diameter_m * 1e3:.0f} mm across, {size.height_m * 1e3:.0f} mm tall",
            )
        except OSError as exc:
            return _fail(args, "workspace", exc)
        data["plot"] = str(args.plot)
        lines.append(f"plot       {args.plot} ({len(pts)} sampled points)")
    return _emit(args, data, "\n".join(lines))


# --- trajectory ------------------------------------------------------------------------------
def _add_trajectory(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "trajectory",
        help="plan a line or arc trajectory (default: the paper's Fig. 8 paths)",
        description="Plan a line or a helical arc at a constant speed with 0.5 mm spacing; every "
        "point is solved and checked before motion, the first bad point is named.",
    )
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    for kind, start, end, speed, help_text in (
        ("line", PAPER_LINE_START_M, PAPER_LINE_END_M, PAPER_LINE_SPEED_M_S, "a straight line"),
        (
            "arc",
            PAPER_ARC_START_M,
            PAPER_ARC_END_M,
            PAPER_ARC_SPEED_M_S,
            "a helical arc about a vertical axis",
        ),
    ):
        k = kinds.add_parser(kind, help=help_text)
        cli_args.trajectory_args(k, speed, SPACING_M)
        if kind == "arc":
            k.add_argument(
                "--center",
                nargs=2,
                type=cli_args.coordinate,
                metavar=("CX", "CY"),
                help="axis of the arc (default 0 0)",
            )
            k.add_argument(
                "--clockwise", action="store_true", help="turn clockwise seen from above"
            )
        k.add_argument("--plot", type=plot_path, metavar="PNG", help="write a Fig. 8-like plot")
        k.add_argument(
            "--csv",
            type=writable_path(".csv"),
            metavar="FILE",
            help="write t_s, points, lengths and pressures as CSV",
        )
        common(k)
        depth_args(k)
        k.set_defaults(
            func=_run_trajectory, cli_check=cli_args.check_trajectory, _defaults=(start, end, speed)
        )


def _run_trajectory(args: argparse.Namespace) -> int:
    from . import trajectory as tr

    s = cli_args.scale(args)
    d_start, d_end, d_speed = args._defaults
    start = np.array(args.start) * s if args.start else np.array(d_start)
    end = np.array(args.end) * s if args.end else np.array(d_end)
    speed = args.speed * s if args.speed is not None else d_speed
    spacing = args.spacing * s if args.spacing is not None else SPACING_M
    try:
        geometry, cal = _setup(args)
        comp = DepthCompensation.from_calibration(cal, density_kg_m3=args.density)
        kw = dict(
            spacing_m=spacing,
            geometry=geometry,
            calibration=cal,
            depth_m=args.depth,
            compensation=comp,
        )
        if args.kind == "line":
            traj = tr.line(start, end, speed, **kw)
        else:
            center = np.array(args.center) * s if args.center else (0.0, 0.0)
            traj = tr.arc(start, end, speed, center_xy_m=center, clockwise=args.clockwise, **kw)
    except (ValueError, OSError) as exc:
        return _fail(args, f"trajectory {args.kind}", exc)
    steps = np.linalg.norm(np.diff(traj.points_m, axis=0), axis=1)
    data: dict[str, Any] = {
        "kind": args.kind,
        "start_m": start.tolist(),
        "end_m": end.tolist(),
        "speed_m_s": speed,
        "points": len(traj.t_s),
        "path_length_m": traj.path_length_m,
        "duration_s": traj.duration_s,
        "max_spacing_m": float(steps.max()) if steps.size else 0.0,
        "depth_m": traj.depth_m,
        "max_bending_rad": float(np.max(arc_parameters(traj.lengths_m, geometry)[0])),
        "lengths_min_m": traj.lengths_m.min(axis=0).tolist(),
        "lengths_max_m": traj.lengths_m.max(axis=0).tolist(),
        "pressures_min_pa": traj.pressures_pa.min(axis=0).tolist(),
        "pressures_max_pa": traj.pressures_pa.max(axis=0).tolist(),
    }
    lines = [
        f"{args.kind}       ({_fmt(start)}) -> ({_fmt(end)}) mm at {speed * 1e3:g} mm/s",
        f"points     {data['points']} (spacing <= {data['max_spacing_m'] * 1e3:.3f} mm), "
        f"path {traj.path_length_m * 1e3:.1f} mm, duration {traj.duration_s:.3f} s",
        f"bending    up to {math.degrees(data['max_bending_rad']):.1f} deg",
        f"lengths    min ({_fmt(data['lengths_min_m'])}) max ({_fmt(data['lengths_max_m'])}) mm",
        f"pressures  min ({_fmt(data['pressures_min_pa'], 1e-3, 1)}) max ({_fmt(data['pressures_max_pa'], 1e-3, 1)}) "
        f"kPa (channel, depth {traj.depth_m:g} m)",
    ]
    try:
        if args.csv:
            table = np.column_stack([traj.t_s, traj.points_m, traj.lengths_m, traj.pressures_pa])
            header = "t_s,x_m,y_m,z_m,l1_m,l2_m,l3_m,le_m,p1_pa,p2_pa,p3_pa,pe_pa"
            np.savetxt(args.csv, table, delimiter=",", header=header, comments="", fmt="%.9g")
            data["csv"] = str(args.csv)
            lines.append(f"csv        {args.csv}")
        if args.plot:
            from .plots import plot_trajectory

            plot_trajectory(traj, args.plot, geometry, title=lines[0].strip())
            data["plot"] = str(args.plot)
            lines.append(f"plot       {args.plot}")
    except OSError as exc:
        return _fail(args, f"trajectory {args.kind}", exc)
    return _emit(args, data, "\n".join(lines))


# --- calibrate -------------------------------------------------------------------------------
def _add_calibrate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="fit a pressure <-> length calibration from measurements (Fig. 5)",
        description="Fit monotone pressure <-> length curves for the bending and elongation "
        "chambers from a CSV file with the header chamber,pressure_<unit>,length_<unit> "
        "(units: pressure pa|kpa|mpa|bar|mbar|psi, length m|cm|mm; chamber bending|elongation), "
        "print the residuals, write the calibration TOML and a plot.",
    )
    p.add_argument("measurements", help="measurement CSV")
    cli_args.calibrate_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    p.set_defaults(func=_run_calibrate)


def _run_calibrate(args: argparse.Namespace) -> int:
    try:
        meas = meas_mod.read_measurements(args.measurements)
        limits = None
        if args.max_differential_kpa:
            limits = {
                n: v * 1e3 for n, v in zip(calib.CHAMBERS, args.max_differential_kpa, strict=True)
            }
        cal, report = meas_mod.fit_calibration(
            meas,
            degree=args.degree,
            knots=args.knots,
            max_differential_pa=limits,
            monotone_tolerance_m=args.monotone_tolerance_mm * 1e-3,
        )
        cal = calib.Calibration(cal.bending, cal.elongation, Path(args.measurements).name)
        calib.save_calibration(cal, args.output)
    except (ValueError, OSError) as exc:
        return _fail(args, "calibrate", exc)
    plot = None
    if not args.no_plot:
        from .plots import plot_calibration

        plot = Path(args.plot) if args.plot else Path(args.output).with_suffix(".png")
        try:
            plot_calibration(cal, report, plot)
        except OSError as exc:
            return _fail(args, "calibrate", exc)
    try:
        cal.check_geometry(calib.calibrated_geometry(cal, DEFAULT_GEOMETRY))
        geometry_note = "covers the default arm's limits"
    except calib.CalibrationError as exc:
        geometry_note = f"warning: {exc}"
    data: dict[str, Any] = {
        "output": str(args.output),
        "plot": str(plot) if plot else None,
        "chambers": {},
    }
    lines = []
    for curve in (cal.bending, cal.elongation):
        n = curve.name
        p, ln, res = report.pressures_pa[n], report.lengths_m[n], report.residuals_m[n]
        data["chambers"][n] = {
            "points": int(p.size),
            "rest_length_m": curve.rest_length_m,
            "max_differential_pa": curve.max_differential_pa,
            "max_length_m": curve.max_length_m,
            "residual_rms_m": report.rms_m(n),
            "residual_max_m": report.max_abs_m(n),
            "residuals_m": res.tolist(),
        }
        lines.append(f"{n}: {p.size} points, fit {curve.info.get('fit')}")
        lines.append(
            f"  {'p (kPa)':>9s} {'measured (mm)':>14s} {'fit (mm)':>10s} {'residual (mm)':>14s}"
        )
        for pi, li, ri in zip(p, ln, res, strict=True):
            lines.append(
                f"  {pi / 1e3:9.2f} {li * 1e3:14.3f} {(li - ri) * 1e3:10.3f} {ri * 1e3:14.3f}"
            )
        lines.append(
            f"  residual rms {report.rms_m(n) * 1e3:.3f} mm, max {report.max_abs_m(n) * 1e3:.3f} mm; "
            f"rest {curve.rest_length_m * 1e3:.3f} mm, {curve.max_length_m * 1e3:.2f} mm at "
            f"{curve.max_differential_pa / 1e3:.0f} kPa"
        )
    lines.append(f"wrote      {args.output}" + (f" and {plot}" if plot else ""))
    lines.append(f"geometry   {geometry_note}")
    data["geometry"] = geometry_note
    return _emit(args, data, "\n".join(lines))
