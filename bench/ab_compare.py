#!/usr/bin/env python
"""Same-run A/B timing of two sospnp installations (before and after a change).

    python bench/ab_compare.py --python-b OLD/.venv/bin/python [--rounds 7] [--write]

A is this interpreter's sospnp (``--python-a`` to choose another), B the other one, each in a
persistent worker process. Each round times every case in A, then B, then B, then A (ABBA,
within milliseconds: a load that drifts weighs on both sides alike), each time as the best of
``--repeats`` calls on fixed seeded scenes, so machine noise only ever makes a case slower. The
table gives, per case, the median over rounds of the best times and the ratio A / B (< 1: A
faster). Cases: bench_core's scene (central camera, pixels through K) at n = 10, 100, 1000 and
through bearings at n = 100; a realistic camera (OpenCV distortion, n = 200); a four-camera rig
(generalized solve, n = 100); LO-RANSAC on 200 matches with 30% outliers. Only API calls
present in both installations are used. ``--write`` saves bench/results/ab_compare.md, with
``--label-a`` / ``--label-b`` (what A and B are; default: the interpreters' paths).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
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


def worker() -> None:
    """A persistent worker: reads ``case repeats`` lines on stdin, answers each with the best
    time (seconds) of ``repeats`` calls of that case on stdout."""
    cases = _cases()
    for fn in cases.values():
        fn()  # warm-up (first-call costs: imports, caches)
    print("ready", flush=True)
    for line in sys.stdin:
        name, repeats = line.split()
        fn = cases[name]
        best = float("inf")
        for _ in range(int(repeats)):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        print(json.dumps(best), flush=True)


class Worker:
    """One persistent worker process of an installation (its own interpreter, no PYTHONPATH)."""

    def __init__(self, python: str) -> None:
        env = dict(os.environ, PYTHONPATH="")
        self.python = python
        self.p = subprocess.Popen(
            [python, str(Path(__file__).resolve()), "--worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=HERE.parent,
        )
        if self._line() != "ready":
            raise SystemExit(f"worker {python} failed to start")

    def _line(self) -> str:
        assert self.p.stdout is not None
        line = self.p.stdout.readline()
        if not line:
            raise SystemExit(f"worker {self.python} exited (code {self.p.wait()})")
        return line.strip()

    def best(self, case: str, repeats: int) -> float:
        assert self.p.stdin is not None
        self.p.stdin.write(f"{case} {repeats}\n")
        self.p.stdin.flush()
        return float(self._line())

    def close(self) -> None:
        assert self.p.stdin is not None
        self.p.stdin.close()
        self.p.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python-a", default=sys.executable)
    ap.add_argument("--python-b", required="--worker" not in sys.argv)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--label-a", help="what A is, for the written text")
    ap.add_argument("--label-b", help="what B is, for the written text")
    args = ap.parse_args()
    if args.worker:
        worker()
        return
    load0 = os.getloadavg()[0]
    wa, wb = Worker(args.python_a), Worker(args.python_b)
    a: dict[str, list[float]] = {c: [] for c in CASES}
    b: dict[str, list[float]] = {c: [] for c in CASES}
    for r in range(args.rounds):
        for c in CASES:
            for side, w in (("a", wa), ("b", wb), ("b", wb), ("a", wa)):
                (a if side == "a" else b)[c].append(w.best(c, args.repeats))
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    wa.close()
    wb.close()
    la = args.label_a or f"`{args.python_a}`"
    lb = args.label_b or f"`{args.python_b}`"
    lines = [
        "# A/B timing: two sospnp installations in the same run",
        "",
        f"Command: `python bench/ab_compare.py --python-b B --rounds {args.rounds} "
        f"--repeats {args.repeats}`; A: {la}, B: {lb}; {os.cpu_count()} logical CPUs "
        f"({platform.processor() or platform.machine()}); load average at the start: "
        f"{load0:.1f}, at the end: {os.getloadavg()[0]:.1f}. Each case: persistent workers, "
        f"ABBA per round, the best of {args.repeats} calls per turn, the median over "
        f"{2 * args.rounds} turns per side.",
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
