"""Accuracy against peers: sospnp vs OpenCV (EPnP, SQPnP, iterative LM, IPPE) vs PoseLib.

    python bench/bench_accuracy.py --quick          # 20 trials, few sweep points (< 40 s)
    python bench/bench_accuracy.py                  # 200 trials per sweep point
    python bench/bench_accuracy.py --write          # also write results/accuracy.md + PNGs
    python bench/bench_accuracy.py --trials 500 --seed 7 --out /tmp/acc --write

The protocol of the EPnP (Lepetit et al. 2009), OPnP (Zheng et al. 2013) and SQPnP (Terzakis
and Lourakis 2020) papers.  Camera f = 800 px, principal point (320, 240), 640x480 (points
are not clipped to the image, as in those papers); Gaussian pixel noise of sigma px on both
coordinates; seeded and deterministic.  Three scenes:

* ``ordinary``: camera-frame points uniform in the box [-2,2]x[-2,2]x[4,8]; random rotation
  (uniform on SO(3)); t = the centroid of the camera-frame points (as OPnP's scripts), so the
  world points, world = R^T (X_cam - t), are centred on the origin and |t| is about 6.
* ``planar``: world points uniform on the square [-2,2]^2 of the plane z = 0; the camera centre
  at distance d ~ U[4,8] from a look-at point ~ U[-0.5,0.5]^2 on the plane, in a direction
  uniform on the spherical cap within 60 degrees of the plane normal, its optical axis through
  the look-at point, random roll.  All points are in front of the camera (depth > 0.9).
* ``quasi_singular``: as ``ordinary`` with the camera-frame box [1,2]x[1,2]x[4,8].

Two sweeps per scene: (a) n = 4 ... 200 at 2 px noise, (b) noise 0 ... 10 px at n = 50.

Methods (columns):

* ``sos-relax``, ``sos-slices``, ``sos-auto``: ``sospnp.solve_pnp(X, x, K, method=m)`` with
  m = "relaxation" (Algorithm 1), "slices" (Algorithm 2, 100 slices, native threads on all
  cores) and "auto" (Algorithm 1, Algorithm 2 when not certified).
* ``EPnP``, ``SQPnP``, ``Iterative``, ``IPPE``: ``cv2.solvePnP(X, x, K, None, flags=...)`` with
  SOLVEPNP_EPNP, SOLVEPNP_SQPNP, SOLVEPNP_ITERATIVE (OpenCV's LM on reprojection error from a
  DLT / homography start) and SOLVEPNP_IPPE (planar scene only).
* ``PL-LM``: ``poselib.refine_absolute_pose`` (LM on reprojection error, loss "TRIVIAL", i.e.
  plain least squares) started from the cv2 EPnP pose; its time includes that EPnP call.
* ``PL-RANSAC``: ``poselib.estimate_absolute_pose`` with max_reproj_error = 4 sigma + 2 px (all
  points are inliers), PoseLib's default RANSAC and bundle options otherwise (seed 0).

Metrics, per trial and method (medians and means are over the trials where the method
returned a pose):

* rotation error: the angle of R_est R_true^T, in degrees;
* translation error: |t_est - t_true| / |t_true|, in percent;
* cost excess: Eq. (1), the object-space cost
  cost(R) = sum_i |(I - u_i u_i^T)(R p_i + t*(R))|^2, with u_i the unit bearings of the NOISY
  pixels and t*(R) the closed-form optimal translation for R, computed here with numpy from
  each method's R; relative to the trial's global minimum c_min = the least such cost over the
  methods' poses that are in front of the camera and sospnp auto's reported ``result.cost``
  (when its pose is in front): (cost - c_min) / max(c_min, floor),
  floor = 1e-12 sum_i |X_cam,i|^2 (for noise 0, where c_min is round-off).  A method whose
  excess is ~1e-16 found the global minimum; "> 1e-6" counts trials where a method's pose is
  measurably above it;
* behind camera: the pose (R, t*(R)) puts a point at depth <= 0.  Eq. (1) ignores the sign of
  the depth, so its unconstrained minimum can be a mirror pose with every point behind the
  camera (it happens at n = 4..6, mostly in ``quasi_singular``); sospnp then reports status
  "behind_camera" and returns the best in-front minimiser it found, if any.  Such poses are
  counted and left out of the cost excess; their rotation error (~180 deg) stays in the error
  statistics, since it is what the method returned;
* failures: the call raised (e.g. cv2.error: ITERATIVE's DLT needs n >= 6 non-planar points),
  returned retval False or a non-finite pose;
* time: microseconds per successful call (time.perf_counter around the call, Python overhead
  included, after a few untimed warm-up calls), from the n sweep (2 px noise); on a shared
  machine these are indicative only;
* certified: share of trials where sospnp's ``result.certified`` is True (relaxation, auto).

Costs minimised differ: sospnp (and, up to its own weighting, SQPnP) minimise the object-space
cost Eq. (1); ``Iterative`` and ``PL-LM`` / ``PL-RANSAC`` minimise reprojection error (the
maximum-likelihood cost for Gaussian pixel noise), so they may be a little more accurate while
being above Eq. (1)'s minimum.  EPnP minimises neither.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE / "results"
sys.path.insert(0, str(HERE))

import common  # noqa: E402

F, CX, CY, K_MAT = common.F, common.CX, common.CY, common.K_MAT
WIDTH, HEIGHT = 640, 480

SCENES = ("ordinary", "planar", "quasi_singular")
N_VALUES = (4, 6, 8, 10, 15, 20, 30, 50, 100, 200)
NOISE_VALUES = tuple(float(s) for s in range(11))
N_QUICK = (4, 10, 50, 200)
NOISE_QUICK = (0.0, 2.0, 5.0, 10.0)
SWEEP_NOISE = 2.0  # px, for the n sweep
SWEEP_N = 50  # points, for the noise sweep
DEFAULT_TRIALS = 200
QUICK_TRIALS = 20
EXCESS_TOL = 1e-6  # relative cost excess counted as "above the global minimum"
FLOOR_REL = 1e-12


# --------------------------------------------------------------------------------------------
# Scenes
# --------------------------------------------------------------------------------------------

Instance = common.Instance


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniform on SO(3), from a uniform unit quaternion (w, x, y, z), normalised once."""
    return common.random_rotation(rng, "unit", normalisations=1)


