"""PoseLib's own refinement tests (tests/optim_absolute_test.cc and optim_gen_absolute_test.cc of
github.com/PoseLib/PoseLib), ported: the same scenes (reference pose, a jittered 5-column grid of
image samples in the central 60% of the image, back-projected by PoseLib's camera model to depths
4-10, PoseLib's noise scales), each refined from the reference pose by PoseLib
(poselib.refine_absolute_pose / refine_generalized_absolute_pose, the control) and by sospnp. Both
minimise the same sum of squared pixel errors, so the minima must agree; weighted cases (PoseLib's
weights 1 + 0.1 i, which its Python API does not take), and the models the installed PoseLib
lacks (its Camera reports "NULL"), are checked against scipy's least_squares on the same
objective. The noise is numpy's, not PoseLib's generator (the scenes' shape and
scales are PoseLib's; its exact draws need its C++ RNG). Every COLMAP camera model of PoseLib's
example_cameras that sospnp has is run (the others: FOV, DIVISION, RAD_TAN_THIN_PRISM_FISHEYE,
SPHERICAL are not sospnp models).
"""

from __future__ import annotations

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
poselib = pytest.importorskip("poselib")
scipy_opt = pytest.importorskip("scipy.optimize")
from scipy.spatial.transform import Rotation  # noqa: E402

# PoseLib tests/example_cameras.h: (model, width, height, params); the ones sospnp has.
EXAMPLE_CAMERAS = [
    ("SIMPLE_RADIAL", 1936, 1296, [2425.85, 932.383, 628.265, -0.0397695]),
    ("PINHOLE", 6214, 4138, [3425.62, 3426.29, 3118.41, 2069.07]),
    ("SIMPLE_PINHOLE", 6214, 4138, [3425.62, 3118.41, 2069.07]),
    ("RADIAL", 1936, 1296, [2425.85, 932.38, 629.325, -0.04012, 0.00123]),
    (
        "OPENCV_FISHEYE",
        4288,
        2848,
        [
            1921.45,
            1922.76,
            2156.14,
            1446.19,
            -0.0447036,
            -0.00511989,
            -0.00034067,
            -6.773700000000001e-05,
        ],
    ),
    ("OPENCV", 3200, 2400, [2575.94, 2608.29, 1599.26, 1257.13, 0.141865, -0.465301, 0, 0]),
    (
        "OPENCV",
        1024,
        768,
        [868.993378, 866.063001, 525.942323, 420.042529, -0.399431, 0.188924, 0.000153, 0.000571],
    ),
    (
        "FULL_OPENCV",
        2048,
        1536,
        [
            975.0780885651661,
            975.0780885651661,
            948.9138024627247,
            713.4183625458141,
            -0.3108865430058566,
            0.1015445969542265,
            0.0012,
            0.000013,
            -0.01305628265334396,
            0.0014,
            0.000012,
            0.0000013,
        ],
    ),
    ("SIMPLE_RADIAL_FISHEYE", 4288, 2848, [1921.45, 2156.14, 1446.19, -0.0447036]),
    ("RADIAL_FISHEYE", 4288, 2848, [1921.45, 2156.14, 1446.19, -0.0447036, -0.00511989]),
    (
        "THIN_PRISM_FISHEYE",
        6048,
        4032,
        [
            3408.35,
            3408.8,
            3033.92,
            2019.32,
            0.21167,
            0.20864,
            0.00053,
            -0.00015,
            -0.16568,
            0.4075,
            0.00048,
            0.00028,
        ],
    ),
    (
        "THIN_PRISM_FISHEYE",
        752,
        480,
        [
            713.177,
            713.461,
            357.084,
            245.409,
            0.507481,
            0.391235,
            -0.0020782,
            0.00449456,
            -5.4533,
            11.1658,
            -0.00513268,
            0.00208362,
        ],
    ),
    (
        "THIN_PRISM_FISHEYE",
        752,
        480,
        [
            721.094,
            721.073,
            401.115,
            259.583,
            0.53325,
            -0.137724,
            -0.00199129,
            -0.00380773,
            -2.43356,
            5.10319,
            0.00535658,
            0.00141871,
        ],
    ),
    (
        "THIN_PRISM_FISHEYE",
        752,
        480,
        [
            540.715,
            541.069,
            369.138,
            235.317,
            -0.0829528,
            -0.00550879,
            0.000636439,
            0.00273958,
            -0.0174673,
            0.0109266,
            -0.0132617,
            -0.00932591,
        ],
    ),
    (
        "THIN_PRISM_FISHEYE",
        752,
        480,
        [
            545.334,
            545.679,
            389.666,
            223.311,
            -0.0811108,
            -0.00816016,
            0.000636755,
            0.0020227,
            -0.0137968,
            0.00782607,
            -0.00357899,
            -0.0043318,
        ],
    ),
]
UNIT_PINHOLE = ("PINHOLE", 1, 1, [1.0, 1.0, 0.0, 0.0])
# PoseLib's test options (step_tol 1e-12), with its C++ default loss, TRIVIAL (squares; its
# Python bindings otherwise default to a robust loss)
PL_OPTIONS = {"step_tol": 1e-12, "loss_type": "TRIVIAL"}


