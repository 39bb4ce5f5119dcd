"""The options of ``seapick arm ...`` and their checks: every number finite and in its physical
range, every output path writable, before any work starts (shared.cliargs).

Lengths are in m, or mm with ``--mm``, so the ranges of lengths and speeds are checked once the
unit is known, by the ``check(args)`` functions here (``seapick`` runs them after parsing).
"""

from __future__ import annotations

import argparse
import functools
from collections.abc import Sequence

from shared.cliargs import (
    UsageError,
    check_range,
    finite,
    finite_in,
    fmt,
    int_in,
    positive_float,
    writable_path,
)

from .depth import CHANNEL_MAX_PA, DENSITY_RANGE_KG_M3, SEAWATER_DENSITY, WORKING_DEPTH_M
from .geometry import DEFAULT_GEOMETRY, ArmGeometry
from .trajectory import MIN_SPACING_M, SPEED_RANGE_M_S

PLOT_SUFFIXES = (".png", ".svg", ".pdf")
plot_path = writable_path(*PLOT_SUFFIXES)
coordinate = finite()  # m or mm: the workspace check follows in check(args)
length = positive_float()
#: Largest spacing of trajectory points (a path coarser than this is no longer followed).
MAX_SPACING_M = 0.05


def common(p: argparse.ArgumentParser, calibration: bool = True) -> None:
    p.add_argument("--mm", action="store_true", help="positions, lengths and speeds in mm (mm/s)")
    p.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    if calibration:
        p.add_argument(
            "--calibration",
            metavar="FILE",
            help="calibration TOML (default: the shipped calibration of the simulated arm)",
        )


def depth_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--depth",
        type=finite_in(0.0, WORKING_DEPTH_M, "m"),
        default=0.0,
        metavar="H",
        help=f"water depth in m, 0..{WORKING_DEPTH_M:g} (Eq. 15)",
    )
    lo, hi = DENSITY_RANGE_KG_M3
    p.add_argument(
        "--density",
        type=finite_in(lo, hi, "kg/m^3"),
        default=SEAWATER_DENSITY,
        metavar="RHO",
        help=f"water density in kg/m^3, {lo:g}..{hi:g} (default {SEAWATER_DENSITY:g}, sea water)",
    )


def scale(args: argparse.Namespace) -> float:
    """m per unit of the command line's lengths (1e-3 with ``--mm``)."""
    return 1e-3 if args.mm else 1.0


@functools.lru_cache(maxsize=4)
def reach_box(g: ArmGeometry) -> tuple[float, float, float]:
    """The workspace's extent: (largest distance from the axis, lowest z, highest z), m."""
    from .workspace import workspace_size

    size = workspace_size(g, n_phi=180, n_theta=100)
    return size.radius_max_m, size.z_bottom_m, size.z_top_m


def check_point(option: str, values: Sequence[float], args: argparse.Namespace) -> None:
    """Refuse a point (in the command line's unit) far outside the workspace: more than the
    workspace's diameter beyond its extent. A near miss is left to the solver, which names the
    limit and the nearest reachable point."""
    r, z_lo, z_hi = reach_box(DEFAULT_GEOMETRY)
    margin = 2 * r
    s = scale(args)
    unit = "mm" if args.mm else "m"
    bounds = ((-r, r), (-r, r), (z_lo, z_hi))
    for axis, value, (lo, hi) in zip("xyz", values, bounds, strict=False):
        v = value * s
        if not lo - margin <= v <= hi + margin:
            raise UsageError(
                f"{option}{axis} = {fmt(value)} {unit} is far outside the workspace (reach x, y "
                f"{-r * 1e3:.1f}..{r * 1e3:.1f} mm, z {z_lo * 1e3:.1f}..{z_hi * 1e3:.1f} mm)"
            )


def check_ik(args: argparse.Namespace) -> None:
    check_point("", (args.x, args.y, args.z), args)


def check_fk(args: argparse.Namespace) -> None:
    g = DEFAULT_GEOMETRY
    longest = 2 * max(g.max_chamber_length_m, g.elongation_max_m)
    s = scale(args)
    for name in ("l1", "l2", "l3", "le"):
        value = getattr(args, name)
        if value * s > longest:
            unit, k = ("mm", 1e3) if args.mm else ("m", 1.0)
            raise UsageError(
                f"{name} = {fmt(value)} {unit} is longer than any chamber can be "
                f"(at most {fmt(longest * k)} {unit}, twice the longest)"
            )


def check_trajectory(args: argparse.Namespace) -> None:
    k, unit = (1e3, "mm") if args.mm else (1.0, "m")
    if args.speed is not None:
        lo, hi = SPEED_RANGE_M_S
        check_range("--speed", args.speed, lo * k, hi * k, f"{unit}/s")
    if args.spacing is not None:
        check_range("--spacing", args.spacing, MIN_SPACING_M * k, MAX_SPACING_M * k, unit)
    for option in ("start", "end"):
        if getattr(args, option) is not None:
            check_point(f"--{option} ", getattr(args, option), args)
    if getattr(args, "center", None) is not None:
        check_point("--center ", args.center, args)


def trajectory_args(p: argparse.ArgumentParser, default_speed_m_s: float, spacing_m: float) -> None:
    for name, text in (("start", "start point (default: Fig. 8 A)"), ("end", "end point (B)")):
        p.add_argument(f"--{name}", nargs=3, type=coordinate, metavar=("X", "Y", "Z"), help=text)
    lo, hi = SPEED_RANGE_M_S
    p.add_argument(
        "--speed",
        type=positive_float(),
        help=f"speed (m/s, {lo:g}..{hi:g}; default {default_speed_m_s * 1e3:g} mm/s)",
    )
    p.add_argument(
        "--spacing",
        type=positive_float(),
        help=f"max point spacing (m, {MIN_SPACING_M * 1e3:g}..{MAX_SPACING_M * 1e3:g} mm; "
        f"default {spacing_m * 1e3:g} mm)",
    )


def calibrate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "-o", "--output", required=True, type=writable_path(".toml"), metavar="TOML",
        help="calibration file to write",
    )  # fmt: skip
    p.add_argument("--plot", type=plot_path, metavar="PNG", help="plot path (default: the output with .png)")  # fmt: skip
    p.add_argument("--no-plot", action="store_true", help="do not write a plot")
    p.add_argument(
        "--degree", type=int_in(1, 12), default=4, help="degree of the monotone polynomial, 1..12 (default 4)"
    )  # fmt: skip
    p.add_argument(
        "--knots", type=int_in(2, 10_001), default=129, help="knots in the stored table, 2..10001 (default 129)"
    )  # fmt: skip
    p.add_argument(
        "--max-differential-kpa",
        nargs=2,
        type=positive_float("kPa", CHANNEL_MAX_PA / 1e3),
        metavar=("BENDING", "ELONGATION"),
        help="chamber ratings (default: the highest measured pressure)",
    )
    p.add_argument(
        "--monotone-tolerance-mm",
        type=finite_in(0.0, 10.0, "mm"),
        default=1.0,
        help="largest drop in length with rising pressure accepted as noise, 0..10 (default 1 mm)",
    )