def make_instance(scene: str, n: int, noise: float, rng: np.random.Generator) -> Instance:
    """common.accuracy_instance with this benchmark's rotation draw."""
    return common.accuracy_instance(scene, n, noise, rng, rotation=random_rotation)


def trial_rng(seed: int, scene: str, sweep: str, value: float) -> np.random.Generator:
    """One stream per sweep point, keyed by its value: --quick's points reuse the full run's."""
    key = [seed, SCENES.index(scene), 0 if sweep == "n" else 1, round(1000 * value)]
    return np.random.default_rng(np.random.SeedSequence(key))


# --------------------------------------------------------------------------------------------
# Metrics (vectorised over methods and points)
# --------------------------------------------------------------------------------------------


def optimal_costs(Rs: np.ndarray, X: np.ndarray, u: np.ndarray):
    """Eq. (1) at each rotation of Rs (m x 3 x 3) with its closed-form optimal translation.

    cost(R) = sum_i |Q_i (R p_i + t)|^2, Q_i = I - u_i u_i^T, t = -(sum Q_i)^-1 sum Q_i R p_i.
    Returns the m costs and the m smallest depths (z of R p_i + t; <= 0: behind the camera).
    """
    n = len(X)
    A = n * np.eye(3) - u.T @ u  # sum_i Q_i
    Rp = np.einsum("mij,nj->mni", Rs, X)  # m x n x 3
    QRp = Rp - u[None] * np.einsum("mni,ni->mn", Rp, u)[..., None]
    t = -np.linalg.solve(A, QRp.sum(axis=1).T).T  # m x 3
    Qt = t[:, None, :] - u[None] * (t @ u.T)[..., None]
    res = QRp + Qt
    return np.einsum("mni,mni->m", res, res), (Rp[:, :, 2] + t[:, None, 2]).min(axis=1)


def rotation_errors_deg(Rs: np.ndarray, R_true: np.ndarray) -> np.ndarray:
    """Angle of R_est R_true^T (atan2 form: accurate near 0 and near 180 degrees)."""
    M = Rs @ R_true.T
    s = 0.5 * np.linalg.norm(
        np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], 1),
        axis=1,
    )
    c = 0.5 * (np.trace(M, axis1=1, axis2=2) - 1.0)
    return np.degrees(np.arctan2(s, c))


# --------------------------------------------------------------------------------------------
# The contenders
# --------------------------------------------------------------------------------------------


@dataclass
class Method:
    key: str  # short column name
    label: str  # legend label
    fn: Callable | None  # Instance -> (R, t, info dict); None: not available
    why: str = ""  # why not available
    planar_only: bool = False
    style: dict = field(default_factory=dict)

    def applies(self, scene: str) -> bool:
        return scene == "planar" or not self.planar_only


