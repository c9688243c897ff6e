"""The per-point kernels on each SIMD copy this CPU has (portable, AVX2, AVX-512), in ns per point,
and whether the copies give the same bits (src/simd/dispatch.h; docs/platforms.md).

    python bench/bench_simd.py [--n 10000] [--repeats R] [--out FILE.md]

Each copy is selected with the test hooks ``sospnp._core._set_simd_limit`` and
``sospnp._bench.set_simd_limit`` (the two extension modules link their own copy of the library,
so each has its own cap). Rows:

* undistortion (pixels -> unit bearings, ``CameraNative.time_to_bearings``, the best of R runs)
  of n uniform pixels over 1280 x 960 for three models;
* the cost pass of a solve (``solve_pnp``, method "relaxation", bearings) and of a rig's solve
  (``solve_generalized_pnp``): the marginal time per point, (t(n) - t(100)) / (n - 100), of the
  C++ loop ``sospnp._bench`` times (the best of R runs), so the fixed SDP part cancels.

Bits: each copy's bearings, and the pose and cost of one solve, against the portable copy's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import sospnp
from sospnp import _bench, _core

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

CAMERAS = {
    "pinhole": ("pinhole", []),
    "opencv 5": ("opencv", [-0.28, 0.09, 1.2e-3, -8e-4, -0.012]),
    "fisheye": ("fisheye", [0.06, -0.015, 0.004, -0.0008]),
}


def levels() -> list[tuple[int, str]]:
    """The copies this build and CPU have: (limit, name), widest first."""
    out, seen = [], set()
    for limit in (2, 1, 0):
        prev = _core._set_simd_limit(limit)
        name = _core._simd_name()
        _core._set_simd_limit(prev)
        if name not in seen:
            seen.add(name)
            out.append((limit, name))
    return out


def use(limit: int) -> None:
    _core._set_simd_limit(limit)
    _bench.set_simd_limit(limit)


def scene(n: int, seed: int):
    inst = common.bench_core_instance(n, np.random.default_rng(seed))
    return np.ascontiguousarray(inst.points3d), np.ascontiguousarray(inst.bearings)


def rig_scene(n: int, seed: int):
    """A rig's rays: origins C in a 0.6 m cube, bearings U, points X_cam = C + d U (d in [4, 8]),
    world points X = R^T (X_cam - t) for a random pose."""
    rng = np.random.default_rng(seed)
    C = rng.uniform(-0.3, 0.3, (n, 3))
    U = np.c_[rng.uniform(-0.4, 0.4, (n, 2)), np.ones(n)]
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    R, t = common.random_rotation(rng), rng.uniform(-1, 1, 3)
    X = (C + rng.uniform(4, 8, (n, 1)) * U - t) @ R
    return tuple(np.ascontiguousarray(v) for v in (X, U, C))


def per_point_ns(loop, n: int, repeats: int) -> float:
    """Marginal ns per point of a native solve loop: (t(n) - t(100)) / (n - 100)."""
    t = [min(loop(m, max(1, repeats // 4)) for _ in range(4)) for m in (100, n)]
    return (t[1] - t[0]) / (n - 100) * 1e9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    n, reps = a.n, a.repeats
    px = np.random.default_rng(n).uniform([0, 0], [1280, 960], size=(n, 2))
    cams = {
        k: sospnp.Camera(m, fx=900.0, fy=910.0, cx=645.3, cy=478.9, dist=d)
        for k, (m, d) in CAMERAS.items()
    }
    data = {m: scene(m, 1) for m in (100, n)}
    rigs = {m: rig_scene(m, 2) for m in (100, n)}

    def cost_loop(m, r):
        return _bench.bench_solve_loop(data[m][0], data[m][1], r)

    def rig_loop(m, r):
        return _bench.bench_generalized_loop(*rigs[m], r, method="relaxation")

    found = levels()
    cols = [name for _, name in found]
    rows: dict[str, list[str]] = {}
    ref_bits: dict[str, bytes] = {}
    ref_vals: dict[str, np.ndarray] = {}
    solves: dict[str, bytes] = {}
    same: dict[str, list[str]] = {}
    for limit, name in found[::-1]:  # portable first: the reference bits
        use(limit)
        assert _core._simd_name() == name and _bench.simd_name() == name
        for key, cam in cams.items():
            ns = cam._native.time_to_bearings(px, reps)
            rows.setdefault(f"undistort, {key}", []).append(f"{ns:.1f}")
            bits = cam.pixels_to_bearings(px).tobytes()
            ref = ref_bits.setdefault(f"bearings {key}", bits)
            same.setdefault(f"bearings ({key})", []).append("same" if bits == ref else "differ")
        rows.setdefault("cost pass of solve_pnp", []).append(
            f"{per_point_ns(cost_loop, n, reps):.1f}"
        )
        rows.setdefault("cost pass of solve_generalized_pnp", []).append(
            f"{per_point_ns(rig_loop, n, reps):.1f}"
        )
        res = sospnp.solve_pnp(data[n][0], bearings=data[n][1], method="relaxation")
        vals = np.r_[res.R.ravel(), res.t, res.cost, res.lower_bound]
        ref = ref_vals.setdefault("solve", vals)
        rel = float(np.max(np.abs(vals - ref) / np.maximum(np.abs(ref), 1e-300)))
        same.setdefault("solve_pnp: R, t, cost, bound", []).append(
            "same" if vals.tobytes() == ref.tobytes() else f"differ (max rel {rel:.0e})"
        )
        solves[name] = vals.tobytes()
    use(2)
    # columns in the order found (widest first); the loop ran portable first
    rows = {k: v[::-1] for k, v in rows.items()}
    same = {k: v[::-1] for k, v in same.items()}
    if "avx2" in solves:  # the two AVX copies (both with FMA) against each other
        same["solve_pnp vs the avx2 copy"] = [
            "same" if solves[c] == solves["avx2"] else "differ" for c in cols
        ]
    lines = [
        f"# SIMD copies, n = {n}",
        "",
        f"`python bench/bench_simd.py --n {n} --repeats {reps}` on {common.cpu_model()} "
        f"(load {common.loadavg()}); ns per point, the best of the runs.",
        "",
        "| kernel | " + " | ".join(f"{c} ns/pt" for c in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    lines += [f"| {k} | " + " | ".join(v) + " |" for k, v in rows.items()]
    lines += [
        "",
        "| bits vs the portable copy | " + " | ".join(cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    lines += [f"| {k} | " + " | ".join(v) + " |" for k, v in same.items()]
    print("\n".join(lines))
    if a.out:
        Path(a.out).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
