#!/usr/bin/env python
"""Realistic inputs: the certified solve from pixels and a camera model against OpenCV and PoseLib.

    python bench/bench_real.py --quick     # a smoke test (< 1 min)
    python bench/bench_real.py             # default (a few minutes on 2 shared cores)
    python bench/bench_real.py --write     # also bench/results/real.md and real_time_vs_n.png

Inputs (seeded, common.py conventions: x_cam = R X + t, OpenCV camera frame):

* boards: chessboards of 7x7, 8x6 and 9x6 inner corners (25 mm squares) seen by a webcam-like
  camera (640 x 480, f = 600, strong OpenCV distortion k1 = -0.35, k2 = 0.15, p1 = 1e-3,
  p2 = -1e-3, k3 = -0.03) from random viewpoints 0.3-0.8 m away, tilted up to 50 degrees; 0.3 px
  noise;
* sfm: SfM-like images, 50-400 points at depth 3-15 in front of a radial camera (1600 x 1200,
  f = 1400, k1 = -0.08 only), 0.5 px noise;
* synthetic: the accuracy benchmark's ordinary, planar and quasi_singular scenes at
  n = 10 ... 10000, seen through a pinhole, an OpenCV (k1..k3, p1, p2) and a fisheye camera,
  0.5 px noise.

Methods, each given pixels and the same camera model: ``sospnp.solve_pnp(X, px, camera=cam)``
(pose and certificate out, through Python); ``cv2.solvePnP`` with SQPNP, EPNP and (planar) IPPE
and the same K and distortion (fisheye: ``cv2.fisheye.undistortPoints`` then ``cv2.solvePnP``
on the normalised points, timed together); PoseLib ``estimate_absolute_pose`` (its RANSAC with
LM, threshold 4 px so that every point is an inlier, the same camera model). Time per call:
the best of ``--repeats`` calls per instance, median over instances; ratios are peer time over
sospnp time per instance (median), all measured in the same run (> 1: sospnp faster).
"closed form": the share of sospnp solves certified with no interior-point iteration.
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

WEBCAM = dict(fx=600.0, fy=600.0, cx=320.0, cy=240.0, dist=[-0.35, 0.15, 1e-3, -1e-3, -0.03])
SFM = dict(fx=1400.0, fy=1400.0, cx=800.0, cy=600.0, dist=[-0.08, 0.0, 0.0, 0.0, 0.0])
SYN_OPENCV = dict(fx=800.0, fy=800.0, cx=320.0, cy=240.0, dist=[-0.25, 0.08, 5e-4, -5e-4, -0.01])
SYN_FISHEYE = dict(fx=500.0, fy=500.0, cx=320.0, cy=240.0, dist=[0.05, -0.01, 0.002, -1e-4])
BOARDS = ((7, 7), (8, 6), (9, 6))


# --------------------------------------------------------------------------------------------
# Cameras: sospnp, OpenCV and PoseLib views of one model
# --------------------------------------------------------------------------------------------


class Cam:
    def __init__(self, model: str, fx, fy, cx, cy, dist=(), size=(640, 480)):
        import sospnp

        self.model, self.size = model, size
        self.K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        self.dist = np.asarray(dist, float)
        self.sos = sospnp.Camera(
            model, fx=fx, fy=fy, cx=cx, cy=cy, dist=list(dist) if model != "pinhole" else None
        )
        w, h = size
        if model == "pinhole":
            self.pl = {"model": "PINHOLE", "width": w, "height": h, "params": [fx, fy, cx, cy]}
        elif model == "opencv":
            k1, k2, p1, p2, k3 = self.dist
            self.pl = {
                "model": "FULL_OPENCV",
                "width": w,
                "height": h,
                "params": [fx, fy, cx, cy, k1, k2, p1, p2, k3, 0, 0, 0],
            }
        else:
            self.pl = {
                "model": "OPENCV_FISHEYE",
                "width": w,
                "height": h,
                "params": [fx, fy, cx, cy, *self.dist],
            }

    def project(self, Xc):
        return np.ascontiguousarray(self.sos.project(Xc))


def pose_looking_at(rng, centre_dist, max_tilt_deg, target=(0, 0, 0)):
    """A camera centre_dist from target, within max_tilt_deg of the plane normal (z), looking at
    it, random roll; (R, t) with x_cam = R X + t."""
    cos_tilt = rng.uniform(math.cos(math.radians(max_tilt_deg)), 1.0)
    phi = rng.uniform(0, 2 * math.pi)
    s = math.sqrt(1 - cos_tilt**2)
    direction = np.array([s * math.cos(phi), s * math.sin(phi), cos_tilt])
    centre = np.asarray(target, float) + centre_dist * direction
    z = -direction
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x0 = np.cross(helper, z)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    roll = rng.uniform(0, 2 * math.pi)
    x = math.cos(roll) * x0 + math.sin(roll) * y0
    R = np.vstack([x, np.cross(z, x), z])
    return R, -R @ centre


# --------------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------------


def board_views(rng, cam, views):
    out = []
    for cols, rows in BOARDS:
        g = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), -1).reshape(-1, 2) * 0.025
        X = np.column_stack([g - g.mean(0), np.zeros(len(g))])
        made = 0
        while made < views:
            R, t = pose_looking_at(
                rng, rng.uniform(0.3, 0.8), 50.0, (*rng.uniform(-0.03, 0.03, 2), 0)
            )
            px = cam.project(X @ R.T + t) + 0.3 * rng.standard_normal((len(X), 2))
            w, h = cam.size
            if not (np.all(px >= 0) and np.all(px[:, 0] < w) and np.all(px[:, 1] < h)):
                continue
            out.append((f"board {cols}x{rows}", np.ascontiguousarray(X), px, R, t, True))
            made += 1
    return out


def sfm_images(rng, cam, images):
    out = []
    w, h = cam.size
    while len(out) < images:
        n = int(rng.integers(50, 401))
        z = rng.uniform(3, 15, n)
        uv = rng.uniform([0, 0], [w, h], (n, 2))
        Xc = np.column_stack([(uv - cam.K[:2, 2]) / cam.K[0, 0] * z[:, None], z])
        R = common.random_rotation(rng)
        t = rng.standard_normal(3)
        X = (Xc - t) @ R
        px = cam.project(Xc) + 0.5 * rng.standard_normal((n, 2))
        out.append((f"sfm {n}", np.ascontiguousarray(X), px, R, t, False))
    return out


def synthetic(rng, cam, scene, n, count):
    out = []
    for _ in range(count):
        inst = common.accuracy_instance(scene, n, 0.0, rng)
        Xc = inst.points3d @ inst.R.T + inst.t
        px = cam.project(Xc) + 0.5 * rng.standard_normal((n, 2))
        out.append((f"{scene} {n}", inst.points3d, px, inst.R, inst.t, scene == "planar"))
    return out


# --------------------------------------------------------------------------------------------
# Methods
# --------------------------------------------------------------------------------------------


def methods(cam, planar):
    import sospnp
    import sospnp._bench  # noqa: F401  (the native timing loops: not imported by the package)

    cv2, poselib = common.load_cv2(), common.load_poselib()
    out = {"sospnp": lambda X, px: sospnp.solve_pnp(X, px, camera=cam.sos)}
    if cv2 is not None:
        flags = [("SQPnP", cv2.SOLVEPNP_SQPNP), ("EPnP", cv2.SOLVEPNP_EPNP)]
        if planar:
            flags.append(("IPPE", cv2.SOLVEPNP_IPPE))
        eye = np.eye(3)
        for name, flag in flags:
            if cam.model == "fisheye":

                def call(X, px, flag=flag):
                    nrm = cv2.fisheye.undistortPoints(px.reshape(-1, 1, 2), cam.K, cam.dist)
                    return cv2.solvePnP(X, nrm.reshape(-1, 2), eye, None, flags=flag)
            else:
                dist = cam.dist if cam.model == "opencv" else None

                def call(X, px, flag=flag, dist=dist):
                    return cv2.solvePnP(X, px, cam.K, dist, flags=flag)

            out[name] = call
    if poselib is not None:
        out["PoseLib"] = lambda X, px: poselib.estimate_absolute_pose(
            px, X, cam.pl, {"max_reproj_error": 4.0}, {}
        )
    return out


def best_time(fn, repeats):
    fn()
    return min(common.time_calls(fn, repeats)) * 1e-3  # microseconds


def run_set(cam, insts, repeats):
    """Per method: per-instance best times (us); plus sospnp's closed-form and certified share."""
    planar = insts[0][5]
    meths = methods(cam, planar)
    times = {k: [] for k in meths}
    closed = certified = 0
    rot_err = []
    for _, X, px, R, _t, _ in insts:
        for k, fn in meths.items():
            times[k].append(best_time(lambda fn=fn, X=X, px=px: fn(X, px), repeats))
        r = meths["sospnp"](X, px)
        closed += int(r.certified and r.iterations == 0)
        certified += int(r.certified)
        rot_err.append(common.rotation_angle_deg(r.R, R))
    return (
        {k: np.array(v) for k, v in times.items()},
        closed / len(insts),
        certified / len(insts),
        float(np.median(rot_err)),
    )


