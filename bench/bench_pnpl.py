"""Points and lines (sospnp.solve_pnpl) against points alone (sospnp.solve_pnp) with the same
number of residual blocks (a point or a line each), and the certified share; then the LO-RANSAC
(sospnp.estimate_pnpl_ransac, refine="lm") against PoseLib's estimate_absolute_pose_pnpl.

    python bench/bench_pnpl.py [--scenes 200] [--repeats 20] [--timed 200] [--ransac-scenes 20]
                               [--ransac-repeats 5] [--write]

Scenes: a random pose; points and segment ends uniform in the camera-frame box [-2, 2] x
[-1.5, 1.5] x [4, 8]; f = 800 px; Gaussian pixel noise (1 px) on the points' pixels and the
segments' end pixels. What is timed: the public calls sospnp.solve_pnpl(X, None, L, None,
bearings=U, line_normals=N) and sospnp.solve_pnp(X, bearings=U), each with its defaults
(method="auto"), so the times compare the solvers and their Python layers, not the camera
model; solve_pnp gets its own scenes of the same kind with n + m points (as many residual
blocks, the same noise), each row its own seed. A time is the mean time of one solve: the
median over --repeats passes of the wall time of one pass over the --timed scenes, divided by
--timed; the passes of the two alternate, so that the machine's load falls on both alike. On 4
blocks that mean is set by the few scenes whose relaxation is not tight (interior-point
iterations) or whose optimum lies behind the camera (the in-front stage, ~0.5 ms), a few
percent of the scenes of either kind: hence 200 timed scenes (with 20, the 4-block ratios went
by which scenes happened to be drawn). --write stores bench/results/pnpl.md.

RANSAC scenes: the same box, pixels (not bearings) with 1 px noise; each image segment is a
sub-segment of the projection (its ends at fractions in [0, 0.3] and [0.7, 1] of the 3D segment);
a share of the points and of the segments (30, 45, 60%) replaced by uniform pixels in the
640 x 480 image. Both take the pinhole camera (f = 800 px; the rows marked "OpenCV distortion":
that K with k1, k2, p1, p2 = -0.1, 0.02, 0.001, -0.0005, the pixels projected through it, PoseLib's
OPENCV camera with the same parameters), a 4 px threshold (PoseLib:
max_reproj_error and max_epipolar_error, its line threshold), seed 0, and refine on their inliers
(sospnp: refine="lm", no robust loss; PoseLib: its bundle, Cauchy loss by default). PoseLib runs
twice: its defaults (min_iterations 1000) and min_iterations 0 (adaptive stopping alone, as
sospnp). Times: each scene's three calls (sospnp, PoseLib defaults, PoseLib min_iterations 0)
run --ransac-repeats times, interleaved (a, b, c, a, b, c, ...), so that a change of the
machine's load falls on all three alike; a scene's time is the median of its repeats (one call
timed alone varies by +-30% on a shared machine), a row's the median over its --ransac-scenes
scenes. Interleaved, each call starts with the caches the other library's call left (sospnp's
calls then take up to ~2x their back-to-back time, PoseLib's about the same): "back to back"
times sospnp's and PoseLib min_iterations 0's calls again, each run --ransac-repeats + 1 times
in a row with the first dropped, the medians as above. Every repeat is the same seeded call (the
same result); inliers: the mean count (points and lines); errors: medians of the rotation error
(deg) and of |t - t_true| against the true pose.
"""

from __future__ import annotations

import argparse
import os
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


DIST = [-0.1, 0.02, 0.001, -0.0005]  # the distorted rows' OpenCV k1, k2, p1, p2


