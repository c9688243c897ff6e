"""The one LM (docs/refinement.md) against independent oracles: scipy's least_squares on the same
robust, weighted reprojection objective (the minimum must match), PoseLib's refinement on scenes
with points behind the camera (PoseLib skips them too), skipped counts against a direct count,
weights against duplicated points, the "nothing to refine" status, and the valid domains."""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
scipy_opt = pytest.importorskip("scipy.optimize")
from scipy.spatial.transform import Rotation  # noqa: E402


def scene(rng, n=40, noise=0.7, cam=None, behind=0):
    cam = cam or sospnp.Camera(
        "opencv", fx=850, fy=860, cx=640, cy=480, dist=[-0.12, 0.03, 1e-3, -5e-4, 0.0]
    )
    R = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    t = rng.normal(size=3) * 0.3 + [0, 0, 6]
    Pc = np.column_stack([rng.uniform(-0.6, 0.6, (n, 2)), np.ones(n)]) * rng.uniform(3, 9, (n, 1))
    x = cam.project(Pc) + rng.normal(scale=noise, size=(n, 2))
    if behind:  # points behind the camera, with arbitrary image points (outliers)
        Pc[:behind, 2] *= -1
        x[:behind] = rng.uniform([0, 0], [1280, 960], (behind, 2))
    X = (Pc - t) @ R
    return X, x, cam, R, t


def scipy_minimum(X, x, cam, R0, t0, loss="none", c=1.0, w=None):
    """scipy least_squares on sum_i w_i rho(|r_i|^2): with a robust loss, one residual per point,
    |r_i|, and rho as a callable of z = |r_i|^2 (scipy's own losses act on each residual
    component, and weights inside them would weight the argument of rho)."""
    w = np.ones(len(X)) if w is None else w

    def fun(p):
        R = Rotation.from_rotvec(p[:3]).as_matrix() @ R0
        r = cam.project(X @ R.T + t0 + p[3:]) - x
        if loss != "none":
            return np.linalg.norm(r, axis=1)
        return (r * np.sqrt(w)[:, None]).ravel()

    def rho(z):
        if loss == "huber":
            e = np.sqrt(z)
            inner = e <= c
            out = np.array(
                [
                    np.where(inner, z, 2 * c * e - c * c),
                    np.where(inner, 1.0, c / e),
                    np.where(inner, 0.0, -c / (2 * np.maximum(z, 1e-300) * e)),
                ]
            )
        else:  # cauchy
            q = 1 + z / (c * c)
            out = np.array([c * c * np.log1p(z / (c * c)), 1 / q, -1 / (c * c * q * q)])
        return out * w

    sol = scipy_opt.least_squares(
        fun,
        np.zeros(6),
        loss="linear" if loss == "none" else rho,
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        method="lm" if loss == "none" else "trf",
    )
    return Rotation.from_rotvec(sol.x[:3]).as_matrix() @ R0, t0 + sol.x[3:], 2 * sol.cost


def angle(Ra, Rb):
    return Rotation.from_matrix(Ra @ Rb.T).magnitude()


@pytest.mark.parametrize("loss", ["none", "huber", "cauchy"])
def test_minimum_matches_scipy_robust_weighted(loss, rng):
    for _ in range(3):
        X, x, cam, R, t = scene(rng)
        x[:4] += 25.0  # a few outliers for the robust losses to act on
        w = rng.uniform(0.5, 2.0, len(X))
        R0 = Rotation.from_rotvec(rng.normal(scale=0.02, size=3)).as_matrix() @ R
        t0 = t + rng.normal(scale=0.02, size=3)
        res = sospnp.refine_pose(X, x, cam, R0, t0, loss=loss, loss_scale=2.0, weights=w)
        assert res.status == "converged" and res.n_used == len(X)
        Rs, ts, cost_s = scipy_minimum(X, x, cam, R0, t0, loss, 2.0, w)
        assert angle(res.R, Rs) < 1e-7 and np.linalg.norm(res.t - ts) < 1e-7
        assert res.cost <= cost_s * (1 + 1e-9)
        assert res.cost == pytest.approx(cost_s, rel=1e-7)