class SolveFailed(RuntimeError):
    pass


def failure_types() -> tuple:
    """What a failed solve raises: cv2.error, ValueError from sospnp, RuntimeError, ..."""
    base = (
        SolveFailed,
        RuntimeError,
        ValueError,
        TypeError,
        ArithmeticError,
        np.linalg.LinAlgError,
    )
    try:
        import cv2
    except ImportError:
        return base
    return (*base, cv2.error)


def build_methods() -> list[Method]:
    methods: list[Method] = []
    sos_style = {"linestyle": "-", "linewidth": 2.0}
    try:
        import sospnp
    except ImportError as exc:  # also a broken extension
        sospnp, sos_why = None, f"sospnp not importable: {exc}"
    for key, m, marker in (
        ("sos-relax", "relaxation", "o"),
        ("sos-slices", "slices", "s"),
        ("sos-auto", "auto", "*"),
    ):

        def solve(inst, m=m):
            r = sospnp.solve_pnp(inst.points3d, inst.points2d, K_MAT, method=m)
            return r.R, r.t, {"certified": bool(r.certified), "cost": float(r.cost)}

        methods.append(
            Method(
                key,
                f"sospnp {m}",
                solve if sospnp else None,
                "" if sospnp else sos_why,
                style={**sos_style, "marker": marker},
            )
        )
    try:
        import cv2
    except ImportError as exc:
        cv2, cv_why = None, f"cv2 not importable: {exc}"

    def cv_solver(flag_name):
        def solve(inst):
            ok, rvec, tvec = cv2.solvePnP(
                inst.points3d, inst.points2d, K_MAT, None, flags=getattr(cv2, flag_name)
            )
            if not ok:
                raise SolveFailed(f"solvePnP({flag_name}) returned False")
            return cv2.Rodrigues(rvec)[0], tvec.ravel(), None

        return solve

    for key, flag, marker, planar in (
        ("EPnP", "SOLVEPNP_EPNP", "v", False),
        ("SQPnP", "SOLVEPNP_SQPNP", "^", False),
        ("Iterative", "SOLVEPNP_ITERATIVE", "<", False),
        ("IPPE", "SOLVEPNP_IPPE", ">", True),
    ):
        ok = cv2 is not None and hasattr(cv2, flag)
        why = "" if ok else (cv_why if cv2 is None else f"cv2 has no {flag}")
        methods.append(
            Method(
                key,
                f"OpenCV {key}",
                cv_solver(flag) if ok else None,
                why,
                planar_only=planar,
                style={"linestyle": "--", "linewidth": 1.3, "marker": marker},
            )
        )
    try:
        import poselib
    except ImportError as exc:
        poselib, pl_why = None, f"poselib not importable: {exc}"
    camera = {"model": "PINHOLE", "width": WIDTH, "height": HEIGHT, "params": [F, F, CX, CY]}

    def pl_lm(inst):
        ok, rvec, tvec = cv2.solvePnP(
            inst.points3d, inst.points2d, K_MAT, None, flags=cv2.SOLVEPNP_EPNP
        )
        if not ok:
            raise SolveFailed("EPnP start returned False")
        start = poselib.CameraPose()
        start.R = cv2.Rodrigues(rvec)[0]
        start.t = tvec.ravel()
        pose, _ = poselib.refine_absolute_pose(
            inst.points2d, inst.points3d, start, camera, {"loss_type": "TRIVIAL"}
        )
        return pose.R, pose.t, None

    def pl_ransac(inst, noise):
        pose, _ = poselib.estimate_absolute_pose(
            inst.points2d, inst.points3d, camera, {"max_reproj_error": 4.0 * noise + 2.0}, {}
        )
        return pose.R, pose.t, None

    ok = poselib is not None and cv2 is not None
    why = "" if ok else (pl_why if poselib is None else cv_why)
    pl_style = {"linestyle": ":", "linewidth": 1.6}
    methods.append(
        Method(
            "PL-LM",
            "PoseLib LM from EPnP",
            pl_lm if ok else None,
            why,
            style={**pl_style, "marker": "D"},
        )
    )
    methods.append(
        Method(
            "PL-RANSAC",
            "PoseLib RANSAC",
            pl_ransac if poselib is not None else None,
            "" if poselib is not None else pl_why,
            style={**pl_style, "marker": "x"},
        )
    )
    colors = [
        "#d62728",
        "#ff7f0e",
        "#2ca02c",
        "#1f77b4",
        "#9467bd",
        "#8c564b",
        "#e377c2",
        "#17becf",
        "#7f7f7f",
    ]
    for meth, color in zip(methods, colors):
        meth.style["color"] = color
    return methods


