"""Calibration measurements (the paper's Fig. 5 data) and the monotone fit that turns them into
a :class:`~shared.kinematics.calibration.Calibration`.

Measurement files are CSV with a header that names the units (docs/kinematics.md)::

    chamber,pressure_kpa,length_mm
    bending,0,100.0
    elongation,0,60.0

The fit is a least-squares Bernstein polynomial with non-decreasing coefficients (monotone by
construction; a minimum step makes it strictly increasing), anchored at the mean length measured
at the lowest pressure, sampled on a table of knots. scipy is imported only by the fit.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .calibration import CHAMBERS, Calibration, CalibrationError, Curve

MIN_PRESSURES = 5  # distinct pressures needed per chamber type
PRESSURE_UNITS = {"pa": 1.0, "kpa": 1e3, "mpa": 1e6, "bar": 1e5, "mbar": 1e2, "psi": 6894.757293168}
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
PLAUSIBLE_LENGTH_M = (1e-3, 2.0)
PLAUSIBLE_PRESSURE_PA = 1e6


# --- measurements ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Measurements:
    """Measured (pressure_pa, length_m) pairs per chamber type, in file order."""

    data: dict[str, tuple[np.ndarray, np.ndarray]]
    source: str = ""


def _unit(header: str, prefix: str, units: dict[str, float]) -> float:
    unit = header[len(prefix) :].strip().lstrip("_").strip("[]() ").lower()
    if unit not in units:
        raise CalibrationError(
            f"column {header!r}: unknown unit {unit!r}; use {prefix}_<unit> with unit one of "
            + ", ".join(units)
        )
    return units[unit]


def parse_measurements(text: str, source: str = "<text>") -> Measurements:
    """Parse CSV text with columns ``chamber,pressure_<unit>,length_<unit>`` (see docs)."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise CalibrationError(f"{source}: no data")
    rows = list(csv.reader(lines))
    header = [h.strip().lower() for h in rows[0]]
    try:
        ci = header.index("chamber")
    except ValueError:
        raise CalibrationError(
            f"{source}: header must name the columns chamber,pressure_<unit>,length_<unit>; got {rows[0]}"
        ) from None
    pcols = [i for i, h in enumerate(header) if h.startswith("pressure")]
    lcols = [i for i, h in enumerate(header) if h.startswith("length")]
    if len(pcols) != 1 or len(lcols) != 1:
        raise CalibrationError(
            f"{source}: need exactly one pressure_<unit> and one length_<unit> column (units in the header, "
            f"e.g. pressure_kpa,length_mm); got {rows[0]}"
        )
    pi, li = pcols[0], lcols[0]
    pscale = _unit(header[pi], "pressure", PRESSURE_UNITS)
    lscale = _unit(header[li], "length", LENGTH_UNITS)
    acc: dict[str, tuple[list[float], list[float]]] = {}
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise CalibrationError(
                f"{source}: data row {n} has {len(row)} fields, header has {len(header)}"
            )
        name = row[ci].strip().lower()
        if name not in CHAMBERS:
            raise CalibrationError(
                f"{source}: data row {n}: chamber {row[ci]!r} is not one of {', '.join(CHAMBERS)}"
            )
        try:
            p = float(row[pi]) * pscale
            ln = float(row[li]) * lscale
        except ValueError:
            raise CalibrationError(f"{source}: data row {n}: not a number in {row}") from None
        if not (math.isfinite(p) and math.isfinite(ln)):
            raise CalibrationError(f"{source}: data row {n}: values must be finite")
        if p < 0 or p > PLAUSIBLE_PRESSURE_PA:
            raise CalibrationError(
                f"{source}: data row {n}: pressure {p:g} Pa is implausible for a differential chamber "
                f"pressure (0..{PLAUSIBLE_PRESSURE_PA / 1e3:.0f} kPa); check the unit in {header[pi]!r}"
            )
        if not (PLAUSIBLE_LENGTH_M[0] <= ln <= PLAUSIBLE_LENGTH_M[1]):
            raise CalibrationError(
                f"{source}: data row {n}: length {ln:g} m is implausible for a chamber "
                f"({PLAUSIBLE_LENGTH_M[0] * 1e3:.0f} mm..{PLAUSIBLE_LENGTH_M[1]:.0f} m); check the unit in "
                f"{header[li]!r}"
            )
        acc.setdefault(name, ([], []))
        acc[name][0].append(p)
        acc[name][1].append(ln)
    missing = [c for c in CHAMBERS if c not in acc]
    if missing:
        raise CalibrationError(
            f"{source}: no measurements for chamber type(s) {', '.join(missing)}"
        )
    data = {k: (np.array(v[0]), np.array(v[1])) for k, v in acc.items()}
    return Measurements(data, source)