def pixel_scene(rng, n, m, frac, noise=1.0, camera=None):
    """A RANSAC scene (the docstring): pixels, sub-segments, a share `frac` of outliers;
    through `camera` (a sospnp.Camera) when given, else the pinhole K."""
    R, t = common.random_rotation(rng), rng.standard_normal(3)
    xc, ends = box(rng, n), np.stack([box(rng, m), box(rng, m)], axis=1)
    X, L = (xc - t) @ R, (ends - t) @ R
    s = np.column_stack([rng.uniform(0, 0.3, m), rng.uniform(0.7, 1.0, m)])[..., None]
    sub = ends[:, :1] + s * (ends[:, 1:] - ends[:, :1])

    def pix(p):
        if camera is None:
            uv = (p @ common.K_MAT.T)[..., :2] / p[..., 2:]
        else:
            uv = camera.project(p.reshape(-1, 3)).reshape(p.shape[:-1] + (2,))
        return uv + noise * rng.standard_normal(p.shape[:-1] + (2,))

    px, l2 = pix(xc), pix(sub)
    bp, bl = rng.random(n) < frac, rng.random(m) < frac
    px[bp] = rng.uniform([0, 0], [640, 480], (bp.sum(), 2))
    l2[bl] = rng.uniform([0, 0], [640, 480], (bl.sum(), 2, 2))
    return X, px, L, l2, R, t


def timed_calls(poselib, data, cam, repeats, camera=None):
    """One scene's sospnp and PoseLib results and the median times (s) of its three calls
    (sospnp, PoseLib defaults, PoseLib min_iterations 0), interleaved `repeats` times, then of
    sospnp's and PoseLib min_iterations 0's calls back to back."""
    import time

    X, px, L, l2 = data
    args = (px, X, l2[:, 0], l2[:, 1], L[:, 0], L[:, 1], cam)
    opt = {"max_reproj_error": 4.0, "max_epipolar_error": 4.0}
    calls = (
        lambda: sospnp.estimate_pnpl_ransac(
            X,
            px,
            L,
            l2,
            None if camera else common.K_MAT,
            camera=camera,
            threshold_px=4.0,
            refine="lm",
        ),  # fmt: skip
        lambda: poselib.estimate_absolute_pose_pnpl(*args, opt),
        lambda: poselib.estimate_absolute_pose_pnpl(*args, dict(opt, min_iterations=0)),
    )
    times, outs = [[], [], []], [None] * 3
    for _ in range(max(repeats, 1)):
        for k, call in enumerate(calls):
            t0 = time.perf_counter()
            outs[k] = call()
            times[k].append(time.perf_counter() - t0)
    # back to back: sospnp's and PoseLib min_iterations 0's calls each repeated in a row, the
    # first of each run dropped (its caches are the other library's)
    warm = [[], []]
    for k, call in enumerate((calls[0], calls[2])):
        for rep in range(max(repeats, 1) + 1):
            t0 = time.perf_counter()
            call()
            if rep:
                warm[k].append(time.perf_counter() - t0)
    return (outs[0], outs[1]), tuple(float(np.median(v)) for v in (*times, *warm))


def ransac_rows(n_scenes, repeats=5):
    """RANSAC against PoseLib (the docstring); rows of a markdown table."""
    poselib = common.load_poselib()
    if poselib is None:
        return ["(PoseLib is not installed: no RANSAC comparison)"]
    K = common.K_MAT
    pinhole = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
    cameras = {
        "": (None, {"model": "PINHOLE", "width": 640, "height": 480, "params": pinhole}),
        " (OpenCV distortion)": (
            sospnp.Camera.from_K(K, DIST),
            {"model": "OPENCV", "width": 640, "height": 480, "params": pinhole + DIST},
        ),
    }
    rows = [
        "| points + lines | outliers | sospnp (ms) | PoseLib (ms) | PoseLib, min_iterations 0 (ms) "
        "| ratio to each | back to back: sospnp / PoseLib min_iterations 0 (ms) | ratio "
        "| inliers: sospnp / PoseLib | rot. err. (deg): sospnp / PoseLib "
        "| t err.: sospnp / PoseLib |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for n, m, label in [
        (50, 50, ""),
        (0, 60, ""),
        (100, 100, ""),
        (50, 50, " (OpenCV distortion)"),
    ]:
        camera, cam = cameras[label]
        for frac in (0.3, 0.45, 0.6):
            rng = np.random.default_rng(2000 + n + m + int(100 * frac) + 7 * len(label))
            ts, tp, tz, ws, wz, ins, inp, es, ep, fs, fp = ([] for _ in range(11))
            for _ in range(n_scenes):
                X, px, L, l2, R, t = pixel_scene(rng, n, m, frac, camera=camera)
                (r, (pose, info)), times = timed_calls(
                    poselib, (X, px, L, l2), cam, repeats, camera
                )
                for v, x in zip((ts, tp, tz, ws, wz), times):
                    v.append(x)
                ins.append(r.n_inliers if r.success else 0)
                inp.append(info["num_inliers"])
                es.append(common.rotation_angle_deg(r.R, R) if r.success else 180.0)
                ep.append(common.rotation_angle_deg(pose.R, R))
                fs.append(np.linalg.norm(r.t - t) if r.success else np.inf)
                fp.append(np.linalg.norm(pose.t - t))
            a, b, c, wa, wc = (1e3 * float(np.median(v)) for v in (ts, tp, tz, ws, wz))
            rows.append(
                f"| {n} + {m}{label} | {int(100 * frac)}% | {a:.2f} | {b:.2f} | {c:.2f} "
                f"| {a / b:.2f} / {a / c:.2f} | {wa:.2f} / {wc:.2f} | {wa / wc:.2f} "
                f"| {np.mean(ins):.1f} / {np.mean(inp):.1f} "
                f"| {np.median(es):.3f} / {np.median(ep):.3f} "
                f"| {np.median(fs):.4f} / {np.median(fp):.4f} |"
            )
    return rows