def ratio_cell(times, peer):
    if peer not in times:
        return "n/a"
    return f"{np.median(times[peer] / times['sospnp']):.2f}x"


PEERS = ("SQPnP", "EPnP", "IPPE", "PoseLib")


def table_rows(label, cam_label, res):
    times, closed, cert, rerr = res
    cells = [f"{common.fmt_us(np.median(times['sospnp']))}"]
    cells += [ratio_cell(times, p) for p in PEERS]
    return (
        f"| {label} | {cam_label} | {len(times['sospnp'])} | "
        + " | ".join(cells)
        + f" | {100 * closed:.0f}% | {100 * cert:.0f}% | {rerr:.3f} |"
    )


HEADER = (
    "| input | camera | instances | sospnp (us) | SQPnP / sospnp | EPnP / sospnp | "
    "IPPE / sospnp | PoseLib / sospnp | closed form | certified | rot. err. (deg) |\n"
    "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


# --------------------------------------------------------------------------------------------
# Per point, batch, RANSAC
# --------------------------------------------------------------------------------------------


def per_point(sizes, log):
    """C++ loop (bearings in): seconds per solve at each n; ns per point from the slope."""
    import sospnp
    import sospnp._bench  # noqa: F401  (the native timing loops: not imported by the package)

    core = sospnp._bench
    rng = np.random.default_rng(7)
    t = {}
    for n in sizes:
        inst = common.core_instance(n, rng)
        # Many short batches, the fastest kept: on a shared machine a long batch is preempted.
        reps = max(1, int(2e4 // n))
        t[n] = min(
            core.bench_solve_loop(inst.points3d, inst.bearings, reps, method="auto")
            for _ in range(25)
        )
        log(f"  C++ loop n={n}: {t[n] * 1e6:.1f} us")
    lines = [
        "| n | C++ loop per solve (us) | per point incl. fixed part (ns) |",
        "|---:|---:|---:|",
    ]
    for n in sizes:
        lines.append(f"| {n} | {t[n] * 1e6:.1f} | {t[n] / n * 1e9:.1f} |")
    a, b = sizes[0], sizes[-1]
    slope = (t[b] - t[a]) / (b - a) * 1e9
    lines.append("")
    lines.append(f"O(n) part (slope between n = {a} and {b}): **{slope:.1f} ns per point**.")
    return "\n".join(lines), slope


def undistort_and_overhead(cam, log):
    """Camera.pixels_to_bearings per point (OpenCV model; n = 10^4) vs cv2.undistortPoints, and
    the Python call's overhead (solve_pnp with bearings vs the C++ loop, n = 10)."""
    import sospnp
    import sospnp._bench  # noqa: F401  (the native timing loops: not imported by the package)

    cv2 = common.load_cv2()
    rng = np.random.default_rng(8)
    n = 10000
    Xc = np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(4, 8, n)])
    px = cam.project(Xc)
    ours = best_time(lambda: cam.sos.pixels_to_bearings(px), 20) * 1e3 / n
    lines = [
        f"- undistortion, OpenCV model (k1..k3, p1, p2), n = {n}: "
        f"`Camera.pixels_to_bearings` {ours:.1f} ns per point"
    ]
    if cv2 is not None:
        theirs = (
            best_time(lambda: cv2.undistortPoints(px.reshape(-1, 1, 2), cam.K, cam.dist), 20)
            * 1e3
            / n
        )
        lines[-1] += f", `cv2.undistortPoints` {theirs:.1f} ns per point"
    inst = common.core_instance(10, rng)
    py = best_time(lambda: sospnp.solve_pnp(inst.points3d, bearings=inst.bearings), 200)
    loop = (
        min(
            sospnp._bench.bench_solve_loop(inst.points3d, inst.bearings, 20, method="auto")
            for _ in range(100)
        )
        * 1e6
    )
    lines.append(
        f"- Python call, n = 10, bearings in: {py:.1f} us per `solve_pnp` vs "
        f"{loop:.1f} us in the C++ loop: overhead {py - loop:.1f} us"
    )
    log("  " + lines[0][2:])
    return "\n".join(lines)


def batch_gain(m, log):
    """solve_pnp_batch vs a Python loop of solve_pnp and of cv2 SQPNP (pinhole K, boards and
    ordinary n = 50)."""
    import sospnp
    import sospnp._bench  # noqa: F401  (the native timing loops: not imported by the package)

    cv2 = common.load_cv2()
    rng = np.random.default_rng(9)
    lines = [
        "| problems | batch (poses/s) | loop of solve_pnp (poses/s) | "
        "loop of SQPnP (poses/s) | batch / SQPnP loop | certified |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for scene, n in (("planar", 48), ("ordinary", 50)):
        insts = [common.accuracy_instance(scene, n, 0.5, rng) for _ in range(m)]
        X = np.concatenate([i.points3d for i in insts])
        x = np.concatenate([i.points2d for i in insts])
        off = np.arange(m + 1) * n
        sospnp.solve_pnp_batch(X[: 10 * n], x[: 10 * n], off[:11], common.K_MAT)
        t0 = time.perf_counter()
        br = sospnp.solve_pnp_batch(X, x, off, common.K_MAT)
        tb = time.perf_counter() - t0
        t0 = time.perf_counter()
        for i in insts:
            sospnp.solve_pnp(i.points3d, i.points2d, common.K_MAT)
        tl = time.perf_counter() - t0
        tq = float("nan")
        if cv2 is not None:
            t0 = time.perf_counter()
            for i in insts:
                cv2.solvePnP(i.points3d, i.points2d, common.K_MAT, None, flags=cv2.SOLVEPNP_SQPNP)
            tq = time.perf_counter() - t0
        lines.append(
            f"| {m} x {scene} n = {n} | {m / tb:,.0f} | {m / tl:,.0f} | {m / tq:,.0f} | "
            f"{tq / tb:.2f}x | {100 * np.mean(br.certified):.1f}% |"
        )
        log(f"  batch {scene}: {m / tb:,.0f} poses/s")
    return "\n".join(lines)


def ransac_gain(trials, log):
    """LO-RANSAC on SfM-like scenes (300 points, 30% outliers, radial camera)."""
    import sospnp
    import sospnp._bench  # noqa: F401  (the native timing loops: not imported by the package)

    cv2, poselib = common.load_cv2(), common.load_poselib()
    cam = Cam("opencv", **SFM, size=(1600, 1200))
    rng = np.random.default_rng(10)
    t = {"sospnp": [], "cv2 SQPnP RANSAC": [], "PoseLib": []}
    ok = {k: 0 for k in t}
    for _ in range(trials):
        ((_, X, px, R, _, _),) = sfm_images(rng, cam, 1)
        n = len(X)
        bad = rng.choice(n, int(0.3 * n), replace=False)
        px = px.copy()
        px[bad] = rng.uniform([0, 0], cam.size, (len(bad), 2))
        t0 = time.perf_counter()
        r = sospnp.estimate_pose_ransac(X, px, cam.sos, threshold_px=3.0)
        t["sospnp"].append(time.perf_counter() - t0)
        ok["sospnp"] += common.rotation_angle_deg(r.R, R) < 1.0
        if cv2 is not None:
            t0 = time.perf_counter()
            res = cv2.solvePnPRansac(
                X,
                px,
                cam.K,
                cam.dist,
                iterationsCount=10000,
                reprojectionError=3.0,
                confidence=0.9999,
                flags=cv2.SOLVEPNP_SQPNP,
            )
            t["cv2 SQPnP RANSAC"].append(time.perf_counter() - t0)
            ok["cv2 SQPnP RANSAC"] += (
                bool(res[0])
                and common.rotation_angle_deg(common.cv2_rotation(cv2, res[1]), R) < 1.0
            )
        if poselib is not None:
            t0 = time.perf_counter()
            pose, _ = poselib.estimate_absolute_pose(px, X, cam.pl, {"max_reproj_error": 3.0}, {})
            t["PoseLib"].append(time.perf_counter() - t0)
            ok["PoseLib"] += common.rotation_angle_deg(pose.R, R) < 1.0
    lines = ["| method | median time (ms) | rotation within 1 deg |", "|---|---:|---:|"]
    for k, v in t.items():
        if v:
            lines.append(f"| {k} | {1e3 * np.median(v):.2f} | {ok[k]}/{trials} |")
    log("  ransac done")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------


def plot(curves, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves), figsize=(5 * len(curves), 4), squeeze=False)
    for ax, (title, data) in zip(axes[0], curves.items()):
        ns = sorted(data)
        for meth in ("sospnp", *PEERS):
            ys = [np.median(data[n][meth]) for n in ns if meth in data[n]]
            if len(ys) == len(ns):
                ax.loglog(ns, ys, marker="o", label=meth, linewidth=2 if meth == "sospnp" else 1)
        ax.set_title(title)
        ax.set_xlabel("n (points)")
        ax.set_ylabel("time per call (us)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--out", type=Path, default=common.RESULTS)
    args = ap.parse_args(argv)
    quick = args.quick
    repeats = args.repeats or (3 if quick else 7)
    views = 3 if quick else 12
    count = 2 if quick else 5
    sizes = (10, 50, 100, 1000) if quick else (10, 50, 100, 1000, 10000)
    models = ("pinhole", "opencv") if quick else ("pinhole", "opencv", "fisheye")
    scenes = ("ordinary", "planar") if quick else ("ordinary", "planar", "quasi_singular")

    def log(s):
        print(s, file=sys.stderr, flush=True)

    load0 = common.loadavg()
    t_start = time.perf_counter()
    rng = np.random.default_rng(2026)

    webcam = Cam("opencv", **WEBCAM)
    sfm_cam = Cam("opencv", **SFM, size=(1600, 1200))
    rows = [HEADER]
    for cols, rws in BOARDS:
        sub = [v for v in board_views(rng, webcam, views) if v[0] == f"board {cols}x{rws}"]
        rows.append(
            table_rows(
                f"board {cols}x{rws} (n = {cols * rws})",
                "webcam, OpenCV 5 coeffs",
                run_set(webcam, sub, repeats),
            )
        )
        log(rows[-1])
    rows.append(
        table_rows(
            "SfM-like, n = 50-400",
            "radial (k1)",
            run_set(sfm_cam, sfm_images(rng, sfm_cam, 4 * count), repeats),
        )
    )
    log(rows[-1])
    cams = {
        "pinhole": Cam("pinhole", 800.0, 800.0, 320.0, 240.0),
        "opencv": Cam("opencv", **SYN_OPENCV),
        "fisheye": Cam("fisheye", **SYN_FISHEYE),
    }
    curves = {}
    for scene in scenes:
        for model in models:
            for n in sizes:
                c = count if n <= 1000 else 2
                res = run_set(
                    cams[model],
                    synthetic(rng, cams[model], scene, n, c),
                    repeats if n <= 1000 else 3,
                )
                rows.append(table_rows(f"{scene}, n = {n}", model, res))
                log(rows[-1])
                if model == "opencv":
                    curves.setdefault(f"{scene}, OpenCV camera", {})[n] = res[0]
    pp_table, slope = per_point((1000, 10000, 100000) if not quick else (1000, 10000), log)
    extra = undistort_and_overhead(cams["opencv"], log)
    batch = batch_gain(500 if quick else 4000, log)
    ransac = ransac_gain(3 if quick else 20, log)
    elapsed = time.perf_counter() - t_start

    import sospnp
    import sospnp._bench  # noqa: F401  (the native timing loops: not imported by the package)

    cmd = (
        "python bench/bench_real.py"
        + (" --quick" if quick else "")
        + (" --write" if args.write else "")
    )
    out = [
        "# Realistic inputs: sospnp vs OpenCV and PoseLib",
        "",
        f"`{cmd}` ({datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, "
        f"{elapsed:.0f} s). Machine: {common.cpu_model()}, {platform.system()}, "
        f"Python {platform.python_version()}, sospnp {sospnp.__version__}; load average "
        f"{load0} at the start, {common.loadavg()} at the end (a shared machine: absolute "
        "times are noisy, the ratios are measured in the same run).",
        "",
        "## Pixels + camera model in, pose out (through Python)",
        "",
        "Time: best of the repeats per instance, median over instances. Ratios: peer time / "
        "sospnp time per instance, median (> 1: sospnp faster). closed form: certified with no "
        "interior-point iteration. rot. err.: median rotation error of sospnp's pose.",
        "",
        *rows,
        "",
        "## Per point (C++ loop, ordinary scene, bearings in)",
        "",
        pp_table,
        "",
        extra,
        "",
        "## Batch (`solve_pnp_batch`, pinhole K, all threads)",
        "",
        batch,
        "",
        "## RANSAC (SfM-like, 50-400 points, 30% outliers, radial camera, threshold 3 px)",
        "",
        ransac,
        "",
    ]
    text = "\n".join(out)
    print(text)
    if args.write:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "real.md").write_text(text)
        plot(curves, args.out / "real_time_vs_n.png")
        log(f"wrote {args.out / 'real.md'} and {args.out / 'real_time_vs_n.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
