"""Pressure <-> chamber-length calibration (the paper's Fig. 5).

A calibration holds one monotone curve for the bending chambers (all six share it: chamber j of
segment 2 takes the pressure of chamber j of segment 1) and one for the elongation chamber. The
pressure is the chamber's *differential* pressure, inside minus the surrounding water (at the
surface: the gauge pressure). Depth compensation (Eq. 15, :mod:`.depth`) adds the water head on
top of it.

A curve is stored as a strictly increasing table of knots (pressure_pa, length_m) and is
piecewise linear between them, so :meth:`Curve.length` and :meth:`Curve.pressure` are exact
inverses of each other and both are vectorised ``np.interp`` calls. :func:`~shared.kinematics.measurements.fit_calibration`
builds the table from measured (pressure, length) pairs: a least-squares Bernstein polynomial
with non-decreasing coefficients (monotone by construction, a small minimum slope makes it
strictly increasing), anchored at the mean length measured at the lowest pressure (the rest
length), sampled on ``knots`` points. Values outside the calibrated range raise
:class:`CalibrationRangeError`; nothing is clipped silently.

File I/O happens only in ``measurements.read_measurements``, :func:`load_calibration`,
:func:`save_calibration` and :func:`default_calibration` (the shipped file).
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .geometry import ArmGeometry, resolve

FORMAT = "seapick.calibration/1"
CHAMBERS = ("bending", "elongation")
REST_TOLERANCE_M = 1e-9  # lengths this far below the rest length still map to the lowest pressure


class CalibrationError(ValueError):
    """A measurement file or calibration file that cannot be used (the message says why)."""


class CalibrationRangeError(ValueError):
    """A length or pressure outside the calibrated range of a curve."""


@dataclass(frozen=True, eq=False)
class Curve:
    """Monotone pressure <-> length curve of one chamber type (knots strictly increasing)."""

    name: str
    pressure_pa: np.ndarray
    length_m: np.ndarray
    max_differential_pa: float
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = np.asarray(self.pressure_pa, float)
        ln = np.asarray(self.length_m, float)
        if p.ndim != 1 or p.shape != ln.shape or p.size < 2:
            raise CalibrationError(
                f"{self.name}: pressure and length knots must be two equal 1-D lists (>= 2)"
            )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(ln))):
            raise CalibrationError(f"{self.name}: knots must be finite")
        if np.any(np.diff(p) <= 0) or np.any(np.diff(ln) <= 0):
            raise CalibrationError(
                f"{self.name}: knots must be strictly increasing in pressure and length"
            )
        if not (p[0] <= self.max_differential_pa <= p[-1] + 1e-9):
            raise CalibrationError(
                f"{self.name}: max_differential_pa {self.max_differential_pa:g} is outside the calibrated "
                f"range {p[0]:g}..{p[-1]:g} Pa"
            )
        p.setflags(write=False)
        ln.setflags(write=False)
        object.__setattr__(self, "pressure_pa", p)
        object.__setattr__(self, "length_m", ln)

    @property
    def rest_length_m(self) -> float:
        """Length at the lowest calibrated pressure (0 Pa for a full calibration)."""
        return float(self.length_m[0])

    @property
    def max_length_m(self) -> float:
        """Length at ``max_differential_pa``: the longest the chamber may be driven."""
        return float(self.length(self.max_differential_pa))

    def length(self, pressure_pa: Any) -> np.ndarray:
        """Chamber length (m) at differential pressure(s) ``pressure_pa`` (vectorised)."""
        p = np.asarray(pressure_pa, float)
        lo, hi = self.pressure_pa[0], self.pressure_pa[-1]
        bad = ~((p >= lo) & (p <= hi))
        if np.any(bad):
            v = float(p[bad].flat[0])
            raise CalibrationRangeError(
                f"{self.name} pressure {v / 1e3:.3f} kPa is outside the calibrated range "
                f"{lo / 1e3:.1f}..{hi / 1e3:.1f} kPa"
            )
        return np.interp(p, self.pressure_pa, self.length_m)

    def pressure(self, length_m: Any) -> np.ndarray:
        """Differential pressure (Pa) that makes the chamber ``length_m`` long (vectorised)."""
        ln = np.asarray(length_m, float)
        lo, hi = self.length_m[0], self.length_m[-1]
        bad = ~((ln >= lo - REST_TOLERANCE_M) & (ln <= hi))
        if np.any(bad):
            v = float(ln[bad].flat[0])
            raise CalibrationRangeError(
                f"{self.name} length {v * 1e3:.3f} mm is outside the calibrated range "
                f"{lo * 1e3:.3f}..{hi * 1e3:.3f} mm"
            )
        return np.interp(ln, self.length_m, self.pressure_pa)


@dataclass(frozen=True, eq=False)
class Calibration:
    """Calibration of the arm: a bending curve and an elongation curve.

    Arrays of 4 values per sample are ``(l1, l2, l3, le)`` / ``(p1, p2, p3, pe)``: bending chambers
    1-3 (of both segments: the 4 independent channels) and the elongation chamber.
    """

    bending: Curve
    elongation: Curve
    source: str = ""

    def lengths_to_pressures(self, lengths_m: Any) -> np.ndarray:
        """Differential pressures (Pa), shape (..., 4), for chamber lengths (m), shape (..., 4)."""
        ln = _last4(lengths_m, "lengths_m")
        out = np.empty(ln.shape)
        out[..., :3] = self.bending.pressure(ln[..., :3])
        out[..., 3] = self.elongation.pressure(ln[..., 3])
        return out

    def pressures_to_lengths(self, pressures_pa: Any) -> np.ndarray:
        """Chamber lengths (m), shape (..., 4), for differential pressures (Pa), shape (..., 4)."""
        p = _last4(pressures_pa, "pressures_pa")
        out = np.empty(p.shape)
        out[..., :3] = self.bending.length(p[..., :3])
        out[..., 3] = self.elongation.length(p[..., 3])
        return out

    @property
    def differential_limits_pa(self) -> tuple[float, float, float, float]:
        """Maximum differential pressure of the 4 channels (bending x3, elongation)."""
        b, e = self.bending.max_differential_pa, self.elongation.max_differential_pa
        return (b, b, b, e)

    def check_geometry(self, geometry: ArmGeometry | None = None, tol_m: float = 1e-6) -> None:
        """Raise :class:`CalibrationError` unless the geometry's lengths are calibrated.

        The rest lengths must agree (the IK keeps one chamber at exactly ``bending_length_m``,
        and the elongation segment's shortest length is its rest length), and the longest allowed
        chamber and elongation must be reachable within ``max_differential_pa``.
        """
        g = resolve(geometry)
        problems = []
        if abs(self.bending.rest_length_m - g.bending_length_m) > tol_m:
            problems.append(
                f"bending rest length {self.bending.rest_length_m * 1e3:.3f} mm != geometry "
                f"bending_length_m {g.bending_length_m * 1e3:.3f} mm"
            )
        if abs(self.elongation.rest_length_m - g.elongation_min_m) > tol_m:
            problems.append(
                f"elongation rest length {self.elongation.rest_length_m * 1e3:.3f} mm != geometry "
                f"elongation_min_m {g.elongation_min_m * 1e3:.3f} mm"
            )
        if self.bending.max_length_m < g.max_chamber_length_m - tol_m:
            problems.append(
                f"bending chambers reach only {self.bending.max_length_m * 1e3:.2f} mm at "
                f"{self.bending.max_differential_pa / 1e3:.0f} kPa, the strain limit needs "
                f"{g.max_chamber_length_m * 1e3:.2f} mm"
            )
        if self.elongation.max_length_m < g.elongation_max_m - tol_m:
            problems.append(
                f"elongation reaches only {self.elongation.max_length_m * 1e3:.2f} mm at "
                f"{self.elongation.max_differential_pa / 1e3:.0f} kPa, elongation_max_m is "
                f"{g.elongation_max_m * 1e3:.2f} mm"
            )
        if problems:
            raise CalibrationError(
                "calibration does not fit the arm geometry: " + "; ".join(problems)
            )


def calibrated_geometry(
    calibration: Calibration, geometry: ArmGeometry | None = None
) -> ArmGeometry:
    """``geometry`` with its rest lengths taken from ``calibration``."""
    g = resolve(geometry)
    return g.replace(
        bending_length_m=calibration.bending.rest_length_m,
        elongation_min_m=calibration.elongation.rest_length_m,
    )


def expand_to_chambers(values: Any) -> np.ndarray:
    """4 channel values (..., 4) -> the 7 chambers (..., 7): segment 1 chambers 1-3, segment 2
    chambers 1-3 (same values, opposite bending), elongation."""
    v = _last4(values, "values")
    return np.concatenate([v[..., :3], v[..., :3], v[..., 3:]], axis=-1)


def _last4(values: Any, name: str) -> np.ndarray:
    arr = np.asarray(values, float)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


# --- TOML files -------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple, np.ndarray)):
        items = [_toml_value(x) for x in v]
        lines = [", ".join(items[i : i + 6]) for i in range(0, len(items), 6)]
        return "[\n    " + ",\n    ".join(lines) + ",\n]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_calibration(cal: Calibration) -> str:
    """The calibration as TOML text (the format of docs/kinematics.md)."""
    out = [
        "# seapick soft-arm pressure calibration: differential chamber pressure (inside minus",
        "# surrounding water) <-> chamber length; piecewise linear between the knots. SI units.",
        f"format = {_toml_value(FORMAT)}",
        f"source = {_toml_value(cal.source)}",
    ]
    for curve in (cal.bending, cal.elongation):
        out += [
            "",
            f"[{curve.name}]",
            f"max_differential_pa = {_toml_value(curve.max_differential_pa)}",
        ]
        for k, v in curve.info.items():
            out.append(f"{k} = {_toml_value(v)}")
        out.append(f"pressure_pa = {_toml_value(curve.pressure_pa)}")
        out.append(f"length_m = {_toml_value(curve.length_m)}")
    return "\n".join(out) + "\n"


def loads_calibration(text: str, source: str = "<text>") -> Calibration:
    """Parse calibration TOML text."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f"{source}: not valid TOML: {exc}") from None
    if doc.get("format") != FORMAT:
        raise CalibrationError(f"{source}: format must be {FORMAT!r}, got {doc.get('format')!r}")
    curves = {}
    for name in CHAMBERS:
        table = doc.get(name)
        if not isinstance(table, dict):
            raise CalibrationError(f"{source}: missing [{name}] table")
        try:
            p = np.array(table["pressure_pa"], float)
            ln = np.array(table["length_m"], float)
            limit = float(table["max_differential_pa"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(
                f"{source}: [{name}] needs pressure_pa, length_m, max_differential_pa ({exc})"
            ) from None
        info = {
            k: v
            for k, v in table.items()
            if k not in ("pressure_pa", "length_m", "max_differential_pa")
        }
        try:
            curves[name] = Curve(name, p, ln, limit, info)
        except CalibrationError as exc:
            raise CalibrationError(f"{source}: {exc}") from None
    return Calibration(curves["bending"], curves["elongation"], str(doc.get("source", "")))


def save_calibration(cal: Calibration, path: str | Path) -> None:
    """Write ``cal`` to a TOML file."""
    Path(path).write_text(dumps_calibration(cal), encoding="utf-8")


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration TOML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"cannot read {path}: {exc.strerror or exc}") from None
    return loads_calibration(text, str(path))


DEFAULT_CALIBRATION_FILE = "default_calibration.toml"
DEFAULT_MEASUREMENTS_FILE = "default_measurements.csv"


@functools.lru_cache(maxsize=1)
def default_calibration() -> Calibration:
    """The shipped calibration of the simulated arm (``shared/kinematics/data/``)."""
    text = (
        resources.files("shared.kinematics")
        .joinpath("data", DEFAULT_CALIBRATION_FILE)
        .read_text("utf-8")
    )
    return loads_calibration(text, DEFAULT_CALIBRATION_FILE)


def data_path(name: str) -> Path:
    """Path of a shipped data file (``shared/kinematics/data/<name>``)."""
    return Path(str(resources.files("shared.kinematics").joinpath("data", name)))
