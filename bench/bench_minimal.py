"""The minimal solvers of points and lines (P3P, P2P1L, P1P2L, P3L) in a native loop: time per
sample, poses per sample, and the share of exact samples whose true pose is among them.

    python bench/bench_minimal.py [--samples 2000] [--repeats 5] [--only P3L] [--misses N] [--write]

Samples: a random pose (uniform rotation); the items in the camera-frame box [-2, 2] x
[-1.5, 1.5] x [4, 8] (points, and each line's two 3D points), exact bearings and plane
normals ("exact"); "random": the same 3D items with uniformly random unit bearings and normals
(what an outlier sample looks like to the solver). Time: sospnp._bench.bench_minimal_loop, the
C++ solver over all samples in a loop, the best of --repeats passes, divided by --samples. True
pose found: some returned pose with |R - R_true| < 1e-6 and |t - t_true| < 1e-6 (Frobenius,
Euclidean). Rows "(generic core)": the same samples' six plane equations by the generic core
(geometry/plane_constraints.cc; `_minimal_pnpl(..., generic=True)`), the fallback and oracle of
the mixes' own solvers. --only: the rows of one solver. --misses N: instead of the table, on N
exact samples of each mix with a line (seed 2028), the count whose true pose the mix's solver
misses, the generic core misses, and both miss. --write stores bench/results/minimal.md.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

NAMES = {3: "P3P", 2: "P2P1L", 1: "P1P2L", 0: "P3L"}
# mixes whose six plane equations the generic core also solves (its own rows: "... (generic core)")
GENERIC = (2, 1, 0)
BOX = (np.array([-2.0, -1.5, 4.0]), np.array([2.0, 1.5, 8.0]))


def unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def samples(rng, k, count, exact=True):
    """count samples of k points and 3 - k lines: world arrays and the true poses."""
    Rs = [common.random_rotation(rng) for _ in range(count)]
    ts = rng.uniform(-1, 1, (count, 3))
    Xc = rng.uniform(*BOX, (count, k, 3))
    Lc = rng.uniform(*BOX, (count, 3 - k, 2, 3))
    U = unit(Xc) if exact else unit(rng.normal(size=Xc.shape))
    N = unit(np.cross(Lc[:, :, 0], Lc[:, :, 1]))
    if not exact:
        N = unit(rng.normal(size=N.shape))
    # world = R^T (camera - t)
    X = np.stack([(Xc[s] - ts[s]) @ Rs[s] for s in range(count)])
    L = np.stack([(Lc[s] - ts[s]) @ Rs[s] for s in range(count)])
    return X, U, L, N, Rs, ts


def row(sospnp, k, n, repeats, seed, generic=False):
    from sospnp import _bench

    out = {}
    rng = np.random.default_rng([seed, k])  # the same samples for a mix's two rows
    for exact in (True, False):
        X, U, L, N, Rs, ts = samples(rng, k, n, exact)
        c = np.ascontiguousarray
        args = (c(X.reshape(-1, 3)), c(U.reshape(-1, 3)), c(L.reshape(-1, 3)), c(N.reshape(-1, 3)))
        if k == 0:
            args = (np.zeros((0, 3)), np.zeros((0, 3)), *args[2:])
        if k == 3:
            args = (*args[:2], np.zeros((0, 3)), np.zeros((0, 3)))
        t = min(_bench.bench_minimal_loop(*args, k, 1, generic) for _ in range(repeats))
        found, poses = 0, 0
        for s in range(n):
            if k == 3:
                sols = [(p[0], p[1]) for p in sospnp._core.p3p(c(X[s]), c(U[s]))]
            else:
                sols = sospnp._core._minimal_pnpl(
                    c(X[s]), c(U[s]), c(L[s]), c(N[s]), generic=generic
                )
            poses += len(sols)
            found += any(
                np.linalg.norm(R - Rs[s]) < 1e-6 and np.linalg.norm(tt - ts[s]) < 1e-6
                for R, tt in sols
            )
        out[exact] = (1e6 * t, poses / n, found / n)
    name = NAMES[k] + (" (generic core)" if generic else "")
    return (
        f"| {name} | {out[True][0]:.2f} | {out[False][0]:.2f} | {out[True][1]:.2f} | "
        f"{out[False][1]:.2f} | {out[True][2]:.4f} |"
    )


def misses(sospnp, k, n):
    """Exact samples (n, in chunks) whose true pose the mix's solver / the generic core miss."""
    c = np.ascontiguousarray
    rng = np.random.default_rng([2028, k])
    miss = np.zeros(3, dtype=int)  # solver, generic core, both
    for start in range(0, n, 10000):
        X, U, L, N, Rs, ts = samples(rng, k, min(10000, n - start))
        for s in range(len(Rs)):
            lost = [
                not any(
                    np.linalg.norm(R - Rs[s]) < 1e-6 and np.linalg.norm(tt - ts[s]) < 1e-6
                    for R, tt in sospnp._core._minimal_pnpl(
                        c(X[s]), c(U[s]), c(L[s]), c(N[s]), generic=g
                    )
                )
                for g in (False, True)
            ]
            miss += [lost[0], lost[1], lost[0] and lost[1]]
    return (
        f"{NAMES[k]}: {n} exact samples, true pose missed by its solver {miss[0]}, "
        f"by the generic core {miss[1]}, by both {miss[2]}"
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", choices=sorted(NAMES.values()))
    ap.add_argument("--misses", type=int, default=0, metavar="N")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    import sospnp

    if a.misses:
        for k in GENERIC:
            if a.only in (None, NAMES[k]):
                print(misses(sospnp, k, a.misses))
        return
    rows = [
        "| solver | us per sample (exact) | us per sample (random) | poses (exact) "
        "| poses (random) | true pose found (exact) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for k in (3, 2, 1, 0):
        if a.only in (None, NAMES[k]):
            rows.append(row(sospnp, k, a.samples, a.repeats, 7))
            if k in GENERIC:
                rows.append(row(sospnp, k, a.samples, a.repeats, 7, generic=True))
    table = "\n".join(rows)
    print(table)
    if a.write:
        head = (
            "# Minimal solvers of points and lines\n\n"
            f"`python bench/bench_minimal.py --samples {a.samples} --repeats {a.repeats} --write`"
            " on "
            f"{platform.machine()} ({common.loadavg()}), sospnp {sospnp.__version__}; samples and "
            "timing: bench/bench_minimal.py's docstring.\n\n"
        )
        out = Path(__file__).resolve().parent / "results" / "minimal.md"
        out.write_text(head + table + "\n")


if __name__ == "__main__":
    main()