def test_weights_equal_duplicated_points(rng):
    X, x, cam, R, t = scene(rng, n=25)
    w = rng.integers(1, 4, len(X)).astype(float)
    w[3] = 0.0  # weight 0: the point counts as absent
    rep = np.repeat(np.arange(len(X)), w.astype(int))
    a = sospnp.refine_pose(X, x, cam, R, t, weights=w)
    b = sospnp.refine_pose(X[rep], x[rep], cam, R, t)
    assert angle(a.R, b.R) < 1e-10 and np.abs(a.t - b.t).max() < 1e-10
    assert a.cost == pytest.approx(b.cost, rel=1e-10)
    ca = sospnp.pose_covariance(X, x, cam, a.R, a.t, 0.5, weights=w)
    cb = sospnp.pose_covariance(X[rep], x[rep], cam, a.R, a.t, 0.5)
    assert np.allclose(ca, cb, rtol=1e-9, atol=0)
    # solve_pnp(refine="lm") refines the weighted objective of its weights
    s = sospnp.solve_pnp(X, x, camera=cam, weights=w, refine="lm")
    assert angle(s.R, a.R) < 1e-8
    with pytest.raises(ValueError, match="weights"):
        sospnp.refine_pose(X, x, cam, R, t, weights=-w)
    with pytest.raises(ValueError, match="weights"):
        sospnp.refine_pose(X, x, cam, R, t, weights=w[:-1])


def test_points_behind_skipped_like_poselib(rng):
    poselib = pytest.importorskip("poselib")
    cam = sospnp.Camera("pinhole", fx=800, fy=810, cx=640, cy=480)
    for _ in range(4):
        X, x, cam, R, t = scene(rng, n=40, cam=cam, behind=5)
        R0 = Rotation.from_rotvec(rng.normal(scale=0.01, size=3)).as_matrix() @ R
        t0 = t + rng.normal(scale=0.01, size=3)
        res = sospnp.refine_pose(X, x, cam, R0, t0)
        # skipped: exactly the points behind the camera at the result (a direct count)
        z = (X @ res.R.T + res.t)[:, 2]
        assert res.n_skipped == int(np.sum(z <= 0)) == 5 and res.n_used == 35
        assert res.status == "converged" and np.isfinite(res.rms)
        front = z > 0
        rms = np.sqrt(np.mean(np.sum((cam.project(X[front] @ res.R.T + res.t) - x[front]) ** 2, 1)))
        assert res.rms == pytest.approx(rms, rel=1e-12)
        p = poselib.CameraPose()
        p.q, p.t = Rotation.from_matrix(R0).as_quat()[[3, 0, 1, 2]], t0
        pl_cam = {"model": "PINHOLE", "width": 1280, "height": 960, "params": [800, 810, 640, 480]}
        pose, _ = poselib.refine_absolute_pose(
            x, X, p, pl_cam, {"loss_type": "TRIVIAL", "step_tol": 1e-12}
        )
        assert angle(res.R, np.asarray(pose.R)) < 1e-7
        assert np.linalg.norm(res.t - np.asarray(pose.t)) < 1e-7
        # and the oracle on the points in front alone
        Rs, ts, _ = scipy_minimum(X[front], x[front], cam, R0, t0)
        assert angle(res.R, Rs) < 1e-7 and np.linalg.norm(res.t - ts) < 1e-7


def test_fisheye_points_behind_are_outside_the_domain(rng):
    poselib = pytest.importorskip("poselib")
    D = [0.05, -0.01, 0.002, -1e-4]
    cam = sospnp.Camera("fisheye", fx=500, fy=501, cx=640, cy=480, dist=D)
    U = rng.normal(size=(200, 3))
    # the domain: z > 0 (and theta below the fold of theta_d, beyond 90 deg for these k)
    assert np.array_equal(cam.in_domain(U), U[:, 2] > 0)
    X, x, _, R, t = scene(rng, n=40, cam=cam, behind=6)
    # the points behind project (fisheye up to 180 deg) but are not observations LM uses
    res = sospnp.refine_pose(X, x, cam, R, t)
    assert res.n_skipped == 6 and res.status == "converged"
    p = poselib.CameraPose()
    p.q, p.t = Rotation.from_matrix(R).as_quat()[[3, 0, 1, 2]], t
    pl_cam = {
        "model": "OPENCV_FISHEYE",
        "width": 1280,
        "height": 960,
        "params": [500, 501, 640, 480, *D],
    }
    pose, _ = poselib.refine_absolute_pose(
        x, X, p, pl_cam, {"loss_type": "TRIVIAL", "step_tol": 1e-12}
    )
    assert angle(res.R, np.asarray(pose.R)) < 1e-7
    assert angle(res.R, R) < 2e-3  # stays at the true pose (1 px noise), not pulled away


def test_nothing_to_refine_is_reported(rng):
    X, x, cam, R, t = scene(rng, n=12)
    Xb = X.copy()
    # every point behind the camera: the start is returned, with the status saying so
    Pc = X @ R.T + t
    Pc[:, 2] *= -1
    Xb = (Pc - t) @ R
    res = sospnp.refine_pose(Xb, x, cam, R, t)
    assert res.status == "nothing_to_refine" and not res.refined and not res.converged
    assert res.iterations == 0 and res.n_used == 0 and res.n_skipped == 12
    assert np.array_equal(res.t, t) and angle(res.R, R) < 1e-15
    assert res.rms == np.inf
    # two points in front are not enough either (weights: zero-weight points do not count)
    Pc[:2, 2] *= -1
    res = sospnp.refine_pose((Pc - t) @ R, x, cam, R, t)
    assert res.status == "nothing_to_refine" and res.n_used == 2
    w = np.zeros(12)
    w[:5] = 1
    assert sospnp.refine_pose(X, x, cam, R, t, weights=w).status == "converged"
    w[2:] = 0
    assert sospnp.refine_pose(X, x, cam, R, t, weights=w).status == "nothing_to_refine"