# --------------------------------------------------------------------------------------------
# Running the trials
# --------------------------------------------------------------------------------------------


@dataclass
class PointResult:
    """All trials of one sweep point: arrays indexed [method, trial]; NaN where it failed."""

    value: float
    rot: np.ndarray
    trans: np.ndarray
    excess: np.ndarray
    time_us: np.ndarray
    failed: np.ndarray  # bool
    behind: np.ndarray  # bool: the pose puts a point behind the camera
    certified: np.ndarray  # bool (sospnp relaxation / auto only)
    cost_check: float  # max |auto's reported cost - our Eq. (1)| / max(cost, floor)
    no_front: int  # trials where no method returned a pose in front of the camera


def run_point(scene, sweep, value, methods, trials, seed, errors, progress) -> PointResult:
    m = len(methods)
    rot, trans, excess, time_us = (np.full((m, trials), np.nan) for _ in range(4))
    failed = np.zeros((m, trials), bool)
    behind = np.zeros((m, trials), bool)
    certified = np.zeros((m, trials), bool)
    active = [k for k, meth in enumerate(methods) if meth.fn is not None and meth.applies(scene)]
    auto = next((k for k in active if methods[k].key == "sos-auto"), None)
    n, noise = (int(value), SWEEP_NOISE) if sweep == "n" else (SWEEP_N, float(value))
    rng = trial_rng(seed, scene, sweep, value)
    cost_check, no_front = 0.0, 0
    fails = failure_types()
    for j in range(trials):
        inst = make_instance(scene, n, noise, rng)
        got, Rs, ts = [], [], []
        auto_cost = None
        for k in active:
            meth = methods[k]
            t0 = time.perf_counter()
            try:
                if meth.key == "PL-RANSAC":
                    R, t, info = meth.fn(inst, noise)
                else:
                    R, t, info = meth.fn(inst)
                R, t = np.asarray(R, float), np.asarray(t, float).ravel()
                if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
                    raise SolveFailed("non-finite pose")
            except fails as exc:
                failed[k, j] = True
                errors.setdefault(meth.key, f"{type(exc).__name__}: {str(exc).strip()[:160]}")
                continue
            time_us[k, j] = 1e6 * (time.perf_counter() - t0)
            if info is not None:
                certified[k, j] = info["certified"]
                if k == auto:
                    auto_cost = info["cost"]
            got.append(k)
            Rs.append(R)
            ts.append(t)
        if got:
            Rs_a, ts_a = np.array(Rs), np.array(ts)
            costs, depth = optimal_costs(Rs_a, inst.points3d, inst.bearings)
            front = depth > 0
            behind[got, j] = ~front
            if front.any():
                c_min = float(costs[front].min())
                if auto_cost is not None and front[got.index(auto)]:
                    c_min = min(c_min, auto_cost)
                excess[np.array(got)[front], j] = (costs[front] - c_min) / max(c_min, inst.floor)
            else:
                no_front += 1
            rot[got, j] = rotation_errors_deg(Rs_a, inst.R)
            trans[got, j] = 100.0 * np.linalg.norm(ts_a - inst.t, axis=1) / np.linalg.norm(inst.t)
            if auto_cost is not None:
                mine = costs[got.index(auto)]
                cost_check = max(cost_check, abs(auto_cost - mine) / max(mine, inst.floor))
        progress(1)
    return PointResult(
        value, rot, trans, excess, time_us, failed, behind, certified, cost_check, no_front
    )


def warm_up(methods, seed: int, calls: int = 5) -> None:
    """A few untimed calls of every method (first-call costs: imports, caches, thread pools)."""
    rng = np.random.default_rng(seed + 1)
    for scene in ("ordinary", "planar"):
        inst = make_instance(scene, 10, SWEEP_NOISE, rng)
        for meth in methods:
            if meth.fn is None or not meth.applies(scene):
                continue
            for _ in range(calls):
                try:
                    meth.fn(inst, SWEEP_NOISE) if meth.key == "PL-RANSAC" else meth.fn(inst)
                except failure_types():
                    pass


def run_all(methods, scenes, n_values, noise_values, trials, seed, progress):
    """results[scene]["n" | "noise"] = list of PointResult; errors: first message per method."""
    warm_up(methods, seed)
    errors: dict[str, str] = {}
    results = {}
    for scene in scenes:
        results[scene] = {
            "n": [
                run_point(scene, "n", v, methods, trials, seed, errors, progress) for v in n_values
            ],
            "noise": [
                run_point(scene, "noise", v, methods, trials, seed, errors, progress)
                for v in noise_values
            ],
        }
    return results, errors


