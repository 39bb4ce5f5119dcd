"""PNG plots of the demo's experiments, laid out like the paper's figures (axes in mm).

Fig. 8: (a) 3-D view with the planned path (blue), the tracked points (red circles) and the arm
drawn at a few instants (black, dots at the segment ends); (b) the error along the path.
Fig. 6: location error against the distance from the arm's axis, per direction and the mean.
matplotlib's object API with the Agg canvas (no pyplot, no global backend).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.manipulator.experiments import Result


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def plot_fig8(result: Result, path: str | Path, instants: int = 4) -> Path:
    fig = _figure(12, 5)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    plan = result.planned_m * 1e3
    ax.plot(plan[:, 0], plan[:, 1], plan[:, 2], color="tab:blue", lw=1.5, label="planned path")
    tips = np.array([s.tip_m for s in result.tracked]) * 1e3
    step = max(1, len(tips) // 60)
    ax.scatter(tips[::step, 0], tips[::step, 1], tips[::step, 2], facecolors="none",
               edgecolors="tab:red", s=14, label="tracked points")  # fmt: skip
    for i in np.linspace(0, len(result.tracked) - 1, instants).astype(int):
        bb = result.tracked[i].backbone_m * 1e3
        if bb.size == 0:
            continue
        ax.plot(bb[:, 0], bb[:, 1], bb[:, 2], color="k", lw=1.2)
        n = (len(bb) - 3) // 2  # layout of shared.kinematics.backbone: mount, n, n, end, gripper
        joints = bb[[0, n, 2 * n, 2 * n + 1, 2 * n + 2]]
        ax.scatter(joints[:, 0], joints[:, 1], joints[:, 2], color="k", s=8)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    s = result.summary()
    ax.set_title(f"(a) {result.experiment}: {s['speed_mm_s']:.0f} mm/s")
    ax.legend(loc="upper left", fontsize=8)
    err = fig.add_subplot(1, 2, 2)
    t = np.array([(x.stamp_ns - result.tracked[0].stamp_ns) / 1e9 for x in result.tracked])
    err.plot(t, result.errors_m * 1e3, color="tab:red", lw=1.0, label="sim truth to planned path")
    if s["paper_max_error_mm"]:
        err.axhline(s["paper_max_error_mm"], color="gray", ls="--",
                    label=f"paper: < {s['paper_max_error_mm']} mm")  # fmt: skip
    err.set_xlabel("time (s)")
    err.set_ylabel("error (mm)")
    err.set_title(f"(b) max {s['max_error_mm']:.2f} mm, mean {s['mean_error_mm']:.2f} mm")
    err.legend(fontsize=8)
    err.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, format="png")
    return Path(path)


def plot_fig6(result: Result, path: str | Path) -> Path:
    fig = _figure(7, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    rows = result.extra["rows"]
    for phi in sorted({r["phi_deg"] for r in rows}):
        pts = [(r["d_mm"], r["error_mm"]) for r in rows if r["phi_deg"] == phi or r["d_mm"] == 0]
        d, e = np.array(pts).T
        ax.plot(d, e, marker="o", ms=3, lw=0.8, alpha=0.6, label=f"phi = {phi:.0f} deg")
    by_d = result.extra["by_distance"]
    ax.plot([b["d_mm"] for b in by_d], [b["mean_error_mm"] for b in by_d], color="k", lw=2,
            marker="s", label="mean")  # fmt: skip
    ax.axhspan(2.7, 13.4, color="gray", alpha=0.12, label="paper: 2.7-13.4 mm")
    ax.set_xlabel("distance d from the axis (mm)")
    ax.set_ylabel("location error (mm)")
    ax.set_title(f"location error at z = {result.extra['z_mm']:.0f} mm (like Fig. 6)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, format="png")
    return Path(path)
