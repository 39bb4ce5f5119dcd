"""Benchmark: the library's closed-form IK vs a generic numerical IK on the same targets.

The generic IK is what the paper compares itself with (Jacobian iteration): scipy's
least_squares (Levenberg-Marquardt) on ``forward`` with a finite-difference Jacobian, solving
for the 4 lengths with the paper's constraint as a 4th residual, started near the rest lengths. It is timed on a subset of the targets
(``--baseline`` of them) and reported per target; both accuracies are the tip error
|forward(lengths) - target| over the targets each method solved.

Targets: 10,000 random reachable points (uniform in bending direction, bending angle and
elongation). Goals: ratio >= 1000x at equal or better accuracy, single-target call <= 30 us,
batch >= 1,000,000 targets/s. Run: ``.venv/bin/python tests/bench/ik.py``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from shared.kinematics import ArmGeometry, forward, inverse  # noqa: E402
from shared.kinematics.workspace import arm_lengths  # noqa: E402


def targets(g: ArmGeometry, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * math.pi, n)
    theta = rng.uniform(0, 1, n) * g.bend_limit_rad(phi)
    le = rng.uniform(g.elongation_min_m, g.elongation_max_m, n)
    return forward(arm_lengths(theta, phi, le, g), g)


def baseline(points: np.ndarray, g: ArmGeometry) -> tuple[np.ndarray, float]:
    """scipy least_squares (Levenberg-Marquardt, finite-difference Jacobian) on ``forward``.

    Unknowns: the 4 lengths. Residuals: the 3 tip errors plus the paper's constraint (one
    bending chamber at its initial length, ``min(l1, l2, l3) - l_init``), which makes the
    problem square and well posed. (Leaving the constraint out and bounding the lengths instead
    gives an underdetermined problem that 'trf' solves ~60x slower and less accurately; we time
    the fastest generic variant.)
    """
    from scipy.optimize import least_squares

    l0 = g.bending_length_m
    x0 = np.array([l0 + 1e-3] * 3 + [0.5 * (g.elongation_min_m + g.elongation_max_m)])

    def residual(q: np.ndarray, p: np.ndarray) -> np.ndarray:
        r = np.empty(4)
        r[:3] = forward(q, g) - p
        r[3] = min(q[0], q[1], q[2]) - l0
        return r

    out = np.empty((len(points), 4))
    start = time.perf_counter()
    for i, p in enumerate(points):
        out[i] = least_squares(
            residual, x0, args=(p,), method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12
        ).x
    return out, time.perf_counter() - start


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=10_000, help="targets (default 10000)")
    ap.add_argument(
        "--baseline", type=int, default=300, help="targets timed for scipy (default 300)"
    )
    ap.add_argument("--seed", type=int, default=2019)
    args = ap.parse_args()
    g = ArmGeometry()
    pts = targets(g, args.n, args.seed)

    inverse(pts, g)  # warm up (first-guess table)
    reps = 20
    batch_s = min(timeit.repeat(lambda: inverse(pts, g), number=reps, repeat=5)) / reps
    ours = inverse(pts, g)
    err_ours = np.linalg.norm(forward(ours, g) - pts, axis=1)
    one = tuple(pts[0])
    single_s = min(timeit.repeat(lambda: inverse(one, g), number=5000, repeat=5)) / 5000
    single_arr_s = min(timeit.repeat(lambda: inverse(pts[1], g), number=5000, repeat=5)) / 5000

    m = min(args.baseline, args.n)
    base, base_s = baseline(pts[:m], g)
    err_base = np.linalg.norm(forward(base, g) - pts[:m], axis=1)

    ours_tps = args.n / batch_s
    base_tps = m / base_s
    print(
        f"IK benchmark: {args.n} random reachable targets (seed {args.seed}); scipy baseline timed on {m}"
    )
    print(
        f"  library batch   : {batch_s * 1e3:8.3f} ms for {args.n} -> {ours_tps:12,.0f} targets/s  (goal >= 1,000,000)"
    )
    print(
        f"  library single  : {single_s * 1e6:8.2f} us per call (tuple), {single_arr_s * 1e6:.2f} us (ndarray)  (goal <= 30)"
    )
    print(
        f"  scipy baseline  : {base_s / m * 1e3:8.3f} ms per target -> {base_tps:12,.1f} targets/s"
    )
    print(f"  ratio (batch)   : {ours_tps / base_tps:12,.0f}x  (goal >= 1000x)")
    print(f"  ratio (single)  : {(base_s / m) / single_s:12,.0f}x")
    print(
        f"  accuracy library: max {err_ours.max():.2e} m, median {np.median(err_ours):.2e} m (all {args.n})"
    )
    print(
        f"  accuracy scipy  : max {err_base.max():.2e} m, median {np.median(err_base):.2e} m "
        f"(its {m} targets; library on the same: max {err_ours[:m].max():.2e} m)"
    )
    ok = (
        ours_tps / base_tps >= 1000
        and err_ours[:m].max() <= max(err_base.max(), 1e-12)
        and single_s <= 30e-6
        and ours_tps >= 1e6
    )
    print("  goals           : " + ("met" if ok else "NOT met"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
