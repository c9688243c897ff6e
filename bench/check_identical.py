#!/usr/bin/env python
"""Bit-identity check of sospnp's results across a change that must not alter behaviour.

    python bench/check_identical.py --write before.npz     # with the old build installed
    python bench/check_identical.py --compare before.npz   # with the new build: exit 1 on any
                                                           # difference, listing the first ones

Every result field (pose, cost, bounds, gap, gamma, status, iteration counts, all minima) of
every solve below is stored and compared bit for bit (NaN equal to NaN). The solves cover the
benchmark instances (bench_core's scene at n = 10, 100, 1000 through K and through bearings),
the accuracy benchmark's scenes (ordinary, planar, quasi-singular, n = 4..50, 0-5 px), every
method (auto, relaxation, slices, lasserre, the paper's interior-point path), the non-tight
and behind-camera fixtures, the camera models (opencv, fisheye), LO-RANSAC on the shipped real
matches, Levenberg-Marquardt refinement, the batch solver, and rigs (generalized solve,
Rig.solve, the rig batch and LO-RANSAC).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import common as scenes  # noqa: E402

FIELDS = (
    "R",
    "t",
    "q",
    "cost",
    "lower_bound",
    "upper_bound",
    "gap",
    "rel_gap",
    "gamma",
    "slice_bound",
    "cost_scale",
    "certified",
    "status",
    "iterations",
    "slice_iterations",
    "n_slices",
    "n_positive_depth",
)


def record(out: dict, key: str, res) -> None:
    for f in FIELDS:
        if hasattr(res, f):
            v = getattr(res, f)
            out[f"{key}.{f}"] = np.array(v if not isinstance(v, str) else v.encode())
    sols = getattr(res, "solutions", None)
    if sols is not None:
        out[f"{key}.solutions"] = np.array([[*s.q, s.cost, s.n_positive_depth] for s in sols])


def collect() -> dict:
    import sospnp

    out: dict = {}
    rng = np.random.default_rng(20261217)
    K = scenes.K_MAT
    for n in (10, 100, 1000):
        for i in range(4):
            inst = scenes.core_instance(n, rng)
            record(out, f"core{n}.{i}.K", sospnp.solve_pnp(inst.points3d, inst.points2d, K))
            record(out, f"core{n}.{i}.b", sospnp.solve_pnp(inst.points3d, bearings=inst.bearings))
    for scene in ("ordinary", "planar", "quasi_singular"):
        for n in (4, 5, 6, 8, 12, 50):
            for noise in (0.0, 1.0, 5.0):
                for i in range(3):
                    inst = scenes.accuracy_instance(scene, n, noise, rng)
                    key = f"{scene}.{n}.{noise}.{i}"
                    for method in ("auto", "relaxation", "slices"):
                        res = sospnp.solve_pnp(inst.points3d, bearings=inst.bearings, method=method)
                        record(out, f"{key}.{method}", res)
                    if i == 0:
                        record(
                            out,
                            f"{key}.lasserre",
                            sospnp.solve_pnp(
                                inst.points3d, bearings=inst.bearings, method="lasserre"
                            ),
                        )
                        record(
                            out,
                            f"{key}.paper",
                            sospnp.solve_pnp(
                                inst.points3d, bearings=inst.bearings, fast_certificate=False
                            ),
                        )
                        record(out, f"{key}.K", sospnp.solve_pnp(inst.points3d, inst.points2d, K))
    data = json.loads((ROOT / "tests/python/data/nontight.json").read_text())
    for j, d in enumerate(data["instances"]):
        X, U = np.array(d["points3d"]), np.array(d["bearings"])
        for method in ("auto", "relaxation", "slices"):
            record(out, f"nontight{j}.{method}", sospnp.solve_pnp(X, bearings=U, method=method))
    d = json.loads((ROOT / "tests/python/data/behind_camera_quasi_n4.json").read_text())
    X, U = np.array(d["points3d"]), np.array(d["bearings"])
    record(out, "behind.auto", sospnp.solve_pnp(X, bearings=U))
    # Camera models through camera=.
    inst = scenes.core_instance(30, rng)
    for name, cam in (
        (
            "opencv",
            sospnp.Camera(
                "opencv", fx=800, fy=790, cx=320, cy=240, dist=[-0.2, 0.05, 1e-3, -1e-3, 0.01]
            ),
        ),
        (
            "fisheye",
            sospnp.Camera(
                "fisheye", fx=500, fy=500, cx=320, cy=240, dist=[0.05, -0.01, 0.002, -1e-4]
            ),
        ),
    ):
        Xc = inst.points3d @ inst.R.T + inst.t
        px = cam.project(Xc)
        record(out, f"camera.{name}", sospnp.solve_pnp(inst.points3d, px, camera=cam))
        rr = sospnp.solve_pnp(inst.points3d, px + 0.5, camera=cam, refine="lm", loss="huber")
        out[f"camera.{name}.lm.R"] = np.array(rr.R)
        out[f"camera.{name}.lm.t"] = np.array(rr.t)
    # LO-RANSAC on the shipped real matches (SQPnP's robust example).
    X, x, Kr = scenes.sqpnp_robust_data()
    rr = sospnp.estimate_pose_ransac(X, x, sospnp.Camera.from_K(Kr))
    for f in ("R", "t", "inliers", "n_inliers", "iterations", "score", "reprojection_rms"):
        out[f"ransac.{f}"] = np.array(getattr(rr, f))
    # Batch.
    insts = [scenes.core_instance(12, rng) for _ in range(20)]
    br = sospnp.solve_pnp_batch(
        np.concatenate([i.points3d for i in insts]),
        np.concatenate([i.points2d for i in insts]),
        offsets=np.arange(21) * 12,
        K=K,
    )
    for f in ("R", "t", "q", "cost", "lower_bound", "gap", "certified", "status", "iterations"):
        out[f"batch.{f}"] = np.array(getattr(br, f))
    collect_rigs(out, rng)
    collect_pnpl(out, rng)
    return out


def collect_pnpl(out: dict, rng) -> None:
    """Points and lines: solve_pnpl on bench_pnpl's scenes (bearings and normals; pixels through
    K, with weights), the minimal solvers, and the PnPL LO-RANSAC on its pixel scenes."""
    import bench_pnpl
    import sospnp
    from sospnp import _core

    K = scenes.K_MAT
    for n, m in ((0, 3), (1, 2), (2, 1), (0, 4), (0, 10), (2, 2), (5, 5), (50, 50)):
        for i in range(3):
            X, U, L, N = bench_pnpl.scene(rng, n, m)
            record(
                out,
                f"pnpl{n}.{m}.{i}",
                sospnp.solve_pnpl(X, None, L, None, bearings=U, line_normals=N),
            )
            if n + m > 3:
                w, v = rng.uniform(0.5, 2, n), rng.uniform(0.5, 2, m)
                res = sospnp.solve_pnpl(
                    X, None, L, None, bearings=U, line_normals=N, weights=w, line_weights=v
                )
                record(out, f"pnpl{n}.{m}.{i}.w", res)
            if n + m == 3:
                poses = _core._minimal_pnpl(X, U, L, N)
                out[f"minimal{n}.{m}.{i}"] = np.array([np.r_[R.ravel(), t] for R, t in poses])
    for n, m, frac in ((50, 50, 0.3), (0, 60, 0.45), (20, 5, 0.6)):
        X, px, L, l2, _, _ = bench_pnpl.pixel_scene(rng, n, m, frac)
        rec = sospnp.solve_pnpl(X, px, L, l2, K)
        record(out, f"pnplK{n}.{m}", rec)
        for refine in (None, "lm"):
            rr = sospnp.estimate_pnpl_ransac(X, px, L, l2, K, refine=refine)
            for f in ("R", "t", "inliers", "line_inliers", "n_inliers", "iterations", "success"):
                out[f"pnpl_ransac{n}.{m}.{refine}.{f}"] = np.array(getattr(rr, f))


def collect_rigs(out: dict, rng) -> None:
    """Rigs: the generalized solve (every method, central and non-central rays, n = 3..60),
    Rig.solve from pixels, the rig batch and the rig LO-RANSAC (bench_generalized's scenes)."""
    import bench_generalized as bg
    import sospnp

    for n in (3, 4, 6, 10, 60):
        for i in range(3):
            s = bg.rig_scene(rng, n, noise_px=1.0, n_cams=None if i else 1)
            key = f"rig{n}.{i}"
            for method in ("auto", "relaxation", "slices"):
                record(
                    out,
                    f"{key}.{method}",
                    sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"], method=method),
                )
            record(out, f"{key}.pixels", s["rig"].solve(s["X"], s["px"], s["cam"]))
    scenes_ = [bg.rig_scene(rng, 12) for _ in range(10)]
    br = sospnp.solve_generalized_pnp_batch(
        np.concatenate([s["X"] for s in scenes_]),
        np.concatenate([s["U"] for s in scenes_]),
        np.concatenate([s["C"] for s in scenes_]),
        np.arange(11) * 12,
    )
    for f in ("R", "t", "q", "cost", "lower_bound", "gap", "certified", "status", "iterations"):
        out[f"rigbatch.{f}"] = np.array(getattr(br, f))
    s = bg.rig_scene(rng, 60, outliers=0.3)
    rr = sospnp.estimate_generalized_pose_ransac(s["X"], s["px"], s["cam"], s["rig"])
    for f in ("R", "t", "inliers", "n_inliers", "iterations", "score"):
        out[f"rigransac.{f}"] = np.array(getattr(rr, f))


def compare(before: dict, after: dict) -> list[str]:
    diffs = []
    for k in sorted(set(before) | set(after)):
        if k not in before or k not in after:
            diffs.append(f"{k}: only in {'after' if k not in before else 'before'}")
            continue
        a, b = before[k], after[k]
        same = a.shape == b.shape and (
            np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
            if a.dtype.kind in "fc"
            else np.array_equal(a, b)
        )
        if not same:
            diffs.append(f"{k}: {a.ravel()[:4]} -> {b.ravel()[:4]}")
    return diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path, help="store the results of this build")
    g.add_argument("--compare", type=Path, help="compare this build against stored results")
    args = ap.parse_args(argv)
    results = collect()
    if args.write:
        np.savez_compressed(args.write, **results)
        print(f"wrote {len(results)} arrays to {args.write}")
        return 0
    with np.load(args.compare) as f:
        before = {k: f[k] for k in f.files}
    diffs = compare(before, results)
    print(f"{len(results)} arrays compared, {len(diffs)} differ")
    for d in diffs[:40]:
        print("  " + d)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