def test_point_reenters_the_domain(rng):
    """A point behind the camera at the start but in front at the optimum is used again (the
    skipping is decided at every iteration): the result is the minimum over all points."""
    cam = sospnp.Camera("pinhole", fx=800, fy=800, cx=640, cy=480)
    X, x, cam, R, t = scene(rng, n=30, cam=cam, noise=0.3)
    Pc = X @ R.T + t
    Pc[0] = [0.01, 0.01, 0.02]  # just in front at the true pose
    x[0] = cam.project(Pc[:1])[0]
    X = (Pc - t) @ R
    t0 = t + np.array([0, 0, -0.03])  # point 0 behind at the start
    assert (X[0] @ R.T + t0)[2] < 0
    res = sospnp.refine_pose(X, x, cam, R, t0)
    assert res.n_used == 30 and res.n_skipped == 0
    Rs, ts, _ = scipy_minimum(X, x, cam, R, t)
    assert angle(res.R, Rs) < 1e-7 and np.linalg.norm(res.t - ts) < 1e-7


def test_rig_points_behind_one_camera_like_poselib(rng):
    poselib = pytest.importorskip("poselib")
    cam = sospnp.Camera("pinhole", fx=700, fy=700, cx=320, cy=240)
    ext = [
        (np.eye(3), np.zeros(3)),
        (Rotation.from_rotvec([0, np.pi, 0]).as_matrix(), np.array([0.3, 0, 0])),
    ]
    rig = sospnp.Rig([cam, cam], ext)
    R = Rotation.random(random_state=3).as_matrix()
    t = np.array([0.1, -0.2, 0.3])
    X, x, k = [], [], []
    for c, (Rk, tk) in enumerate(ext):
        Pc = np.column_stack([rng.uniform(-0.5, 0.5, (20, 2)), np.ones(20)])
        Pc *= rng.uniform(2, 6, (20, 1))
        px = cam.project(Pc) + rng.normal(scale=0.5, size=(20, 2))
        if c == 1:  # 3 points behind camera 1, arbitrary pixels
            Pc[:3, 2] *= -1
            px[:3] = rng.uniform([0, 0], [640, 480], (3, 2))
        Xr = (Pc - tk) @ Rk  # rig frame
        X.append((Xr - t) @ R)
        x.append(px)
        k += [c] * 20
    X, x, k = np.vstack(X), np.vstack(x), np.array(k, np.int32)
    res = sospnp.refine_generalized_pose(X, x, k, rig, R, t)
    assert res.n_skipped == 3 and res.n_used == 37 and res.status == "converged"
    p = poselib.CameraPose()
    p.q, p.t = Rotation.from_matrix(R).as_quat()[[3, 0, 1, 2]], t
    exts = []
    for Rk, tk in ext:
        e = poselib.CameraPose()
        e.q, e.t = Rotation.from_matrix(Rk).as_quat()[[3, 0, 1, 2]], tk
        exts.append(e)
    pl_cam = {"model": "PINHOLE", "width": 640, "height": 480, "params": [700, 700, 320, 240]}
    pose, _ = poselib.refine_generalized_absolute_pose(
        [x[k == 0], x[k == 1]],
        [X[k == 0], X[k == 1]],
        p,
        exts,
        [pl_cam, pl_cam],
        {"loss_type": "TRIVIAL", "step_tol": 1e-12},
    )
    assert angle(res.R, np.asarray(pose.R)) < 1e-7
    assert np.linalg.norm(res.t - np.asarray(pose.t)) < 1e-7
    # weights on the rig: duplicates
    w = np.ones(len(X))
    w[5] = 3.0
    rep = np.repeat(np.arange(len(X)), w.astype(int))
    a = sospnp.refine_generalized_pose(X, x, k, rig, R, t, weights=w)
    b = sospnp.refine_generalized_pose(X[rep], x[rep], k[rep], rig, R, t)
    assert angle(a.R, b.R) < 1e-10 and np.abs(a.t - b.t).max() < 1e-10


def test_solve_pnp_refine_reports_skipped_and_status(rng):
    X, x, cam, R, t = scene(rng, n=30)
    res = sospnp.solve_pnp(X, x, camera=cam, refine="lm")
    assert res.lm_status == "converged" and res.refined and res.n_used == 30 and res.n_skipped == 0
