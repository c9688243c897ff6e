#!/usr/bin/env python
"""Same-run A/B timing of two sospnp installations (before and after a change).

    python bench/ab_compare.py --python-b OLD/.venv/bin/python [--rounds 7] [--write]

A is this interpreter's sospnp (``--python-a`` to choose another), B the other one. Each round
runs a worker in A, then in B, then B, then A (ABBA: a load that drifts during a round weighs on
both sides alike); each worker times every case as the best of several calls on fixed seeded
scenes, so machine noise only ever makes a case slower. The table gives, per case, the median
over rounds of the best times and the ratio A / B (< 1: A faster). Cases: bench_core's scene
(central camera, pixels through K) at n = 10, 100, 1000 and through bearings at n = 100; a
realistic camera (OpenCV distortion, n = 200); a four-camera rig (generalized solve, n = 100);
LO-RANSAC on 200 matches with 30% outliers. Only API calls present in both installations are
used. ``--write`` saves bench/results/ab_compare.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

CASES = [
    "core_K_n10",
    "core_K_n100",
    "core_K_n1000",
    "core_bearings_n100",
    "opencv_n200",
    "rig4_n100",
    "ransac_n200",
]


def _scene(rng, n, noise_px=1.0):
    import numpy as np

    sys.path.insert(0, str(HERE))
    import common

    inst = common.bench_core_instance(n, rng, noise_px)
    return np.asarray(inst.points3d), np.asarray(inst.points2d)


def _cases() -> dict:
    """name -> a zero-argument callable that solves the case once."""
    import numpy as np
    import sospnp

    sys.path.insert(0, str(HERE))
    import common

    K = common.K_MAT
    out = {}
    for n in (10, 100, 1000):
        X, px = _scene(np.random.default_rng(n), n)
        out[f"core_K_n{n}"] = lambda X=X, px=px: sospnp.solve_pnp(X, px, K)
    X, px = _scene(np.random.default_rng(7), 100)
    U = common.bearings_from_pixels(px, K)
    out["core_bearings_n100"] = lambda: sospnp.solve_pnp(X, bearings=U)
    rng = np.random.default_rng(11)
    X2 = rng.uniform([-2, -2, 4], [2, 2, 8], (200, 3))  # camera frame = world frame
    dist = [-0.2, 0.05, 0.001, -0.001, 0.0]
    cam = sospnp.Camera.from_K(K, dist)
    px2 = np.asarray(cam.project(X2)) + rng.normal(0, 0.5, (200, 2))
    out["opencv_n200"] = lambda: sospnp.solve_pnp(X2, px2, camera=cam)
    # a rig of four cameras 0.5 apart looking along +z: rays in the rig frame
    rng = np.random.default_rng(13)
    Xr = rng.uniform(-2, 2, (100, 3)) + [0, 0, 8]
    C = np.repeat(np.array([[0.5, 0, 0], [-0.5, 0, 0], [0, 0.5, 0], [0, -0.5, 0]]), 25, axis=0)
    Ur = Xr - C + rng.normal(0, 1e-3, (100, 3))
    out["rig4_n100"] = lambda: sospnp.solve_generalized_pnp(Xr, Ur, C)
    Xo, pxo, Ko, _, _ = common.outlier_scene(np.random.default_rng(17), 200, 0.3)
    out["ransac_n200"] = lambda: sospnp.estimate_pose_ransac(Xo, pxo, Ko, seed=0)
    return out


def worker(repeats: int) -> None:
    cases = _cases()
    times = {}
    for name in CASES:
        fn = cases[name]
        fn()  # warm-up (first-call costs: imports, caches)
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        times[name] = best
    print(json.dumps(times))


def run(python: str, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH="")
    p = subprocess.run(
        [python, str(Path(__file__).resolve()), "--worker", "--repeats", str(repeats)],
        capture_output=True,
        text=True,
        env=env,
        cwd=HERE.parent,
    )
    if p.returncode != 0:
        raise SystemExit(f"worker {python} failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python-a", default=sys.executable)
    ap.add_argument("--python-b", required="--worker" not in sys.argv)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    if args.worker:
        worker(args.repeats)
        return
    a: dict[str, list[float]] = {c: [] for c in CASES}
    b: dict[str, list[float]] = {c: [] for c in CASES}
    for r in range(args.rounds):
        for side, py in (
            ("a", args.python_a),
            ("b", args.python_b),
            ("b", args.python_b),
            ("a", args.python_a),
        ):
            t = run(py, args.repeats)
            for c in CASES:
                (a if side == "a" else b)[c].append(t[c])
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    lines = [
        "# A/B timing: two sospnp installations in the same run",
        "",
        f"Command: `python bench/ab_compare.py --python-b B --rounds {args.rounds} "
        f"--repeats {args.repeats}`; A: `{args.python_a}`, B: `{args.python_b}`; "
        f"load average at the end: {os.getloadavg()[0]:.1f}.",
        "",
        "| case | A (us) | B (us) | A / B |",
        "| --- | --- | --- | --- |",
    ]
    for c in CASES:
        ma, mb = statistics.median(a[c]), statistics.median(b[c])
        lines.append(f"| {c} | {ma * 1e6:.1f} | {mb * 1e6:.1f} | {ma / mb:.3f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "ab_compare.md").write_text(text)


if __name__ == "__main__":
    main()
