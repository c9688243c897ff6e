"""Robust pose: sospnp.estimate_pose_ransac vs cv2.solvePnPRansac vs poselib on synthetic scenes
with 10-70% outliers (success = rotation error < 0.5 deg and translation error < 2% of |t|), on
pure noise (100% outliers: how often each claims a pose, docs/ransac.md), and the three on the
real SQPnP matches shipped with the package (inlier sets and poses compared).

    python bench/bench_robust.py [--trials 50] [--n 200] [--write]

--write stores the table in bench/results/robust.md.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np
import sospnp

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

W, H, F = common.ROBUST_W, common.ROBUST_H, common.ROBUST_F
scene = common.outlier_scene


def angle(R1, R2):
    return np.degrees(np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1)))


def run_trial(rng, n, ratio, trial, threshold, stats, cv2, poselib):
    """One synthetic scene: time and score every method on it, appending to stats."""
    X, x, K, R, t = scene(rng, n, ratio)
    cam = sospnp.Camera.from_K(K)

    def record(name, fn):
        t0 = time.perf_counter()
        Re, te = fn()
        dt = time.perf_counter() - t0
        ok = (
            Re is not None
            and angle(Re, R) < 0.5
            and np.linalg.norm(te - t) < 0.02 * np.linalg.norm(t)
        )
        stats[name][0].append(ok)
        stats[name][1].append(dt)

    def ours(refine=None):
        r = sospnp.estimate_pose_ransac(
            X, x, cam, threshold_px=threshold, seed=trial, refine=refine
        )
        return (r.R, r.t) if r.success else (None, None)

    def ours_lm():
        return ours("lm")

    def ocv():
        ok, rv, tv, _ = cv2.solvePnPRansac(
            X, x, K, None, iterationsCount=10000, reprojectionError=threshold, confidence=0.9999
        )
        return (cv2.Rodrigues(rv)[0], tv.ravel()) if ok else (None, None)

    def pl():
        c = {"model": "PINHOLE", "width": W, "height": H, "params": [F, F, W / 2, H / 2]}
        pose, _ = poselib.estimate_absolute_pose(x, X, c, {"max_reproj_error": threshold}, {})
        return pose.R, pose.t

    record("sospnp", ours)
    record("sospnp+lm", ours_lm)
    record("cv2", ocv)
    if poselib is not None:
        record("poselib", pl)


def run(trials, n, ratios, threshold=3.0):
    import cv2

    try:
        import poselib
    except ImportError:
        poselib = None
    rows = []
    for ratio in ratios:
        rng = np.random.default_rng(int(ratio * 1000))
        stats = {k: ([], []) for k in ("sospnp", "sospnp+lm", "cv2", "poselib")}
        for trial in range(trials):
            run_trial(rng, n, ratio, trial, threshold, stats, cv2, poselib)
        for name, (ok, dt) in stats.items():
            if ok:
                rows.append((ratio, name, 100 * np.mean(ok), 1e3 * np.median(dt)))
    return rows


def table(rows, trials, n):
    lines = [
        f"Synthetic scenes: {n} points, {trials} trials per outlier ratio, 0.5 px noise, "
        "threshold 3 px, confidence 0.9999. Success: rotation < 0.5 deg, translation < 2%.",
        f"Machine: {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}.",
        "",
        "| outliers | method | success % | median time (ms) |",
        "|---:|---|---:|---:|",
    ]
    for ratio, name, s, ms in rows:
        lines.append(f"| {int(100 * ratio)}% | {name} | {s:.0f} | {ms:.2f} |")
    return "\n".join(lines) + "\n"


def pure_noise(trials, n, threshold=3.0):
    """Uniformly random pixels (no true pose): how often each method claims one. PoseLib has no
    failure flag; its row gives the median inlier count of what it returns."""
    import cv2

    try:
        import poselib
    except ImportError:
        poselib = None
    rng = np.random.default_rng(100)
    claims = {"sospnp": [], "cv2": [], "poselib": []}
    times = {k: [] for k in claims}
    for trial in range(trials):
        X, x, K, _, _ = scene(rng, n, 1.0)
        t0 = time.perf_counter()
        r = sospnp.estimate_pose_ransac(X, x, K, threshold_px=threshold, seed=trial)
        times["sospnp"].append(time.perf_counter() - t0)
        claims["sospnp"].append(r.success)
        t0 = time.perf_counter()
        ok = cv2.solvePnPRansac(
            X, x, K, None, iterationsCount=10000, reprojectionError=threshold, confidence=0.9999
        )[0]
        times["cv2"].append(time.perf_counter() - t0)
        claims["cv2"].append(bool(ok))
        if poselib is not None:
            c = {"model": "PINHOLE", "width": W, "height": H, "params": [F, F, W / 2, H / 2]}
            t0 = time.perf_counter()
            _, info = poselib.estimate_absolute_pose(x, X, c, {"max_reproj_error": threshold}, {})
            times["poselib"].append(time.perf_counter() - t0)
            claims["poselib"].append(info["num_inliers"])
    lines = [
        f"Pure noise: {n} points with uniformly random pixels, {trials} trials, threshold "
        f"{threshold:g} px (no true pose: a claimed pose is wrong).",
        "",
        "| method | poses claimed | median time (ms) |",
        "|---|---:|---:|",
    ]
    for name in ("sospnp", "cv2"):
        lines.append(
            f"| {name} | {sum(claims[name])} / {trials} | {1e3 * np.median(times[name]):.2f} |"
        )
    if claims["poselib"]:
        lines.append(
            f"| poselib | no failure flag (median {np.median(claims['poselib']):.0f} "
            f"inliers) | {1e3 * np.median(times['poselib']):.2f} |"
        )
    return "\n".join(lines) + "\n"


def real_data(threshold=4.0):
    """The real SQPnP matches shipped in sospnp/data (891, with outliers): inlier sets and poses
    of sospnp, cv2.solvePnPRansac and PoseLib compared."""
    import cv2

    X, x, K = common.sqpnp_robust_data()
    t0 = time.perf_counter()
    r = sospnp.estimate_pose_ransac(X, x, sospnp.Camera.from_K(K), threshold_px=threshold)
    found = {"sospnp": (r.inliers, r.R, r.t, time.perf_counter() - t0)}
    t0 = time.perf_counter()
    ok, rv, tv, inl = cv2.solvePnPRansac(
        X, x, K, None, iterationsCount=10000, reprojectionError=threshold, confidence=0.9999
    )
    dt = time.perf_counter() - t0
    m = np.zeros(len(X), bool)
    m[inl.ravel()] = True
    found["cv2"] = (m, cv2.Rodrigues(rv)[0], tv.ravel(), dt)
    try:
        import poselib

        c = {
            "model": "PINHOLE",
            "width": 1200,
            "height": 900,
            "params": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]],
        }
        t0 = time.perf_counter()
        pose, info = poselib.estimate_absolute_pose(x, X, c, {"max_reproj_error": threshold}, {})
        found["poselib"] = (
            np.asarray(info["inliers"], bool),
            pose.R,
            np.asarray(pose.t),
            time.perf_counter() - t0,
        )
    except ImportError:
        pass
    mine = found["sospnp"]
    lines = [
        f"Real data: the SQPnP robust example shipped in sospnp/data ({len(X)} matches with "
        f"outliers), threshold {threshold:g} px. sospnp's final inlier-set solve: "
        f"status {r.status}, gap {r.gap:.2g} (relative {r.rel_gap:.2g}).",
        "",
        "| method | inliers | Jaccard vs sospnp | rotation vs sospnp (deg) | "
        "abs(t - t_sospnp) | time (ms) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, (m, R, t, dt) in found.items():
        jac = (m & mine[0]).sum() / (m | mine[0]).sum()
        lines.append(
            f"| {name} | {m.sum()} | {jac:.3f} | {angle(R, mine[1]):.3f} | "
            f"{np.linalg.norm(t - mine[2]):.2g} | {1e3 * dt:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    rows = run(a.trials, a.n, [0.1, 0.3, 0.5, 0.7])
    md = table(rows, a.trials, a.n) + "\n" + pure_noise(min(a.trials, 10), 50) + "\n" + real_data()
    print(md)
    if a.write:
        out = Path(__file__).resolve().parent / "results" / "robust.md"
        out.write_text("# Robust pose (bench/bench_robust.py)\n\n" + md)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
