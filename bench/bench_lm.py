#!/usr/bin/env python
"""The LM's share of sospnp.cv.solvePnP (certified start + LM) against cv2.solvePnP(ITERATIVE).

    python bench/bench_lm.py            # boards and SfM images of bench_real.py (a few seconds)
    python bench/bench_lm.py --quick

Inputs: bench_real.py's chessboards (webcam, strong OpenCV distortion) and SfM-like images
(50-400 points, radial camera). Per instance, the best of --repeats calls of
cv2.solvePnP(SOLVEPNP_ITERATIVE), sospnp.cv.solvePnP (default flags: certified start + LM),
sospnp.solve_pnp alone and the LM alone from the certified start; medians over instances, and
the median per-instance ratio sospnp.cv.solvePnP / cv2 (< 1: sospnp faster), all in one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_real as B  # noqa: E402


def best_us(fn, repeats):
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        best = min(best, time.perf_counter_ns() - t0)
    return best / 1e3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--write", action="store_true", help="save bench/results/lm.md")
    args = ap.parse_args(argv)
    import cv2
    import sospnp
    import sospnp.cv as scv
    from sospnp import _core

    rng = np.random.default_rng(1)
    views, images = (2, 4) if args.quick else (5, 12)
    sets = [
        ("boards", B.Cam("opencv", **B.WEBCAM), lambda c: B.board_views(rng, c, views)),
        (
            "sfm",
            B.Cam("opencv", **B.SFM, size=(1600, 1200)),
            lambda c: B.sfm_images(rng, c, images),
        ),
    ]
    lines = [
        "# The OpenCV drop-in's default (certified start + LM) vs cv2 ITERATIVE",
        "",
        f"Command: `python bench/bench_lm.py{' --quick' if args.quick else ''} "
        f"--repeats {args.repeats}`; cv2 {cv2.__version__}; best of {args.repeats} calls per "
        "instance, median over instances; real-like boards (webcam, OpenCV distortion) and "
        f"SfM images (1600x1200); load average {os.getloadavg()[0]:.1f}.",
        "",
        "| set | n (median) | cv2 ITERATIVE us | sospnp.cv.solvePnP us | solve_pnp us | "
        "LM us | LM iterations | ratio cv.solvePnP / cv2 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines))
    for label, cam, make in sets:
        rows = []
        K, dist, sc = cam.K, cam.dist, cam.sos
        for _name, X, px, _R, _t, _ in make(cam):
            tc = best_us(
                lambda X=X, px=px, K=K, dist=dist: cv2.solvePnP(
                    X, px, K, dist, flags=cv2.SOLVEPNP_ITERATIVE
                ),
                args.repeats,
            )
            ts = best_us(
                lambda X=X, px=px, K=K, dist=dist: scv.solvePnP(X, px, K, dist), args.repeats
            )
            t0 = best_us(lambda X=X, px=px, sc=sc: sospnp.solve_pnp(X, px, camera=sc), args.repeats)
            r = sospnp.solve_pnp(X, px, camera=cam.sos)
            native = cam.sos._native

            def lm(r=r, X=X, px=px, native=native):
                return _core.refine_lm(X, px, native, r.R, r.t, "none", 1.0, 100)

            tl = best_us(lm, args.repeats)
            rows.append((len(X), tc, ts, t0, tl, lm().iterations, ts / tc))
        a = np.array(rows)
        med = np.median(a, 0)
        lines.append(
            f"| {label} | {med[0]:.0f} | {med[1]:.1f} | {med[2]:.1f} | {med[3]:.1f} | "
            f"{med[4]:.1f} | {med[5]:.0f} | {med[6]:.2f} |"
        )
        print(lines[-1])
    if args.write:
        (Path(__file__).resolve().parent / "results" / "lm.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
