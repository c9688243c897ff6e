"""Multi-camera rigs (generalized PnP): the certified rig solve against the central solve at the
same n, the certified share on random rigs, and LO-RANSAC against PoseLib's generalized
estimator on rigs with outliers.

    python bench/bench_generalized.py [--rigs 1000] [--ransac-trials 30] [--write]

Scenes: 2-4 pinhole cameras (f = 800 px) within a 1 m cube, yawed up to +-60 deg; points 4-10 m
in front of a random camera; Gaussian pixel noise. Central scenes for the time ratio: the same
generator with one camera (same n, depths, noise). Times: native loops (no Python in the timed
path) for the solves; wall time of the Python call for the RANSAC peers. --write stores
bench/results/generalized.md.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import sospnp  # noqa: E402
from sospnp import _bench  # noqa: E402

F = common.F


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rig_scene(rng, n, noise_px=1.0, n_cams=None, outliers=0.0, random_share=0.0):
    n_cams = int(rng.integers(2, 5)) if n_cams is None else n_cams
    cam_from_rig = []
    for _ in range(n_cams):
        Rc = rot_y(rng.uniform(-np.pi / 3, np.pi / 3))
        cam_from_rig.append((Rc, -Rc @ rng.uniform(-0.5, 0.5, 3)))
    R, t = common.random_rotation(rng), rng.standard_normal(3)
    cam = np.concatenate([np.arange(min(n, n_cams)), rng.integers(0, n_cams, max(n - n_cams, 0))])
    X, px, U, C = [], [], [], []
    out = rng.uniform(size=n) < outliers
    for i in range(n):
        Rc, tc = cam_from_rig[cam[i]]
        z = rng.uniform(4, 10)
        xc = np.array([rng.uniform(-0.5, 0.5) * z, rng.uniform(-0.5, 0.5) * z, z])
        X.append(R.T @ (Rc.T @ (xc - tc) - t))
        p = F * xc[:2] / xc[2] + noise_px * rng.standard_normal(2)
        if out[i]:
            p = rng.uniform(-400, 400, 2)
        px.append(p)
        u = np.array([p[0] / F, p[1] / F, 1.0])
        if rng.uniform() < random_share:
            u = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 1.0])
        U.append(Rc.T @ (u / np.linalg.norm(u)))
        C.append(-Rc.T @ tc)
    cams = [sospnp.Camera("pinhole", fx=F, fy=F, cx=0.0, cy=0.0)] * n_cams
    return dict(
        X=np.array(X),
        U=np.array(U),
        C=np.array(C),
        px=np.array(px),
        cam=cam,
        R=R,
        t=t,
        rig=sospnp.Rig(cams, cam_from_rig),
        outlier=out,
    )


def time_ratio(rng, ns, scenes):
    """Rig against central on scenes of one generator (rig_scene): the central scene is a rig of
    one camera (every ray from one centre), with the same n, point depths, field of view and 1 px
    noise; both timed by native loops with method auto, interleaved (rig, central, rig, ...) so
    that a loaded machine slows both alike."""
    rows = []
    for n in ns:
        tg, tc, cert_g, cert_c = [], [], 0, 0
        budget = 0.05 if n <= 100 else 0.2
        for _ in range(scenes):
            s = rig_scene(rng, n)
            c = rig_scene(rng, n, n_cams=1)

            def rig(r, s=s):
                return _bench.bench_generalized_loop(s["X"], s["U"], s["C"], r, "auto")

            def central(r, c=c):
                return _bench.bench_solve_loop(c["X"], c["U"], r, "image", "auto", True)

            reps = max(20, int(budget / max(rig(20), 1e-7)))
            g_best, c_best = np.inf, np.inf
            for _ in range(3):
                g_best = min(g_best, rig(reps))
                c_best = min(c_best, central(reps))
            tg.append(g_best)
            tc.append(c_best)
            cert_g += sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"]).certified
            cert_c += sospnp.solve_pnp(c["X"], bearings=c["U"]).certified
        g, c = np.median(tg) * 1e6, np.median(tc) * 1e6
        rows.append((n, g, c, g / c, cert_g, cert_c, scenes))
    return rows


def certified_share(rng, count):
    certified, statuses, times = 0, {}, []
    for k in range(count):
        n = int(rng.integers(10, 51))
        s = rig_scene(
            rng,
            n,
            noise_px=rng.uniform(0, 10),
            random_share=rng.uniform(0.2, 0.5) if k % 4 == 0 else 0.0,
        )
        t0 = time.perf_counter()
        r = sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"])
        times.append(time.perf_counter() - t0)
        certified += r.certified
        key = f"{r.status} ({r.certificate})"
        statuses[key] = statuses.get(key, 0) + 1
    return certified, statuses, float(np.median(times) * 1e6)


def ransac_vs_poselib(rng, trials, ratios, n):
    poselib = common.load_poselib()
    rows = []
    for ratio in ratios:
        st = {"sospnp": ([], [], []), "poselib": ([], [], [])}
        agree = 0
        for k in range(trials):
            s = rig_scene(rng, n, noise_px=1.0, n_cams=3, outliers=ratio)
            rig = s["rig"]

            def ok(R, t, s=s):
                return (
                    common.rotation_angle_deg(R, s["R"]) < 0.5
                    and np.linalg.norm(t - s["t"]) < 0.02 * np.linalg.norm(s["t"]) + 0.02
                )

            t0 = time.perf_counter()
            r = sospnp.estimate_generalized_pose_ransac(
                s["X"], s["px"], s["cam"], rig, threshold_px=4.0, seed=k
            )
            st["sospnp"][0].append(r.success and ok(r.R, r.t))
            st["sospnp"][1].append(time.perf_counter() - t0)
            st["sospnp"][2].append(r.certified)
            if poselib is None:
                continue
            p2d = [s["px"][s["cam"] == j] for j in range(3)]
            p3d = [s["X"][s["cam"] == j] for j in range(3)]
            ext = []
            for Rc, tc in rig.cam_from_rig:
                p = poselib.CameraPose()
                p.R, p.t = Rc, tc
                ext.append(p)
            cams = [
                {"model": "PINHOLE", "width": 800, "height": 800, "params": [F, F, 0.0, 0.0]}
            ] * 3
            t0 = time.perf_counter()
            pose, info = poselib.estimate_generalized_absolute_pose(
                p2d, p3d, ext, cams, {"max_reproj_error": 4.0}, {}
            )
            st["poselib"][1].append(time.perf_counter() - t0)
            st["poselib"][0].append(ok(pose.R, pose.t))
            theirs = np.zeros(n, bool)
            for j in range(3):
                theirs[np.flatnonzero(s["cam"] == j)] = np.asarray(info["inliers"][j], bool)
            agree += (r.inliers != theirs).sum() <= 2
        rows.append((ratio, st, agree, trials))
    return rows, poselib is not None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rigs", type=int, default=1000)
    ap.add_argument("--ransac-trials", type=int, default=30)
    ap.add_argument("--scenes", type=int, default=20, help="scenes per n for the time ratio")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--ns", default="10,20,50,100,1000", help="comma-separated n for the time ratio"
    )
    ap.add_argument(
        "--extra-ns",
        default="10000",
        help="more n for the time ratio, drawn from their own generator (seed + 1) so "
        "that the scenes of the other sections do not depend on them; '' for none",
    )
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)

    lines = [
        "# Multi-camera rigs: certified generalized PnP",
        "",
        f"Command: `python bench/bench_generalized.py --rigs {args.rigs} --ransac-trials "
        f"{args.ransac_trials} --scenes {args.scenes} --seed {args.seed} --ns {args.ns} "
        f"--extra-ns '{args.extra_ns}'`; "
        f"{platform.processor() or platform.machine()}, {platform.python_version()}, "
        f"sospnp {sospnp.__version__}; load average at start {common.loadavg()} (a loaded "
        "machine slows rig and central alike: they are timed interleaved).",
        "",
        "Rigs: 2-4 pinhole cameras (f = 800 px) within a 1 m cube, yawed up to +-60 deg, "
        "points "
        "4-10 m in front of a random camera.",
        "",
    ]

    ns = tuple(int(v) for v in args.ns.split(","))
    rows = time_ratio(rng, ns, args.scenes)
    if args.extra_ns:
        extra = tuple(int(v) for v in args.extra_ns.split(","))
        rows += time_ratio(np.random.default_rng(args.seed + 1), extra, args.scenes)
    lines += [
        "## Time per certified solve: rig vs central at the same n",
        "",
        "Native loops (_bench.bench_generalized_loop, _bench.bench_solve_loop), method auto, "
        "median over scenes of the best of 3 loop timings, rig and central interleaved. "
        "Rig: the scene above (2-4 cameras), 1 px noise; central: the same generator with "
        "one camera (every ray from one centre), same n, depths and noise.",
        "",
        "| n | rig (us) | central (us) | ratio | rig certified | central certified |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for n, g, c, ratio, cg, cc, m in rows:
        lines.append(
            f"| {n} | {common.fmt_us(g)} | {common.fmt_us(c)} | {ratio:.2f}x | "
            f"{cg}/{m} | {cc}/{m} |"
        )
    lines.append("")

    cert, statuses, med = certified_share(rng, args.rigs)
    lines += [
        "## Certified share on random rigs",
        "",
        f"{args.rigs} rigs, n = 10-50, noise 0-10 px, every 4th with 20-50% random rays: "
        f"certified {cert}/{args.rigs} ({100 * cert / args.rigs:.2f}%); statuses "
        f"{dict(sorted(statuses.items()))} (status (certificate)); median time "
        f"{common.fmt_us(med)} us per solve "
        "(Python call). The global minimum against an independent many-start search is "
        "checked by tests/cpp/test_generalized.cc (1000 rigs) and "
        "tests/python/test_generalized.py.",
        "",
    ]

    rrows, have_pl = ransac_vs_poselib(rng, args.ransac_trials, (0.3, 0.5), 100)
    lines += [
        "## LO-RANSAC vs PoseLib's generalized estimator",
        "",
        "100 observations over 3 cameras, 1 px noise, a share replaced by uniform pixels; "
        "threshold 4 px; success: rotation error < 0.5 deg and translation error < 2% of "
        "|t| + 2 cm. sospnp: estimate_generalized_pose_ransac (gP3P + MSAC + certified "
        "re-solves, no LM); PoseLib: estimate_generalized_absolute_pose (gP3P + LO-RANSAC "
        "+ bundle adjustment). Time: median wall time of the Python call.",
        "",
    ]
    if not have_pl:
        lines.append("PoseLib not importable: peer columns missing.")
    lines += [
        "| outliers | sospnp success | sospnp certified | PoseLib success | inliers agree "
        "(<= 2 differ) | sospnp (ms) | PoseLib (ms) | ratio |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for ratio, st, agree, m in rrows:
        ts = np.median(st["sospnp"][1]) * 1e3
        tp = np.median(st["poselib"][1]) * 1e3 if st["poselib"][1] else float("nan")
        lines.append(
            f"| {int(100 * ratio)}% | {sum(st['sospnp'][0])}/{m} | "
            f"{sum(st['sospnp'][2])}/{m} | {sum(st['poselib'][0])}/{m} | {agree}/{m} | "
            f"{ts:.2f} | {tp:.2f} | {ts / tp:.2f}x |"
        )
    lines.append("")
    text = "\n".join(lines)
    print(text)
    if args.write:
        out = common.RESULTS / "generalized.md"
        out.write_text(text + "\n")
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
