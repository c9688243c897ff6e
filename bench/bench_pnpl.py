"""Points and lines (sospnp.solve_pnpl) against points alone (sospnp.solve_pnp) with the same
number of residual blocks (a point or a line each), and the certified share.

    python bench/bench_pnpl.py [--scenes 200] [--repeats 20] [--timed 20] [--write]

Scenes: a random pose; points and segment ends uniform in the camera-frame box [-2, 2] x
[-1.5, 1.5] x [4, 8]; f = 800 px; Gaussian pixel noise (1 px) on the points' pixels and the
segments' end pixels. Both solves take bearings (and plane normals for the lines), so that the
times compare the solvers, not the camera model; a time is the median over --repeats passes of
the wall time of one pass of Python calls over --timed scenes, divided by --timed; solve_pnp
gets its own scenes with n + m points. --write stores bench/results/pnpl.md.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import sospnp  # noqa: E402

F = common.F


def box(rng, k):
    return np.column_stack([rng.uniform(-2, 2, k), rng.uniform(-1.5, 1.5, k), rng.uniform(4, 8, k)])


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def observe(rng, xc, noise):
    """Bearings of the camera-frame points xc (..., 3) through noisy pixels."""
    px = F * xc[..., :2] / xc[..., 2:] + noise * rng.standard_normal(xc.shape[:-1] + (2,))
    return unit(np.concatenate([px / F, np.ones(px.shape[:-1] + (1,))], axis=-1))


def scene(rng, n, m, noise=1.0):
    R, t = common.random_rotation(rng), rng.standard_normal(3)
    xc, ends = box(rng, n), np.stack([box(rng, m), box(rng, m)], axis=1)
    X, L = (xc - t) @ R, (ends - t) @ R
    b = observe(rng, ends, noise)
    N = unit(np.cross(b[:, 0], b[:, 1])) if m else np.zeros((0, 3))
    return X, observe(rng, xc, noise), L, N


def median_us(fn, repeats):
    return float(np.median(common.time_calls(fn, repeats))) / 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200, help="scenes per mix for the share")
    ap.add_argument("--repeats", type=int, default=20, help="timed passes over the scenes")
    ap.add_argument("--timed", type=int, default=20, help="scenes per row in the timing")
    ap.add_argument("--write", action="store_true", help="store bench/results/pnpl.md")
    a = ap.parse_args(argv)
    mixes = [(0, 4), (0, 10), (0, 20), (2, 2), (5, 5), (10, 10), (50, 50)]
    rows = [
        "| points + lines | blocks | solve_pnpl (us) | solve_pnp, same blocks (us) | ratio "
        "| certified (PnPL) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for n, m in mixes:
        rng = np.random.default_rng(1000 + 10 * n + m)
        mixed = [scene(rng, n, m) for _ in range(a.timed)]
        points = [scene(rng, n + m, 0) for _ in range(a.timed)]

        def pnpl(mixed=mixed):
            for X, U, L, N in mixed:
                sospnp.solve_pnpl(X, None, L, None, bearings=U, line_normals=N)

        def pnp(points=points):
            for X, U, _, _ in points:
                sospnp.solve_pnp(X, bearings=U)

        t_pl = median_us(pnpl, a.repeats) / a.timed
        t_p = median_us(pnp, a.repeats) / a.timed
        cert = 0
        for _ in range(a.scenes):
            Xs, Us, Ls, Ns = scene(rng, n, m)
            cert += sospnp.solve_pnpl(Xs, None, Ls, None, bearings=Us, line_normals=Ns).certified
        rows.append(
            f"| {n} + {m} | {n + m} | {t_pl:.1f} | {t_p:.1f} | {t_pl / t_p:.2f} "
            f"| {cert}/{a.scenes} |"
        )
    table = "\n".join(rows)
    print(table)
    if a.write:
        out = Path(__file__).resolve().parent / "results" / "pnpl.md"
        cmd = "python bench/bench_pnpl.py " + " ".join(argv if argv is not None else sys.argv[1:])
        cpu = platform.processor() or platform.machine()
        out.write_text(
            f"# Points and lines\n\n`{cmd.strip()}` on {cpu}, sospnp "
            f"{sospnp.__version__}; scenes and timing: bench/bench_pnpl.py's "
            f"docstring.\n\n{table}\n"
        )
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
