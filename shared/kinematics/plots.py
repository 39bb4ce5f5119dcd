"""PNG plots of the workspace (like Fig. 7), trajectories (like Fig. 8) and calibration fits
(like Fig. 5). matplotlib is imported here only, through its object API with the Agg canvas (no
pyplot, no global backend change). Axes are in mm."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .forward import backbone
from .geometry import ArmGeometry, resolve


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    fig.savefig(path, format="png")
    return path


def _draw_arm(ax3, lengths: np.ndarray, g: ArmGeometry, color: str = "k") -> None:
    pts = backbone(lengths, g, 12) * 1e3
    ax3.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=color, lw=1.5)
    n = 12
    joints = pts[[0, n, 2 * n, 2 * n + 1, 2 * n + 2]]
    ax3.scatter(joints[:, 0], joints[:, 1], joints[:, 2], color=color, s=8)


def plot_workspace(
    points_m: np.ndarray,
    path: str | Path,
    geometry: ArmGeometry | None = None,
    paths_m: dict[str, np.ndarray] | None = None,
    title: str = "",
) -> Path:
    """Workspace like Fig. 7: (a) 3-D, (b) front view (x-z), (c) top view (x-y); ``paths_m``
    (name -> (N, 3)) are drawn on top, e.g. the Fig. 8 line and arc."""
    g = resolve(geometry)
    p = np.asarray(points_m) * 1e3
    fig = _figure(13, 4.6)
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    ax3.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.5, c=p[:, 2], cmap="viridis", alpha=0.4)
    ax3.plot([0], [0], [0], "k^")
    rest = np.array([g.bending_length_m] * 3 + [g.elongation_min_m])
    _draw_arm(ax3, rest, g)
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.set_title("(a) workspace")
    front = fig.add_subplot(1, 3, 2)
    front.scatter(p[:, 0], p[:, 2], s=0.5, c=p[:, 2], cmap="viridis", alpha=0.4)
    front.set_xlabel("x (mm)")
    front.set_ylabel("z (mm)")
    front.set_title("(b) front view")
    front.set_aspect("equal")
    top = fig.add_subplot(1, 3, 3)
    top.scatter(p[:, 0], p[:, 1], s=0.5, c=p[:, 2], cmap="viridis", alpha=0.4)
    top.set_xlabel("x (mm)")
    top.set_ylabel("y (mm)")
    top.set_title("(c) top view")
    top.set_aspect("equal")
    for name, q in (paths_m or {}).items():
        q = np.asarray(q) * 1e3
        ax3.plot(q[:, 0], q[:, 1], q[:, 2], lw=2, label=name)
        front.plot(q[:, 0], q[:, 2], lw=2, label=name)
        top.plot(q[:, 0], q[:, 1], lw=2, label=name)
    if paths_m:
        top.legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_trajectory(
    traj: Any, path: str | Path, geometry: ArmGeometry | None = None, title: str = ""
) -> Path:
    """A trajectory like Fig. 8: 3-D path with the arm drawn at a few instants, distance from
    the start vs time, and the channel pressures vs time."""
    g = resolve(geometry)
    t, pts, lengths, pressures = traj.t_s, traj.points_m, traj.lengths_m, traj.pressures_pa
    fig = _figure(13, 4.6)
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    q = pts * 1e3
    ax3.plot(q[:, 0], q[:, 1], q[:, 2], "b-", lw=1.5, label="programmed path")
    for i in np.linspace(0, len(t) - 1, 5).round().astype(int):
        _draw_arm(ax3, lengths[i], g)
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)")
    ax3.legend(fontsize=7)
    dist = fig.add_subplot(1, 3, 2)
    dist.plot(t, np.linalg.norm(pts - pts[0], axis=1) * 1e3, "b-")
    dist.set_xlabel("time (s)")
    dist.set_ylabel("distance from start (mm)")
    dist.grid(alpha=0.3)
    pr = fig.add_subplot(1, 3, 3)
    for j, name in enumerate(("p1", "p2", "p3", "pe")):
        pr.plot(t, pressures[:, j] / 1e3, label=name)
    pr.set_xlabel("time (s)")
    pr.set_ylabel(f"channel pressure (kPa) at {traj.depth_m:g} m")
    pr.legend(fontsize=7)
    pr.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_calibration(calibration: Any, report: Any, path: str | Path) -> Path:
    """Measured points, fitted curves and residuals for both chamber types (like Fig. 5)."""
    fig = _figure(10, 6)
    top = fig.add_subplot(2, 1, 1)
    bottom = fig.add_subplot(2, 1, 2)
    for curve, color in ((calibration.bending, "tab:red"), (calibration.elongation, "k")):
        name = curve.name
        p, ln = report.pressures_pa[name], report.lengths_m[name]
        top.plot(p / 1e3, ln * 1e3, "o", color=color, ms=3, label=f"{name} measured")
        top.plot(
            curve.pressure_pa / 1e3, curve.length_m * 1e3, "-", color=color, label=f"{name} fit"
        )
        top.axvline(curve.max_differential_pa / 1e3, color=color, ls=":", lw=0.8)
        bottom.plot(p / 1e3, report.residuals_m[name] * 1e3, "o", color=color, ms=3, label=name)
    top.set_ylabel("chamber length (mm)")
    top.legend(fontsize=7)
    top.grid(alpha=0.3)
    bottom.axhline(0, color="0.5", lw=0.8)
    bottom.set_xlabel("differential pressure (kPa)")
    bottom.set_ylabel("residual (mm)")
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)
