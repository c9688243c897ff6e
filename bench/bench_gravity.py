"""The gravity prior (sospnp.GravityPrior, docs/gravity.md): rotation and translation errors of
solve_pnp with and without the prior, the certified share and the time of one solve.

    python bench/bench_gravity.py [--scenes 200] [--write]

Scenes: a random pose; n points uniform in the camera-frame box [-2, 2] x [-1.5, 1.5] x [4, 8];
f = 800 px, 1 px Gaussian pixel noise; a random world vertical g_w, and g_c = R g_w turned by
sigma_g (0.5 or 2 degrees) about a random axis orthogonal to it. The prior's weight is the one
of docs/gravity.md, (d sigma_px / (f sigma_g))^2 with d = 6 (the box's mean depth). Errors:
medians over the scenes of the rotation error (deg) and of |t - t_true|; time: the median wall
time of one Python call. --write stores bench/results/gravity.md.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sospnp  # noqa: E402

F, SIGMA_PX, DEPTH = 800.0, 1.0, 6.0
K = np.array([[F, 0, 320], [0, F, 240], [0, 0, 1]])


def rotation(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def scene(rng, n, sigma_g_deg):
    R, t = rotation(rng.normal(size=4)), rng.uniform(-1, 1, 3)
    xc = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(4, 8, n)])
    X = (xc - t) @ R
    px = xc[:, :2] / xc[:, 2:] * F + K[:2, 2] + rng.normal(scale=SIGMA_PX, size=(n, 2))
    gw = rng.normal(size=3)
    gw /= np.linalg.norm(gw)
    gc = R @ gw
    axis = np.cross(gc, rng.normal(size=3))
    axis /= np.linalg.norm(axis)
    a = np.deg2rad(sigma_g_deg)
    gc = gc * np.cos(a) + np.cross(axis, gc) * np.sin(a)  # axis orthogonal to gc
    weight = (DEPTH * SIGMA_PX / (F * a)) ** 2
    return X, px, R, t, sospnp.GravityPrior(gw, gc, weight)


def rot_err_deg(Ra, Rb):
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def run(n, sigma_g, scenes, seed):
    rng = np.random.default_rng(seed)
    rows = {"none": [], "prior": []}
    for _ in range(scenes):
        X, px, R, t, g = scene(rng, n, sigma_g)
        for name, prior in (("none", None), ("prior", g)):
            t0 = time.perf_counter()
            res = sospnp.solve_pnp(X, px, K, gravity=prior)
            dt = time.perf_counter() - t0
            rows[name].append(
                (rot_err_deg(res.R, R), float(np.linalg.norm(res.t - t)), res.certified, dt)
            )
    out = {}
    for name, r in rows.items():
        a = np.array(r, dtype=float)
        out[name] = (np.median(a[:, 0]), np.median(a[:, 1]), a[:, 2].mean(), np.median(a[:, 3]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    lines = [
        "# Gravity prior: solve_pnp with and without it",
        "",
        f"`python bench/bench_gravity.py --scenes {args.scenes}` (sospnp {sospnp.__version__}, "
        f"{platform.machine()}, Python {platform.python_version()}). 1 px noise, f = 800 px; "
        "weight (d sigma_px / (f sigma_g))^2, d = 6. Medians over the scenes.",
        "",
        "| n | sigma_g (deg) | rot. err. none / prior (deg) | t err. none / prior | "
        "certified none / prior | time none / prior (ms) |",
        "|---|---|---|---|---|---|",
    ]
    for n in (3, 4, 6, 10, 30):
        for sigma_g in (0.5, 2.0):
            r = run(n, sigma_g, args.scenes, seed=1000 * n + int(10 * sigma_g))
            a, b = r["none"], r["prior"]
            lines.append(
                f"| {n} | {sigma_g:g} | {a[0]:.3f} / {b[0]:.3f} | {a[1]:.4f} / {b[1]:.4f} | "
                f"{100 * a[2]:.1f}% / {100 * b[2]:.1f}% | {1e3 * a[3]:.3f} / {1e3 * b[3]:.3f} |"
            )
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if args.write:
        out = Path(__file__).resolve().parent / "results" / "gravity.md"
        out.write_text(text)
        print(f"wrote {out}")
    else:
        print(text)


if __name__ == "__main__":
    main()