def paired_median_us(fa, fb, repeats):
    """Median pass times (us) of fa and fb, their passes interleaved (a, b, a, b, ...) so that
    a change of the machine's load falls on both alike."""
    ta, tb = [], []
    for _ in range(repeats):
        ta += common.time_calls(fa, 1)
        tb += common.time_calls(fb, 1)
    return float(np.median(ta)) / 1e3, float(np.median(tb)) / 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200, help="scenes per mix for the share")
    ap.add_argument("--repeats", type=int, default=20, help="timed passes over the scenes")
    ap.add_argument("--timed", type=int, default=200, help="scenes per row in the timing")
    ap.add_argument(
        "--ransac-scenes", type=int, default=None, help="scenes per RANSAC row (min(20, --scenes))"
    )
    ap.add_argument(
        "--ransac-repeats", type=int, default=5, help="interleaved calls per RANSAC scene (median)"
    )
    ap.add_argument(
        "--no-ransac", action="store_true", help="the solve table alone (no RANSAC rows)"
    )
    ap.add_argument("--write", action="store_true", help="store bench/results/pnpl.md")
    a = ap.parse_args(argv)
    load = os.getloadavg()[0]  # the 1-minute load when the run starts (noted in the result)
    mixes = [(0, 4), (0, 10), (0, 20), (2, 2), (5, 5), (10, 10), (50, 50), (0, 200), (100, 100)]
    mixes += [(0, 400), (200, 200), (500, 500)]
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

        t_pl, t_p = (t / a.timed for t in paired_median_us(pnpl, pnp, a.repeats))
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
    n_ransac = a.ransac_scenes if a.ransac_scenes is not None else min(20, a.scenes)
    ransac = (
        "(not run: --no-ransac)"
        if a.no_ransac
        else "\n".join(ransac_rows(n_ransac, a.ransac_repeats))
    )
    print(ransac)
    if a.write:
        out = Path(__file__).resolve().parent / "results" / "pnpl.md"
        cmd = "python bench/bench_pnpl.py " + " ".join(argv if argv is not None else sys.argv[1:])
        cpu = platform.processor() or platform.machine()
        pl_version = getattr(common.load_poselib(), "__version__", "-")
        # bench_pnpl_accuracy.py's section at the end (after its marker) is kept as it is
        mark = "<!-- pnpl_accuracy:"
        old = out.read_text() if out.exists() else ""
        tail = "\n" + old[old.index(mark) :] if mark in old else ""
        out.write_text(
            f"# Points and lines\n\n`{cmd.strip()}` on {cpu} ({os.cpu_count()} cores, load "
            f"average {load:.1f} at the start), sospnp {sospnp.__version__}; scenes and timing: "
            f"bench/bench_pnpl.py's docstring.\n\n{table}\n\n## LO-RANSAC against PoseLib\n\n"
            f"{n_ransac} scenes a row; PoseLib {pl_version}."
            f"\n\n{ransac}\n{tail}"
        )
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
