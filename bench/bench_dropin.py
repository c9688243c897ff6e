#!/usr/bin/env python
"""The OpenCV drop-in's speed: ``sospnp.cv.solvePnP`` (default flags, ITERATIVE) against
``cv2.solvePnP`` (ITERATIVE) on the same inputs, in the same run.

    python bench/bench_dropin.py            # boards and SfM images (about a minute)
    python bench/bench_dropin.py --quick    # fewer instances and repeats

Inputs: bench_real.py's boards (7x7, 8x6, 9x6 chessboards, webcam with strong OpenCV
distortion, 0.3 px noise) and SfM-like images (50-400 points, radial camera, 0.5 px noise).
Per instance: the best of ``--repeats`` calls of each; printed: the median over instances of
the times and of the ratio sospnp / cv2 (< 1: sospnp faster), and the Python layer of
sospnp.cv (the same call minus the native solve and LM, timed on their own) so that the
overhead of cv.py is visible.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_real  # noqa: E402


def best(fn, repeats: int) -> float:
    fn()
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return min(t)


def measure(X, px, K, d, reps):
    """(n, cv2 time, sospnp.cv time, ratio, native solve + LM time, the Python layer)."""
    import cv2
    import sospnp._core as core
    import sospnp.cv as scv
    from sospnp.options import DEFAULT

    X = np.ascontiguousarray(X, np.float64)
    px = np.ascontiguousarray(px, np.float64)
    t_cv = best(lambda: cv2.solvePnP(X, px, K, d), reps)
    t_sos = best(lambda: scv.solvePnP(X, px, K, d), reps)
    native = scv._camera(K, d)._native

    def core_only():
        b = native.to_bearings(px)
        r = core.solve(X, b, None, None, DEFAULT._native)
        core.refine_lm(X, px, native, r.R, r.t, "none", 1.0, 100)

    t_core = best(core_only, reps)
    return len(X), t_cv, t_sos, t_sos / t_cv, t_core, t_sos - t_core


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=None)
    a = ap.parse_args()
    import cv2

    reps = a.repeats or (20 if a.quick else 60)
    views = 3 if a.quick else 10
    rng = np.random.default_rng(0)
    sets = {
        "boards": (
            bench_real.Cam("opencv", **bench_real.WEBCAM),
            lambda cam: bench_real.board_views(rng, cam, views),
        ),
        "sfm": (
            bench_real.Cam("opencv", **bench_real.SFM, size=(1600, 1200)),
            lambda cam: bench_real.sfm_images(rng, cam, 3 * views),
        ),
    }
    print(f"cv2 {cv2.__version__}; best of {reps} calls per instance; median over instances")
    print(
        f"{'set':8s} {'n':>9s} {'cv2 [us]':>9s} {'sospnp [us]':>12s} {'ratio':>6s} "
        f"{'native [us]':>12s} {'python layer [us]':>18s}"
    )
    for name, (cam, make) in sets.items():
        r = np.array([measure(X, px, cam.K, cam.dist, reps) for _, X, px, _, _, _ in make(cam)])
        med = np.median(r, axis=0)
        print(
            f"{name:8s} {int(r[:, 0].min()):>4d}-{int(r[:, 0].max()):<4d} {med[1] * 1e6:9.1f} "
            f"{med[2] * 1e6:12.1f} {med[3]:6.2f} {med[4] * 1e6:12.1f} {med[5] * 1e6:18.1f}"
        )


if __name__ == "__main__":
    main()