def make_progress(total: int):
    try:
        from tqdm import tqdm
    except ImportError:
        return (lambda k: None), (lambda: None)
    bar = tqdm(total=total, file=sys.stderr, unit="trial", mininterval=1.0, leave=False)
    return bar.update, bar.close


# --------------------------------------------------------------------------------------------
# Statistics and tables
# --------------------------------------------------------------------------------------------


def nanstat(a: np.ndarray, how: str) -> float:
    a = a[np.isfinite(a)]
    if a.size == 0:
        return float("nan")
    return float(np.median(a) if how == "median" else np.mean(a))


def fmt(x: float, style: str = "g") -> str:
    if not np.isfinite(x):
        return "-"
    if style == "e":
        return f"{x:.1e}"
    if style == "us":
        return f"{x:,.0f}" if x >= 100 else f"{x:.1f}"
    if style == "pct":
        return f"{x:.0f}" if x >= 10 or x == 0 else f"{x:.1f}"
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e4):
        return f"{x:.2e}"
    return f"{x:.3g}"


def columns(methods, scene):
    return [k for k, m in enumerate(methods) if m.applies(scene)]


def sweep_label(sweep: str, value: float) -> str:
    return f"{int(value)}" if sweep == "n" else f"{value:g}"


def metric_table(methods, cols, sweep, points, title, cell) -> str:
    head = "n" if sweep == "n" else "noise (px)"
    lines = [
        f"**{title}**",
        "",
        f"| {head} | " + " | ".join(methods[k].key for k in cols) + " |",
        "|---:|" + "---:|" * len(cols),
    ]
    for p in points:
        cells = [cell(p, k) if methods[k].fn is not None else "n/a" for k in cols]
        lines.append(f"| {sweep_label(sweep, p.value)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def median_mean(attr, style="g"):
    def cell(p, k):
        a = getattr(p, attr)[k]
        return f"{fmt(nanstat(a, 'median'), style)} ({fmt(nanstat(a, 'mean'), style)})"

    return cell


def above_share(p, k):
    a = p.excess[k][np.isfinite(p.excess[k])]
    return fmt(100.0 * np.mean(a > EXCESS_TOL), "pct") if a.size else "-"


def fail_count(p, k):
    return f"{int(p.failed[k].sum())} / {int(p.behind[k].sum())}"


def certified_share(p, k):
    return fmt(100.0 * np.mean(p.certified[k]), "pct")


def time_cell(p, k):
    return fmt(nanstat(p.time_us[k], "median"), "us")


def scene_tables(methods, scene, res, trials) -> str:
    out = [f"## Scene `{scene}`", "", f"![{scene}](accuracy_{scene}.png)", ""]
    cols = columns(methods, scene)
    sos = [k for k in cols if methods[k].key in ("sos-relax", "sos-auto")]
    sweeps = (("n", f"n sweep, noise {SWEEP_NOISE:g} px"), ("noise", f"noise sweep, n = {SWEEP_N}"))
    for sweep, name in sweeps:
        points = res[sweep]
        out += [f"### {scene}: {name} ({trials} trials per point)", ""]
        specs = [
            ("rotation error, degrees: median (mean)", median_mean("rot")),
            ("translation error, % of |t|: median (mean)", median_mean("trans")),
            (
                "Eq. (1) cost excess over the global minimum, relative: median (mean)",
                median_mean("excess", "e"),
            ),
            (f"trials with cost excess > {EXCESS_TOL:g} (%)", above_share),
            ("failures / poses behind the camera (counts)", fail_count),
        ]
        for title, cell in specs:
            out += [metric_table(methods, cols, sweep, points, title, cell), ""]
        out += [
            metric_table(methods, sos, sweep, points, "sospnp certified (%)", certified_share),
            "",
        ]
    out += [
        metric_table(
            methods,
            cols,
            "n",
            res["n"],
            f"median time per solve, microseconds (noise {SWEEP_NOISE:g} px)",
            time_cell,
        ),
        "",
    ]
    return "\n".join(out)


# --------------------------------------------------------------------------------------------
# Verdict
# --------------------------------------------------------------------------------------------


def pooled(methods, results, attr):
    """method key -> all finite values of attr over every scene, sweep and point."""
    out = {}
    for k, meth in enumerate(methods):
        vals = [
            getattr(p, attr)[k] for res in results.values() for pts in res.values() for p in pts
        ]
        a = np.concatenate(vals) if vals else np.array([])
        out[meth.key] = a[np.isfinite(a)]
    return out


def rotation_ratios(methods, results, ref="sos-auto"):
    """Peer key -> ratios ref's median rotation error / the peer's, at each sweep point with
    noise > 0 (sospnp's own methods are left out: they return the same pose)."""
    keys = [m.key for m in methods]
    if ref not in keys:
        return {}
    kr = keys.index(ref)
    out: dict[str, list[float]] = {}
    for scene, res in results.items():
        for sweep, pts in res.items():
            for p in pts:
                if sweep == "noise" and p.value == 0:
                    continue  # every error is round-off there
                mine = nanstat(p.rot[kr], "median")
                for k in columns(methods, scene):
                    peer = nanstat(p.rot[k], "median")
                    if not keys[k].startswith("sos") and np.isfinite(mine) and peer > 0:
                        out.setdefault(keys[k], []).append(mine / peer)  # NaN > 0 is False
    return out


def behind_note(methods, results, ref="sos-auto") -> str:
    """How often ref's pose is behind the camera while another method's is in front."""
    keys = [m.key for m in methods]
    kr = keys.index(ref)
    total = others = slices = 0
    for res in results.values():
        for pts in res.values():
            for p in pts:
                bad = p.behind[kr]
                front = np.isfinite(p.excess)  # the in-front poses
                total += int(bad.sum())
                others += int((bad & front.any(axis=0)).sum())
                if "sos-slices" in keys:
                    slices += int((bad & front[keys.index("sos-slices")]).sum())
    if not total:
        return ""
    return (
        f"In {others} of those {total} trials another method returned a pose in front of "
        f"the camera (sos-slices did in {slices})."
    )


def verdict(methods, results) -> str:
    """A short paragraph and a table, computed from the data."""
    excess = pooled(methods, results, "excess")
    failed = pooled(methods, results, "failed")
    behind = pooled(methods, results, "behind")
    certified = pooled(methods, results, "certified")
    no_front = sum(p.no_front for res in results.values() for pts in res.values() for p in pts)
    keys = [m.key for m in methods]
    text = []
    auto = excess.get("sos-auto")
    if auto is not None and auto.size:
        total = certified["sos-auto"].size
        n_cert = int(certified["sos-auto"].sum())
        text.append(
            f"Over {total} trials (all scenes and sweep points), sospnp auto is never above the "
            f"trial's global minimum of Eq. (1) among poses in front of the camera by more than "
            f"{auto.max():.1e} (relative; median {np.median(auto):.1e}; "
            f"trials above {EXCESS_TOL:g}: {int(np.sum(auto > EXCESS_TOL))}), it certifies "
            f"{n_cert} ({100 * n_cert / total:.2f}%), and {int(behind['sos-auto'].sum())} of its "
            "poses are behind the camera."
        )
        text.append(behind_note(methods, results))
        sos = [k for k in ("sos-relax", "sos-slices") if excess[k].size]
        if sos:
            text.append(
                "; ".join(
                    f"{k}: trials above {EXCESS_TOL:g}: {int(np.sum(excess[k] > EXCESS_TOL))} (max "
                    f"{excess[k].max():.1e}), poses behind the camera: {int(behind[k].sum())}"
                    for k in sos
                )
                + "."
            )
    if "SQPnP" in excess and excess["SQPnP"].size:
        a = excess["SQPnP"]
        text.append(
            f"SQPnP is above the minimum by more than {EXCESS_TOL:g} in "
            f"{100 * np.mean(a > EXCESS_TOL):.1f}% of its trials and by more than 1e-2 in "
            f"{100 * np.mean(a > 1e-2):.1f}% (median excess {np.median(a):.1e}, max "
            f"{a.max():.1e}): close to, not at, the optimum of Eq. (1)."
        )
    ratios = rotation_ratios(methods, results)
    if ratios:
        geo = {k: float(np.exp(np.mean(np.log(r)))) for k, r in ratios.items()}
        best = max(geo, key=geo.get)
        text.append(
            "Accuracy: the table gives sospnp auto's median rotation error divided by each "
            "peer's (geometric mean over the sweep points with noise > 0; above 1: the peer is "
            f"more accurate).  The most accurate peer by that measure is {best}, where the "
            f"ratio is {geo[best]:.3f}; sospnp auto's median is lower than {best}'s at "
            f"{sum(x < 1 for x in ratios[best])} of {len(ratios[best])} sweep points."
        )
    fails = [f"{k} {int(a.sum())}" for k, a in failed.items() if a.size and a.sum() > 0]
    text.append(
        "Failures: " + (", ".join(fails) if fails else "none") + "; trials where no "
        f"method returned a pose in front of the camera: {no_front}."
    )
    rows = [
        (
            "| method | excess > 1e-6 | > 1e-2 | median excess | max excess | behind camera "
            "| failures | sos-auto / method, median rot. error | sos-auto lower at |"
        ),
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for key in keys:
        a = excess[key]
        if not a.size:
            rows.append(f"| {key} | n/a | n/a | n/a | n/a | n/a | n/a | n/a | n/a |")
            continue
        r = ratios.get(key)
        rcell = f"{np.exp(np.mean(np.log(r))):.3f}" if r else "-"
        lower = f"{sum(x < 1 for x in r)} / {len(r)}" if r else "-"
        rows.append(
            f"| {key} | {100 * np.mean(a > EXCESS_TOL):.1f}% "
            f"| {100 * np.mean(a > 1e-2):.1f}% | {np.median(a):.1e} | {a.max():.1e} "
            f"| {int(behind[key].sum())} | {int(failed[key].sum())} | {rcell} "
            f"| {lower} |"
        )
    return " ".join(t for t in text if t) + "\n\n" + "\n".join(rows)


def headline(methods, results) -> str:
    """Median rotation error at n = 10, 2 px, per scene and method."""
    cols_all = [k for k, m in enumerate(methods)]
    lines = [
        "| scene | " + " | ".join(methods[k].key for k in cols_all) + " |",
        "|---|" + "---:|" * len(cols_all),
    ]
    for scene, res in results.items():
        p = next((q for q in res["n"] if q.value == 10), None)
        if p is None:
            continue
        cells = [
            fmt(nanstat(p.rot[k], "median"))
            if methods[k].applies(scene) and methods[k].fn is not None
            else "n/a"
            for k in cols_all
        ]
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Plots
# --------------------------------------------------------------------------------------------


def _curve(points, k, attr, how):
    return [max(nanstat(getattr(p, attr)[k], how), 1e-16) for p in points]


def plot_scene(methods, scene, res, path: Path, trials: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("rot", "median", "median rotation error (deg)"),
        ("rot", "mean", "mean rotation error (deg)"),
        ("trans", "median", "median translation error (%)"),
        ("trans", "mean", "mean translation error (%)"),
        ("excess", "median", "median rel. cost excess"),
        ("above", None, f"% trials cost excess > {EXCESS_TOL:g}"),
    ]
    fig, axes = plt.subplots(2, len(panels), figsize=(4.0 * len(panels), 7.6))
    cols = [k for k in columns(methods, scene) if methods[k].fn is not None]
    for row, (sweep, xlabel) in enumerate(
        (("n", f"n (noise {SWEEP_NOISE:g} px)"), ("noise", f"noise (px), n = {SWEEP_N}"))
    ):
        points = res[sweep]
        x = [p.value for p in points]
        for col, (attr, how, title) in enumerate(panels):
            ax = axes[row, col]
            for k in cols:
                if attr == "above":
                    y = [
                        100.0 * np.mean(p.excess[k][np.isfinite(p.excess[k])] > EXCESS_TOL)
                        if np.isfinite(p.excess[k]).any()
                        else np.nan
                        for p in points
                    ]
                else:
                    y = _curve(points, k, attr, how)
                ax.plot(x, y, label=methods[k].label, markersize=4, **methods[k].style)
            # error vs noise is linear in the papers; the cost excess spans decades
            if attr == "excess" or (attr != "above" and sweep == "n"):
                ax.set_yscale("log")
            if sweep == "n":
                ax.set_xscale("log")
                ax.set_xticks([4, 10, 20, 50, 100, 200])
                ax.get_xaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.set_xlabel(xlabel)
            ax.set_title(title, fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=9)
    fig.suptitle(f"scene '{scene}': {trials} trials per point (f = {F:g}, {WIDTH}x{HEIGHT})")
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_time(methods, results, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5.0 * len(results), 4.6), squeeze=False)
    for ax, (scene, res) in zip(axes[0], results.items()):
        x = [p.value for p in res["n"]]
        for k in columns(methods, scene):
            if methods[k].fn is None:
                continue
            ax.plot(
                x,
                [nanstat(p.time_us[k], "median") for p in res["n"]],
                label=methods[k].label,
                markersize=4,
                **methods[k].style,
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([4, 10, 20, 50, 100, 200])
        ax.get_xaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.set_xlabel(f"n (noise {SWEEP_NOISE:g} px)")
        ax.set_ylabel("median time per solve (microseconds)")
        ax.set_title(scene)
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = [], []
    for ax in axes[0]:  # the planar panel has IPPE too
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 5), fontsize=9)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path, dpi=80)
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------


