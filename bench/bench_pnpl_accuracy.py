"""Accuracy of points and lines (PnPL) against the peers: sospnp.solve_pnpl + LM vs PoseLib's
pnpl vs CvxPnPL, on the synthetic protocol of Vakhitov, Funke and Moreno-Noguer (ECCV 2016).

    python bench/bench_pnpl_accuracy.py --quick     # a smoke run (< 1 min)
    python bench/bench_pnpl_accuracy.py [--trials 100] [--seed 2016] [--write]

Protocol: the scene generator of Vakhitov et al.'s released MATLAB code (the ``pnpl`` toolbox,
``model/+model/setup_3d_scene.m``), ported here, with the camera of the issue and of the EPnP
protocol: f = 800 px (their scripts use 500), principal point (320, 240), 640x480.

* Points: camera-frame points uniform in the box [-2,2]x[-2,2]x[4,8], each redrawn until its
  noisy pixel is inside the image.
* Lines: a direction uniform in [-2,2]^3 (normalised), a centre in the box; two segments of
  that line: the model's (the 3D segment given to the solver) and the observed one (whose
  noisy end pixels are the image segment), each shifted along the line by U[-0.75, 0.75] and
  of length (U[0,1] + 0.5) * 3; a line is redrawn until all four 3D ends are in the box and
  the noisy end pixels in the image. So the image segment is not the projection of the model
  segment, as with real detections: only the image line is common.
* Pose: R = exp([w]x), w ~ N(0, I_3) (their ``rodrigues(randn(3,1))``); the world origin at the
  centroid of the camera-frame points and model segment ends (t = that centroid).
* Noise: Gaussian, sigma px on both coordinates of every point's pixel and segment end pixel.
* Errors (their ``cal_pose_err``): rotation, the largest angle between matching columns of
  R_est and R_true (deg); translation, |t_est - t_true| / |t_true| (%). Medians over the trials;
  a method that returns no pose counts as an infinite error (the "fails" column counts them).
  For a method that returns several poses the one closest to the truth is taken (their
  ``choose_best_solution``): only CvxPnPL returns several.

Sweeps (theirs: ``main/main_lines_pts_noise.m``, ``main_lines_pts_small_number.m``):
(a) 6 points + 10 lines, sigma = 0, 0.5, ..., 4 px; (b) n points + n lines, n = 6 ... 15, sigma
= 1 px; (c) six items in every mix, 6+0 ... 0+6, sigma = 1 px (their ``..._number_min.m`` does
the minimal 3+0 ... 0+3). Their trials: 100 (a), 500 (b); here --trials (default 100) each.

Methods, on the same scenes:

* ``sospnp+LM``: ``sospnp.solve_pnpl(X, x, L, l2, K, refine="lm")``: the certified optimum of
  the object-space cost, then LM on the points' reprojection error and the distances of the
  model segments' projected ends to the observed image lines (pixels).
* ``sospnp``: the certified solve alone (no LM).
* ``PoseLib``: PoseLib's ``estimate_absolute_pose_pnpl`` with thresholds of 1e6 px (every point
  and line an inlier), so its RANSAC is its minimal solvers (P3P, P2P1LL, P1P3LL, P3LL: the best
  of its default 1000 samples by score) followed by its bundle adjustment on all points and
  lines; loss "TRIVIAL" (plain least squares, the cost of sospnp's LM). PoseLib's other
  options are its defaults (seed 0).
* ``CvxPnPL``: ``cvxpnpl.pnpl(x, l2, X, L, K)`` (Agostinho, Gomes and Bernardino 2019; the
  package's defaults: SCS, eps 1e-9, 2500 iterations); no refinement.

Time: the median and the fastest wall time of one call (Python included), in the same run as the
errors, each method in its own pass over the scenes; the ratio sospnp+LM / CvxPnPL of each.
``--write`` writes bench/results/pnpl_accuracy.md and pnpl_accuracy.png (median errors against
noise, sweep (a)) and links them from the end of bench/results/pnpl.md.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import sospnp  # noqa: E402

F, CX, CY, WIDTH, HEIGHT = 800.0, 320.0, 240.0, 640, 480
K = np.array([[F, 0.0, CX], [0.0, F, CY], [0.0, 0.0, 1.0]])
LO, HI = np.array([-2.0, -2.0, 4.0]), np.array([2.0, 2.0, 8.0])
SEG_LEN, SHIFT = 3.0, 1.5  # their segLenBig and segLenShiftScale
NOISES = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
NUMBERS = tuple(range(6, 16))
MIXES = ((6, 0), (5, 1), (4, 2), (3, 3), (2, 4), (1, 5), (0, 6))
QUICK = {"noises": (0.0, 2.0, 4.0), "numbers": (6, 10), "mixes": ((3, 3),), "trials": 6}
RESULTS = Path(__file__).resolve().parent / "results"
LINK_MARK = "<!-- pnpl_accuracy: written by bench/bench_pnpl_accuracy.py --write -->"


# ---- the scene (Vakhitov et al.'s setup_3d_scene) -------------------------------------------


def _pixels(xc, rng, sigma):
    return (
        F * xc[..., :2] / xc[..., 2:]
        + np.array([CX, CY])
        + sigma * rng.standard_normal(xc.shape[:-1] + (2,))
    )


def _in_image(px):
    return bool(np.all(np.abs(px - np.array([CX, CY])) <= np.array([WIDTH, HEIGHT]) / 2))


def _point(rng, sigma):
    while True:
        xc = rng.uniform(LO, HI)
        px = _pixels(xc, rng, sigma)
        if _in_image(px):
            return xc, px


def _line(rng, sigma):
    """(model segment ends (2, 3), observed end pixels (2, 2)), camera frame."""
    d = rng.uniform(-2, 2, 3)
    d /= np.linalg.norm(d)
    while True:
        mid = rng.uniform(LO, HI)
        segs = []
        for _ in range(2):  # the model's segment, then the observed one
            c = mid + SHIFT * (2 * rng.random() - 1) * 0.5 * d
            half = 0.5 * (rng.random() + 0.5) * SEG_LEN * d
            segs.append(np.stack([c + half, c - half]))
        px = _pixels(segs[1], rng, sigma)
        ends = np.concatenate(segs)
        if np.all((ends >= LO) & (ends <= HI)) and _in_image(px):
            return segs[0], px


def scene(rng, n_points, n_lines, sigma):
    """World points X (n, 3), pixels x (n, 2), model lines L (m, 2, 3), image segments l2
    (m, 2, 2), and the true (R, t) with x_cam = R X + t."""
    pts = [_point(rng, sigma) for _ in range(n_points)]
    lines = [_line(rng, sigma) for _ in range(n_lines)]
    xc = np.array([p[0] for p in pts]).reshape(-1, 3)
    lc = np.array([seg[0] for seg in lines]).reshape(-1, 2, 3)
    t = np.concatenate([xc, lc.reshape(-1, 3)]).mean(axis=0)
    w = rng.standard_normal(3)
    R = _expm(w)
    X, L = (xc - t) @ R, (lc - t) @ R
    x = np.array([p[1] for p in pts]).reshape(-1, 2)
    l2 = np.array([seg[1] for seg in lines]).reshape(-1, 2, 2)
    return X, x, L, l2, R, t


def _expm(w):
    th = np.linalg.norm(w)
    k = w / th
    S = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * S + (1 - np.cos(th)) * S @ S


def pose_errors(R, t, R_true, t_true):
    """Their cal_pose_err: (largest column angle, deg; |dt| / |t_true|, %)."""
    if R is None or not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        return np.inf, np.inf
    c = np.clip(np.sum(R * R_true, axis=0), -1.0, 1.0)
    rel = np.linalg.norm(t - t_true) / np.linalg.norm(t_true)
    return float(np.degrees(np.max(np.arccos(c)))), float(100 * rel)


# ---- the methods ----------------------------------------------------------------------------


def _sospnp_lm(X, x, L, l2):
    r = sospnp.solve_pnpl(X, x, L, l2, K, refine="lm")
    return [(r.R, r.t)]


def _sospnp(X, x, L, l2):
    r = sospnp.solve_pnpl(X, x, L, l2, K)
    return [(r.R, r.t)]


def _poselib_method(poselib):
    cam = {"model": "PINHOLE", "width": WIDTH, "height": HEIGHT, "params": [F, F, CX, CY]}
    ransac = {"max_reproj_error": 1e6, "max_epipolar_error": 1e6, "seed": 0}
    bundle = {"loss_type": "TRIVIAL"}

    def run(X, x, L, l2):
        args = (x, X, l2[:, 0], l2[:, 1], L[:, 0], L[:, 1], cam, ransac, bundle)
        pose, _ = poselib.estimate_absolute_pose_pnpl(*args)
        return [(pose.R, pose.t)]

    return run


def _cvxpnpl_method(cvxpnpl):
    def run(X, x, L, l2):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "not certifiably optimal" (its own check)
            return cvxpnpl.pnpl(x, l2, X, L, K)

    return run


def methods() -> dict:
    """name -> fn(X, x, L, l2) -> [(R, t), ...]; a peer that is not installed is left out."""
    out = {"sospnp+LM": _sospnp_lm, "sospnp": _sospnp}
    poselib = common.load_poselib()
    if poselib is not None:
        out["PoseLib"] = _poselib_method(poselib)
    try:
        import cvxpnpl

        out["CvxPnPL"] = _cvxpnpl_method(cvxpnpl)
    except ImportError:
        print("(cvxpnpl is not installed: pip install cvxpnpl; CvxPnPL left out)")
    return out


# ---- a configuration: trials of every method on the same scenes -----------------------------


def run_config(seed, n_points, n_lines, sigma, trials, meths):
    """{method: (rotation errors, translation errors, seconds per call)} over `trials` scenes,
    the same for every method; one method at a time over all of them (so that no peer's
    threads or caches sit in another's timing)."""
    rng = np.random.default_rng([seed, n_points, n_lines, int(round(100 * sigma))])
    scenes = [scene(rng, n_points, n_lines, sigma) for _ in range(trials)]
    out = {}
    for name, fn in meths.items():
        er, et, dt = [], [], []
        for X, x, L, l2, R, t in scenes:
            t0 = time.perf_counter()
            try:
                sols = fn(X, x, L, l2)
            except Exception:  # noqa: BLE001 (a peer that fails on a scene: no pose)
                sols = []
            dt.append(time.perf_counter() - t0)
            errs = [pose_errors(Ri, ti, R, t) for Ri, ti in sols] or [(np.inf, np.inf)]
            e = min(errs, key=lambda e: e[0] + e[1])  # their choose_best_solution
            er.append(e[0]), et.append(e[1])
        out[name] = (np.asarray(er), np.asarray(et), np.asarray(dt))
    return out


def summary(res):
    """{method: (median rot deg, median t %, median us, fails, fastest us)}."""
    return {
        k: (
            float(np.median(er)),
            float(np.median(et)),
            1e6 * float(np.median(dt)),
            int(np.sum(~np.isfinite(er))),
            1e6 * float(np.min(dt)),
        )
        for k, (er, et, dt) in res.items()
    }


def table(title, key_name, rows):
    """rows: [(key, summary)] -> a markdown table: per method median rot / t error, time."""
    names = list(rows[0][1])
    head = (
        f"| {key_name} | "
        + " | ".join(f"{n}: rot (deg) / t (%)" for n in names)
        + " | "
        + " | ".join(f"{n} (us)" for n in names)
    )
    has_cvx = "CvxPnPL" in names
    head += " | time / CvxPnPL's: median (min) | fails |" if has_cvx else " | fails |"
    lines = [f"### {title}", "", head, "|" + " --- |" * (head.count("|") - 1)]
    for key, s in rows:
        cells = [f"{s[n][0]:.4f} / {s[n][1]:.4f}" for n in names]
        cells += [f"{s[n][2]:.0f} ({s[n][4]:.0f})" for n in names]
        if has_cvx:
            a, c = s["sospnp+LM"], s["CvxPnPL"]
            cells.append(f"{a[2] / c[2]:.4f} ({a[4] / c[4]:.4f})")
        fails = ", ".join(f"{n} {s[n][3]}" for n in names if s[n][3])
        lines.append(f"| {key} | " + " | ".join(cells) + f" | {fails or '0'} |")
    return "\n".join(lines)


def worse_than_peers(rows, rel=1e-3, floor=1e-6):
    """The (key, peer, what, ours, theirs) where sospnp+LM's median is above a peer's by more
    than rel (relative) and floor (absolute: deg, %; noiseless scenes give errors ~1e-14)."""
    out = []
    for key, s in rows:
        for peer in ("PoseLib", "CvxPnPL"):
            if peer not in s:
                continue
            for i, what in ((0, "rotation"), (1, "translation")):
                if s["sospnp+LM"][i] > (1 + rel) * s[peer][i] + floor:
                    out.append((key, peer, what, s["sospnp+LM"][i], s[peer][i]))
    return out


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = [k for k, _ in rows]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for i, (ax, label) in enumerate(
        zip(axes, ("median rotation error (deg)", "median translation error (%)"))
    ):
        for name in rows[0][1]:  # PoseLib dashed over sospnp+LM: they reach the same minimum
            style = {"PoseLib": dict(ls="--", marker="x", lw=1.2)}.get(name, dict(marker="o"))
            lw = 4 if name == "sospnp+LM" else style.pop("lw", 1.5)
            ax.plot(xs, [s[name][i] for _, s in rows], label=name, lw=lw, **style)
        ax.set_xlabel("image noise sigma (px)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle("6 points + 10 lines (Vakhitov et al. 2016 protocol, f = 800 px)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def link_from_pnpl_md(path=RESULTS / "pnpl.md"):
    """The section at the end of pnpl.md that links the accuracy results (replaced, not
    repeated: bench_pnpl.py --write rewrites the file without it)."""
    text = path.read_text() if path.exists() else "# Points and lines\n"
    text = text.split(LINK_MARK)[0].rstrip() + "\n\n"
    text += (
        f"{LINK_MARK}\n## Accuracy against PoseLib and CvxPnPL\n\n"
        "Median rotation and translation errors on the protocol of Vakhitov et al. (ECCV 2016), "
        "sospnp + LM against PoseLib's pnpl and CvxPnPL, and the times: "
        "[pnpl_accuracy.md](pnpl_accuracy.md) (written by `bench/bench_pnpl_accuracy.py "
        "--write`; the command and settings are in it)."
        "\n\n![median errors against noise](pnpl_accuracy.png)\n"
    )
    path.write_text(text)


def sweeps(a, meths):
    """The three sweeps (the docstring) -> [(title, key name, rows)]."""
    q = QUICK if a.quick else {}
    noises = q.get("noises", NOISES)
    numbers = q.get("numbers", NUMBERS)
    mixes = q.get("mixes", MIXES)
    out = []
    rows = [(s, summary(run_config(a.seed, 6, 10, s, a.trials, meths))) for s in noises]
    out.append(("(a) 6 points + 10 lines against noise", "sigma (px)", rows))
    rows = [
        (f"{n} + {n}", summary(run_config(a.seed, n, n, 1.0, a.trials, meths))) for n in numbers
    ]
    out.append(("(b) n points + n lines, sigma = 1 px", "points + lines", rows))
    rows = [
        (f"{n} + {m}", summary(run_config(a.seed, n, m, 1.0, a.trials, meths))) for n, m in mixes
    ]
    out.append(("(c) six items, every mix, sigma = 1 px", "points + lines", rows))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="few settings and trials (< 1 min)")
    ap.add_argument("--trials", type=int, default=None, help="scenes per setting (default 100)")
    ap.add_argument("--seed", type=int, default=2016)
    ap.add_argument("--write", action="store_true", help="write results/pnpl_accuracy.md + PNG")
    ap.add_argument("--out", type=Path, default=RESULTS, help="folder of --write's files")
    a = ap.parse_args(argv)
    if a.trials is None:
        a.trials = QUICK["trials"] if a.quick else 100
    meths = methods()
    results = sweeps(a, meths)
    tables = [table(title, key, rows) for title, key, rows in results]
    worse = [w for _, _, rows in results for w in worse_than_peers(rows)]
    verdict = (
        "\n".join(
            f"- {key}: sospnp+LM's median {what} error {ours:.4g} > {peer}'s {theirs:.4g}"
            for key, peer, what, ours, theirs in worse
        )
        or "- sospnp+LM's medians are no worse than PoseLib's and CvxPnPL's in every setting."
    )
    both = [s for _, _, rows in results for _, s in rows if "CvxPnPL" in s]
    med = [s["sospnp+LM"][2] / s["CvxPnPL"][2] for s in both]
    fast = [s["sospnp+LM"][4] / s["CvxPnPL"][4] for s in both]
    timing = (
        f"\n\nTime of sospnp+LM / CvxPnPL over all settings: medians of one call "
        f"{min(med):.4f} to {max(med):.4f}, fastest calls {min(fast):.4f} to {max(fast):.4f} "
        "(the same run; on a loaded machine a call of a few ms is preempted more often than "
        "one of tens of us, which favours sospnp in the medians; the fastest calls are less "
        "affected, but each is on that method's easiest scene)."
        if both
        else ""
    )
    body = (
        "\n\n".join(tables)
        + timing
        + "\n\nWhere sospnp+LM's median is above a peer's (by more than 0.1% + 1e-6):\n\n"
        + verdict
    )
    print(body)
    if a.write:
        a.out.mkdir(parents=True, exist_ok=True)
        cmd = "python bench/bench_pnpl_accuracy.py " + " ".join(
            argv if argv is not None else sys.argv[1:]
        )
        versions = _versions()
        (a.out / "pnpl_accuracy.md").write_text(
            f"# Points and lines: accuracy against the peers\n\n`{cmd.strip()}` on "
            f"{platform.processor() or platform.machine()} (load {common.loadavg()}), "
            f"{versions}; {a.trials} trials a setting, seed {a.seed}. Protocol, methods "
            f"and metrics: bench/bench_pnpl_accuracy.py's docstring. Errors: medians of "
            f"the rotation error (deg) and of the relative translation error (%); times: "
            f"medians of one call (us). sospnp+LM and PoseLib minimise the same cost (the "
            f"points' reprojection error and the distances of the observed segment ends to the "
            f"projected lines) from different starts and reach the same minimum: their medians "
            f"agree.\n\n{body}\n\n![median errors against noise]"
            f"(pnpl_accuracy.png)\n"
        )
        plot(results[0][2], a.out / "pnpl_accuracy.png")
        if a.out.resolve() == RESULTS.resolve():
            link_from_pnpl_md()
        print(f"wrote {a.out / 'pnpl_accuracy.md'} and pnpl_accuracy.png")
    return 0


def _versions():
    out = [f"sospnp {sospnp.__version__}"]
    poselib = common.load_poselib()
    if poselib is not None:
        out.append(f"PoseLib {getattr(poselib, '__version__', '-')}")
    try:
        import cvxpnpl

        out.append(f"cvxpnpl {cvxpnpl.__version__}")
    except ImportError:
        pass
    return ", ".join(out)


if __name__ == "__main__":
    sys.exit(main())