def read_measurements(path: str | Path) -> Measurements:
    """Read a measurement CSV file (see :func:`parse_measurements`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"cannot read {path}: {exc.strerror or exc}") from None
    return parse_measurements(text, str(path))


# --- fitting ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class FitReport:
    """Residuals of a fit per chamber type: measured minus fitted length (m)."""

    pressures_pa: dict[str, np.ndarray]
    lengths_m: dict[str, np.ndarray]
    residuals_m: dict[str, np.ndarray]

    def rms_m(self, name: str) -> float:
        return float(np.sqrt(np.mean(self.residuals_m[name] ** 2)))

    def max_abs_m(self, name: str) -> float:
        return float(np.max(np.abs(self.residuals_m[name])))


def _bernstein(u: np.ndarray, n: int) -> np.ndarray:
    k = np.arange(n + 1)
    binom = np.array([math.comb(n, int(i)) for i in k], float)
    return binom * u[:, None] ** k * (1.0 - u[:, None]) ** (n - k)


def _check_monotone(name: str, p: np.ndarray, ln: np.ndarray, tol: float, source: str):
    order = np.argsort(p, kind="stable")
    p, ln = p[order], ln[order]
    up, inv = np.unique(p, return_inverse=True)
    if up.size < MIN_PRESSURES:
        raise CalibrationError(
            f"{source}: {name}: too few points: {up.size} distinct pressure(s), need at least {MIN_PRESSURES}"
        )
    means = np.bincount(inv, weights=ln) / np.bincount(inv)
    run = np.maximum.accumulate(means)
    drop = run - means
    if np.any(drop > tol):
        i = int(np.argmax(drop > tol))
        j = int(np.argmax(means[: i + 1]))
        raise CalibrationError(
            f"{source}: {name}: non-monotone data: {means[i] * 1e3:.3f} mm at {up[i] / 1e3:.2f} kPa is "
            f"{drop[i] * 1e3:.3f} mm shorter than {means[j] * 1e3:.3f} mm at {up[j] / 1e3:.2f} kPa "
            f"(tolerance {tol * 1e3:.2f} mm); length must grow with pressure"
        )
    if means[-1] - means[0] <= max(tol, 1e-6):
        raise CalibrationError(
            f"{source}: {name}: non-monotone data: the length does not grow with pressure"
        )
    return up, means


def fit_curve(
    name: str,
    pressure_pa: Any,
    length_m: Any,
    *,
    degree: int = 4,
    knots: int = 129,
    max_differential_pa: float | None = None,
    monotone_tolerance_m: float = 1e-3,
    source: str = "",
) -> tuple[Curve, np.ndarray]:
    """Fit one monotone curve; returns it and the residuals (measured - fitted, m)."""
    from scipy.optimize import lsq_linear

    p = np.asarray(pressure_pa, float)
    ln = np.asarray(length_m, float)
    up, means = _check_monotone(name, p, ln, monotone_tolerance_m, source or "measurements")
    n = int(min(degree, up.size - 2))
    if n < 1:
        raise CalibrationError(f"{name}: degree must be >= 1")
    p_lo, p_hi = float(up[0]), float(up[-1])
    rest = float(means[0])
    span = float(means[-1] - means[0])
    u = (p - p_lo) / (p_hi - p_lo)
    basis = _bernstein(u, n)
    design = np.cumsum(basis[:, ::-1], axis=1)[:, ::-1][:, 1:]  # column i: sum_{k >= i} B_k
    target = (ln - rest) / span
    min_step = 1e-6
    sol = lsq_linear(design, target, bounds=(min_step, np.inf), method="bvls")
    coef = rest + span * np.concatenate([[0.0], np.cumsum(sol.x)])
    kp = np.linspace(p_lo, p_hi, knots)
    kl = _bernstein((kp - p_lo) / (p_hi - p_lo), n) @ coef
    if np.any(np.diff(kl) <= 0):  # pragma: no cover - guaranteed by min_step
        raise CalibrationError(f"{name}: fitted curve is not strictly increasing")
    limit = p_hi if max_differential_pa is None else float(max_differential_pa)
    if not (p_lo < limit <= p_hi):
        raise CalibrationError(
            f"{name}: max differential {limit / 1e3:.1f} kPa must lie within the measured range "
            f"{p_lo / 1e3:.1f}..{p_hi / 1e3:.1f} kPa"
        )
    residuals = ln - np.interp(p, kp, kl)
    info = {
        "fit": f"bernstein-{n}",
        "points": int(p.size),
        "residual_rms_m": float(np.sqrt(np.mean(residuals**2))),
        "residual_max_m": float(np.max(np.abs(residuals))),
    }
    return Curve(name, kp, kl, limit, info), residuals


def fit_calibration(
    measurements: Measurements,
    *,
    degree: int = 4,
    knots: int = 129,
    max_differential_pa: dict[str, float] | None = None,
    monotone_tolerance_m: float = 1e-3,
) -> tuple[Calibration, FitReport]:
    """Fit both curves from measurements; see the module docstring for the method."""
    curves = {}
    res, pres, lens = {}, {}, {}
    for name in CHAMBERS:
        p, ln = measurements.data[name]
        limit = (max_differential_pa or {}).get(name)
        curves[name], res[name] = fit_curve(
            name,
            p,
            ln,
            degree=degree,
            knots=knots,
            max_differential_pa=limit,
            monotone_tolerance_m=monotone_tolerance_m,
            source=measurements.source,
        )
        pres[name], lens[name] = p, ln
    cal = Calibration(curves["bending"], curves["elongation"], measurements.source)
    return cal, FitReport(pres, lens, res)