def versions(methods) -> str:
    from importlib.metadata import PackageNotFoundError, version

    def ver(dist):
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(
                line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")
            )
    except (OSError, StopIteration):
        pass
    return (
        f"{cpu}, {os.cpu_count()} logical cores, {platform.platform()}, Python "
        f"{platform.python_version()}; numpy {np.__version__}, sospnp {ver('sospnp')}, "
        f"opencv {ver('opencv-python-headless')}, poselib {ver('poselib')}"
    )


def report(methods, results, errors, args, argv, elapsed, trials) -> str:
    cmd = "python bench/bench_accuracy.py" + "".join(f" {a}" for a in argv)
    now = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    checks = max(
        (p.cost_check for res in results.values() for pts in res.values() for p in pts),
        default=float("nan"),
    )
    lines = [
        "# Accuracy against peers (bench/bench_accuracy.py)",
        "",
        (
            f"Generated by `{cmd}` on {now}: {trials} trials per sweep point, seed {args.seed}, "
            f"{elapsed:.0f} s.  Machine: {versions(methods)}."
        ),
        "",
        "## Verdict",
        "",
        verdict(methods, results),
        "",
        "Median rotation error (degrees) at n = 10, 2 px noise:",
        "",
        headline(methods, results),
        "",
        "## Protocol",
        "",
        __doc__.split("\n\n", 2)[2].strip(),
        "",
        (
            "Global minimum of a trial: the least Eq. (1) cost over every method's rotation "
            "(each with its optimal translation) that puts all points in front of the camera, and "
            "sospnp auto's reported `result.cost` when its pose is in front.  Percentages in the "
            "verdict table are over the trials where the method returned a pose in front of the "
            "camera.  Check: sospnp auto's reported cost agrees with the cost recomputed here to "
            f"{checks:.1e} (relative, worst trial)."
        ),
        "",
    ]
    unavailable = [f"{m.key} ({m.why})" for m in methods if m.fn is None]
    if unavailable:
        lines += ["Not available, shown as n/a: " + "; ".join(unavailable) + ".", ""]
    if errors:
        lines += [
            "First failure message per method: "
            + "; ".join(f"{k}: `{v}`" for k, v in errors.items())
            + ".",
            "",
        ]
    lines += ["Time per solve, all scenes:", "", "![time](accuracy_time.png)", ""]
    for scene, res in results.items():
        lines += [scene_tables(methods, scene, res, trials), ""]
    return "\n".join(lines)


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help=f"n in {N_QUICK}, noise in {NOISE_QUICK}, {QUICK_TRIALS} trials",
    )
    ap.add_argument(
        "--trials",
        type=int,
        default=None,
        help=f"trials per sweep point (default {DEFAULT_TRIALS}, {QUICK_TRIALS} with --quick)",
    )
    ap.add_argument("--seed", type=int, default=2023)
    ap.add_argument("--scenes", nargs="+", choices=SCENES, default=list(SCENES))
    ap.add_argument("--write", action="store_true", help="write accuracy.md and the PNGs to --out")
    ap.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help="output folder for --write (default bench/results)",
    )
    return ap.parse_args(argv)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    trials = args.trials or (QUICK_TRIALS if args.quick else DEFAULT_TRIALS)
    n_values = N_QUICK if args.quick else N_VALUES
    noise_values = NOISE_QUICK if args.quick else NOISE_VALUES
    methods = build_methods()
    for m in methods:
        if m.fn is None:
            print(f"[bench_accuracy] {m.key}: n/a ({m.why})", file=sys.stderr)

    t0 = time.perf_counter()
    total = len(args.scenes) * (len(n_values) + len(noise_values)) * trials
    update, close = make_progress(total)
    try:
        results, errors = run_all(
            methods, args.scenes, n_values, noise_values, trials, args.seed, update
        )
    finally:
        close()
    elapsed = time.perf_counter() - t0

    md = report(methods, results, errors, args, argv, elapsed, trials)
    print(md)
    print(f"total {elapsed:.1f} s")
    if args.write:
        out = args.out
        out.mkdir(parents=True, exist_ok=True)
        (out / "accuracy.md").write_text(md)
        for scene, res in results.items():
            plot_scene(methods, scene, res, out / f"accuracy_{scene}.png", trials)
        plot_time(methods, results, out / "accuracy_time.png")
        print(f"wrote {out / 'accuracy.md'} and {len(results) + 1} PNGs", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