def axis_angle(axis, angle):
    return Rotation.from_rotvec(np.asarray(axis, float) * angle).as_matrix()


def reference_pose():  # optim_absolute_test.cc
    R = axis_angle([0, 1, 0], 0.35) @ axis_angle([1, 0, 0], -0.18) @ axis_angle([0, 0, 1], 0.12)
    return R, np.array([0.25, -0.18, 0.45])


def rig_pose():  # optim_gen_absolute_test.cc
    R = axis_angle([1, 0, 0], -0.28) @ axis_angle([0, 1, 0], 0.22) @ axis_angle([0, 0, 1], 0.1)
    return R, np.array([0.28, -0.12, 0.5])


def rig_sensor_pose(k, ncam):
    c = k - 0.5 * (ncam - 1)
    return axis_angle([0, 1, 0], 0.05 * c), np.array([0.12 * c, 0.04 * ((k % 2) - 0.5), 0.0])


def image_sample(width, height, i, count, rng):
    cols = 5
    rows = max(1, (count + cols - 1) // cols)
    jit = rng.uniform(-0.12, 0.12, 2)
    u = np.clip((i % cols + 0.5 + jit[0]) / cols, 0.2, 0.8)
    v = np.clip((i // cols + 0.5 + jit[1]) / rows, 0.2, 0.8)
    return np.array([u * width, v * height])


def cameras(spec):
    """sospnp's camera and PoseLib's, or None where the installed PoseLib lacks the model (its
    Camera then reports the model "NULL"; the control is scipy's least_squares instead)."""
    model, w, h, params = spec
    pl = poselib.Camera(model, params, w, h)
    ours = sospnp.Camera.from_colmap(model, w, h, params)
    return ours, (pl if pl.model_name() == model else None)


def back_project(cam, pl_cam, px, depth):
    """PoseLib's back-projection (sospnp's where PoseLib lacks the model) at depth z."""
    if pl_cam is None:
        u = cam.pixels_to_bearings(px[None, :])[0]
        return u / u[2] * depth
    xy = np.asarray(pl_cam.unproject(px[None, :])).reshape(2)
    return np.array([xy[0], xy[1], 1.0]) * depth


def to_pl(R, t):
    p = poselib.CameraPose()
    p.q = Rotation.from_matrix(R).as_quat()[[3, 0, 1, 2]]
    p.t = t
    return p


def central_scene(spec, n, noise, seed):
    rng = np.random.default_rng(seed)
    cam, pl = cameras(spec)
    R, t = reference_pose()
    x, X = [], []
    for i in range(n):
        xi = image_sample(spec[1], spec[2], i, n, rng)
        depth = 4.0 + 0.45 * (i % 7) + 0.9 * (i // 7) + rng.uniform(0, 0.35)
        x.append(xi)
        X.append(R.T @ (back_project(cam, pl, xi, depth) - t))
    x = np.array(x) + rng.uniform(-noise, noise, (n, 2))
    return np.array(X), x, cam, pl, R, t


def rig_scene(spec, ncam, n, noise, seed):
    rng = np.random.default_rng(seed)
    cam, pl = cameras(spec)
    R, t = rig_pose()
    X, x, k, ext = [], [], [], []
    for c in range(ncam):
        Rk, tk = rig_sensor_pose(c, ncam)
        ext.append((Rk, tk))
        Rf, tf = Rk @ R, Rk @ t + tk
        for i in range(n):
            xi = image_sample(spec[1], spec[2], i, n, rng)
            depth = 4.5 + 0.35 * (i % 6) + 0.55 * c + rng.uniform(0, 0.3)
            x.append(xi)
            X.append(Rf.T @ (back_project(cam, pl, xi, depth) - tf))
            k.append(c)
    x = np.array(x) + rng.uniform(-noise, noise, (len(x), 2))
    return np.array(X), x, np.array(k, np.int32), ext, cam, pl, R, t


def sq_cost(cam, X, x, R, t, w=None):
    r = cam.project(X @ R.T + t) - x
    s = np.sum(r**2, 1)
    return float(np.sum(s if w is None else w * s))


def rig_residuals(cam, X, x, k, ext, R, t):
    out = np.zeros((len(X), 2))
    for c, (Rk, tk) in enumerate(ext):
        m = k == c
        out[m] = cam.project(X[m] @ (Rk @ R).T + Rk @ t + tk) - x[m]
    return out.ravel()


def rig_sq_cost(cam, X, x, k, ext, R, t, w=None):
    s = np.zeros(len(X))
    for c, (Rk, tk) in enumerate(ext):
        m = k == c
        s[m] = np.sum((cam.project(X[m] @ (Rk @ R).T + Rk @ t + tk) - x[m]) ** 2, 1)
    return float(np.sum(s if w is None else w * s))


def scipy_minimum(cost_residuals, R0, t0):
    def fun(p):
        return cost_residuals(Rotation.from_rotvec(p[:3]).as_matrix() @ R0, t0 + p[3:])

    sol = scipy_opt.least_squares(fun, np.zeros(6), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return Rotation.from_rotvec(sol.x[:3]).as_matrix() @ R0, t0 + sol.x[3:]


def assert_same_minimum(R, t, Rc, tc, cost, cost_c, label):
    ang = Rotation.from_matrix(R @ Rc.T).magnitude()
    assert ang < 1e-7, f"{label}: rotation differs by {ang:.3e} rad"
    assert np.linalg.norm(t - tc) < 1e-7 * (1 + np.linalg.norm(tc)), label
    # the same objective: sospnp's minimum is no worse than the control's beyond round-off
    assert cost <= cost_c * (1 + 1e-9) + 1e-18, f"{label}: cost {cost} vs control {cost_c}"


# ---- test_absolute_pose_refinement, test_absolute_pose_cameras_refinement ---------------------

CENTRAL_CASES = [("refinement", UNIT_PINHOLE, 10, 2e-3)] + [
    (f"cameras_refinement[{i}:{spec[0]}]", spec, 64, 2e-4 * max(spec[1], spec[2]))
    for i, spec in enumerate(EXAMPLE_CAMERAS)
]


@pytest.mark.parametrize("name, spec, n, noise", CENTRAL_CASES, ids=[c[0] for c in CENTRAL_CASES])
def test_absolute_pose_refinement(name, spec, n, noise):
    X, x, cam, pl, R0, t0 = central_scene(spec, n, noise, seed=len(name) * 7 + n)
    if pl is not None:
        pose, info = poselib.refine_absolute_pose(x, X, to_pl(R0, t0), pl, PL_OPTIONS)
        Rc, tc = np.asarray(pose.R), np.asarray(pose.t)
    else:
        Rc, tc = scipy_minimum(lambda R, t: (cam.project(X @ R.T + t) - x).ravel(), R0, t0)
    res = sospnp.refine_pose(X, x, cam, R0, t0)
    assert res.status == "converged" and res.n_skipped == 0 and res.n_used == n
    c0 = sq_cost(cam, X, x, R0, t0)
    cost, cost_c = sq_cost(cam, X, x, res.R, res.t), sq_cost(cam, X, x, Rc, tc)
    assert cost < c0  # PoseLib's check: the refinement lowered the cost
    assert res.cost == pytest.approx(cost, rel=1e-9)
    assert_same_minimum(res.R, res.t, Rc, tc, cost, cost_c, name)


def test_absolute_pose_weighted_refinement():
    X, x, cam, pl, R0, t0 = central_scene(UNIT_PINHOLE, 10, 5e-4, seed=3)
    w = 1.0 + 0.1 * np.arange(10)
    res = sospnp.refine_pose(X, x, cam, R0, t0, weights=w)
    assert res.status == "converged"

    def residuals(R, t):
        return ((cam.project(X @ R.T + t) - x) * np.sqrt(w)[:, None]).ravel()

    Rc, tc = scipy_minimum(residuals, R0, t0)
    assert_same_minimum(
        res.R,
        res.t,
        Rc,
        tc,
        sq_cost(cam, X, x, res.R, res.t, w),
        sq_cost(cam, X, x, Rc, tc, w),
        "weighted",
    )


# ---- test_gen_absolute_pose_refinement, test_gen_absolute_pose_cameras_refinement -------------

RIG_CASES = [("gen_refinement", UNIT_PINHOLE, 10, 2e-3)] + [
    (f"gen_cameras_refinement[{i}:{spec[0]}]", spec, 32, 2e-4 * max(spec[1], spec[2]))
    for i, spec in enumerate(EXAMPLE_CAMERAS)
]


def rig_of(cam, ext):
    return sospnp.Rig([cam] * len(ext), [(Rk, tk) for Rk, tk in ext])


@pytest.mark.parametrize("name, spec, n, noise", RIG_CASES, ids=[c[0] for c in RIG_CASES])
def test_gen_absolute_pose_refinement(name, spec, n, noise):
    X, x, k, ext, cam, pl, R0, t0 = rig_scene(spec, 4, n, noise, seed=len(name) * 5 + n)
    if pl is not None:
        pose, info = poselib.refine_generalized_absolute_pose(
            [x[k == c] for c in range(4)],
            [X[k == c] for c in range(4)],
            to_pl(R0, t0),
            [to_pl(Rk, tk) for Rk, tk in ext],
            [pl] * 4,
            PL_OPTIONS,
        )
        Rc, tc = np.asarray(pose.R), np.asarray(pose.t)
    else:
        Rc, tc = scipy_minimum(lambda R, t: rig_residuals(cam, X, x, k, ext, R, t), R0, t0)
    res = sospnp.refine_generalized_pose(X, x, k, rig_of(cam, ext), R0, t0)
    assert res.status == "converged" and res.n_skipped == 0
    cost = rig_sq_cost(cam, X, x, k, ext, res.R, res.t)
    cost_c = rig_sq_cost(cam, X, x, k, ext, Rc, tc)
    assert cost < rig_sq_cost(cam, X, x, k, ext, R0, t0)
    assert_same_minimum(res.R, res.t, Rc, tc, cost, cost_c, name)


def test_gen_absolute_pose_weighted_refinement():
    X, x, k, ext, cam, pl, R0, t0 = rig_scene(UNIT_PINHOLE, 4, 10, 2e-3, seed=11)
    i = np.arange(10)
    w = np.concatenate([1.0 + 0.05 * (i + c) for c in range(4)])
    res = sospnp.refine_generalized_pose(X, x, k, rig_of(cam, ext), R0, t0, weights=w)
    assert res.status == "converged"

    def residuals(R, t):
        return (rig_residuals(cam, X, x, k, ext, R, t).reshape(-1, 2) * np.sqrt(w)[:, None]).ravel()

    Rc, tc = scipy_minimum(residuals, R0, t0)
    assert_same_minimum(
        res.R,
        res.t,
        Rc,
        tc,
        rig_sq_cost(cam, X, x, k, ext, res.R, res.t, w),
        rig_sq_cost(cam, X, x, k, ext, Rc, tc, w),
        "gen weighted",
    )
