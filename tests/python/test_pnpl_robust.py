"""Points and lines on real images (sospnp.estimate_pnpl_ransac, refine_pnpl, pnpl_covariance;
docs/lines.md) against oracles written here: the residuals from their definition (pixels of the
points; per line the signed distances of its two projected 3D points to the observed image line
through the two end pixels), scipy.optimize.least_squares on them, cv2.projectPoints for a
distorted camera, and PoseLib's estimate_absolute_pose_pnpl as a peer."""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

sospnp = pytest.importorskip("sospnp")

K = O.default_K()


def project(Xc, dist=None):
    if dist is None:
        p = Xc @ K.T
        return p[..., :2] / p[..., 2:]
    cv2 = pytest.importorskip("cv2")
    flat = Xc.reshape(-1, 3)
    px, _ = cv2.projectPoints(flat, np.zeros(3), np.zeros(3), K, np.asarray(dist, float))
    return px.reshape(Xc.shape[:-1] + (2,))


def scene(rng, n, m, noise=0.0, dist=None):
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.uniform(-1, 1, 3)

    def box(*shape):
        lo, hi = np.array([-2, -1.5, 4.0]), np.array([2, 1.5, 8.0])
        return rng.uniform(lo, hi, shape + (3,))

    xc, lc = box(n), box(m, 2)
    X, L = (xc - t) @ R, (lc - t) @ R
    px = project(xc, dist) + rng.normal(scale=noise, size=(n, 2))
    # the image segment: two points inside the projected segment (a sub-segment), noisy
    s = np.column_stack([rng.uniform(0, 0.3, m), rng.uniform(0.7, 1.0, m)])[..., None]
    ends = lc[:, :1] + s * (lc[:, 1:] - lc[:, :1])
    l2 = project(ends, dist) + rng.normal(scale=noise, size=(m, 2, 2))
    return dict(X=X, px=px, L=L, l2=l2, R=R, t=t)


def undistorted(px, dist=None):
    """Observed pixels -> their undistorted points (x, y) on the plane z = 1 (cv2)."""
    if dist is None:
        h = np.concatenate([px, np.ones(px.shape[:-1] + (1,))], axis=-1) @ np.linalg.inv(K).T
        return h[..., :2]
    cv2 = pytest.importorskip("cv2")
    crit = (3, 100, 1e-15)  # COUNT + EPS: iterate to convergence
    u = cv2.undistortPoints(px.reshape(-1, 1, 2), K, np.asarray(dist, float), criteria=crit)
    return u.reshape(px.shape)


def residuals(d, R, t, dist=None):
    """The LM's residual vector, from the definition: points' pixel errors, then per line the
    distances in pixels of its two observed end pixels to the projected 3D line (PoseLib's
    residual): (l . u) / |G l_xy| with l = Z1 x Z2, u the end undistorted to z = 1 and G the
    inverse transpose of d pixel / d (x, y) there (central differences of the projection)."""
    r = [(project(d["X"] @ R.T + t, dist) - d["px"]).ravel()]
    u = undistorted(d["l2"], dist)  # (m, 2, 2)
    uh = np.concatenate([u, np.ones(u.shape[:-1] + (1,))], axis=-1)
    h = 1e-6
    J = np.stack(
        [(project(uh + h * e, dist) - project(uh - h * e, dist)) / (2 * h) for e in np.eye(3)[:2]],
        axis=-1,
    )  # (m, 2, 2, 2): d pixel / d (x, y) at each end
    G = np.linalg.inv(J).transpose(0, 1, 3, 2)
    Z1, Z2 = d["L"][:, 0] @ R.T + t, d["L"][:, 1] @ R.T + t
    ln = np.cross(Z1, Z2)  # (m, 3)
    num = np.einsum("mkc,mc->mk", uh, ln)
    den = np.linalg.norm(np.einsum("mkab,mb->mka", G, ln[:, :2]), axis=-1)
    r.append((num / den).ravel())
    return np.concatenate(r)


def oracle_refine(d, R0, t0, dist=None):
    def f(x):
        R = Rotation.from_rotvec(x[:3]).as_matrix() @ R0
        return residuals(d, R, t0 + x[3:], dist)

    s = least_squares(f, np.zeros(6), xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
    return Rotation.from_rotvec(s.x[:3]).as_matrix() @ R0, t0 + s.x[3:], s


def perturb(rng, R, t, deg=2.0, dt=0.05):
    w = rng.normal(size=3)
    return Rotation.from_rotvec(
        np.radians(deg) * w / np.linalg.norm(w)
    ).as_matrix() @ R, t + dt * rng.normal(size=3)


def with_outliers(rng, d, frac):
    px, l2 = d["px"].copy(), d["l2"].copy()
    bp = rng.random(len(px)) < frac
    bl = rng.random(len(l2)) < frac
    px[bp] = rng.uniform([0, 0], [640, 480], (bp.sum(), 2))
    l2[bl] = rng.uniform([0, 0], [640, 480], (bl.sum(), 2, 2))
    return dict(d, px=px, l2=l2), bp, bl


def rot_err_deg(R1, R2):
    return np.degrees(np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1)))


# ---- LM --------------------------------------------------------------------------------------


@pytest.mark.parametrize("n,m", [(10, 10), (0, 8), (3, 3), (12, 0)])
@pytest.mark.parametrize("dist", [None, [-0.2, 0.05, 0.001, -0.001, 0.0]])
def test_refine_reaches_the_least_squares_minimum(n, m, dist):
    rng = np.random.default_rng(O.stable_seed("pnpl-lm", n, m, dist is None))
    cam = K if dist is None else sospnp.Camera.from_K(K, dist)
    for _ in range(4):
        d = scene(rng, n, m, noise=1.0, dist=dist)
        R0, t0 = perturb(rng, d["R"], d["t"])
        res = sospnp.refine_pnpl(d["X"], d["px"], d["L"], d["l2"], cam, R0, t0)
        Ro, to, s = oracle_refine(d, R0, t0, dist)
        assert res.status == "converged"
        assert np.abs(res.R - Ro).max() < 1e-6
        assert np.abs(res.t - to).max() < 1e-6
        rr = residuals(d, res.R, res.t, dist)
        # rms: over the items (a point's or a line's 2-vector), as refine_pose's
        assert res.rms == pytest.approx(np.sqrt(np.sum(rr**2) / (n + m)), rel=1e-9)
        assert res.cost == pytest.approx(np.sum(rr**2), rel=1e-6)
        assert res.n_used == n + m


def test_refine_weights_count_as_copies():
    rng = np.random.default_rng(11)
    d = scene(rng, 6, 6, noise=1.0)
    R0, t0 = perturb(rng, d["R"], d["t"])
    w, v = np.array([2, 1, 1, 1, 1, 1.0]), np.array([1, 1, 3, 1, 1, 1.0])
    a = sospnp.refine_pnpl(d["X"], d["px"], d["L"], d["l2"], K, R0, t0, weights=w, line_weights=v)
    rep = dict(
        d,
        X=np.concatenate([d["X"], d["X"][:1]]),
        px=np.concatenate([d["px"], d["px"][:1]]),
        L=np.concatenate([d["L"], d["L"][2:3], d["L"][2:3]]),
        l2=np.concatenate([d["l2"], d["l2"][2:3], d["l2"][2:3]]),
    )
    Ro, to, _ = oracle_refine(rep, R0, t0)
    assert np.abs(a.R - Ro).max() < 1e-6 and np.abs(a.t - to).max() < 1e-6


def test_covariance_is_the_gauss_newton_inverse():
    rng = np.random.default_rng(12)
    d = scene(rng, 8, 8, noise=0.5)
    Ro, to, s = oracle_refine(d, d["R"], d["t"])
    C = sospnp.pnpl_covariance(d["X"], d["px"], d["L"], d["l2"], K, Ro, to, 0.5)

    def f(x):  # (w, dt) at the optimum, R = exp([w]x) Ro
        return residuals(d, Rotation.from_rotvec(x[:3]).as_matrix() @ Ro, to + x[3:])

    h = 1e-6
    J = np.column_stack([(f(h * e) - f(-h * e)) / (2 * h) for e in np.eye(6)])
    ref = 0.25 * np.linalg.inv(J.T @ J)
    assert np.allclose(C, ref, rtol=1e-4, atol=1e-12)


def test_refine_argument_errors():
    rng = np.random.default_rng(13)
    d = scene(rng, 4, 4)
    with pytest.raises(ValueError, match="lines2d"):
        sospnp.refine_pnpl(d["X"], d["px"], d["L"], d["l2"][:3], K, d["R"], d["t"])
    with pytest.raises(ValueError, match="line_weights"):
        sospnp.refine_pnpl(d["X"], d["px"], d["L"], d["l2"], K, d["R"], d["t"], line_weights=[1.0])
    l2 = d["l2"].copy()
    l2[0, 1] = l2[0, 0]
    with pytest.raises(ValueError, match="lines2d"):
        sospnp.refine_pnpl(d["X"], d["px"], d["L"], l2, K, d["R"], d["t"])


# ---- LO-RANSAC -------------------------------------------------------------------------------


@pytest.mark.parametrize("n,m", [(20, 20), (0, 30), (30, 0), (6, 6), (2, 12), (12, 2)])
@pytest.mark.parametrize("frac", [0.3, 0.5])
def test_ransac_recovers_the_pose(n, m, frac):
    rng = np.random.default_rng(O.stable_seed("pnpl-ransac", n, m, frac))
    for _ in range(3):
        clean = scene(rng, n, m, noise=0.5)
        d, bp, bl = with_outliers(rng, clean, frac)
        if (~bp).sum() + (~bl).sum() < 7:
            continue
        r = sospnp.estimate_pnpl_ransac(
            d["X"], d["px"], d["L"], d["l2"], K, threshold_px=4.0, refine="lm"
        )
        assert r.success, r
        assert rot_err_deg(r.R, d["R"]) < 0.5
        # every true inlier is found (noise 0.5 px, threshold 4 px); an outlier may fit by chance
        rr = residuals(clean, r.R, r.t)
        assert r.inliers.shape == (n,) and r.line_inliers.shape == (m,)
        assert r.inliers[~bp].all() and r.line_inliers[~bl].all()
        assert r.n_inliers == r.inliers.sum() + r.line_inliers.sum()
        assert np.isfinite(rr).all()
        assert r.certificate.n_points == r.inliers.sum() + 2 * r.line_inliers.sum()


def test_ransac_agrees_with_poselib():
    poselib = pytest.importorskip("poselib")
    rng = np.random.default_rng(21)
    for _ in range(5):
        d, bp, bl = with_outliers(rng, scene(rng, 15, 15, noise=0.5), 0.4)
        r = sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"], K, refine="lm")
        cam = {
            "model": "PINHOLE",
            "width": 640,
            "height": 480,
            "params": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]],
        }
        pose, info = poselib.estimate_absolute_pose_pnpl(
            d["px"],
            d["X"],
            d["l2"][:, 0],
            d["l2"][:, 1],
            d["L"][:, 0],
            d["L"][:, 1],
            cam,
            {"max_reproj_error": 4.0, "max_epipolar_error": 4.0},
        )
        assert r.success
        assert rot_err_deg(r.R, pose.R) < 0.2
        assert np.linalg.norm(r.t - pose.t) < 0.05


def test_ransac_fails_on_pure_noise():
    rng = np.random.default_rng(22)
    for n, m in [(20, 20), (0, 25), (10, 3)]:
        X = rng.uniform([-2, -2, 4], [2, 2, 8], (n, 3))
        L = rng.uniform([-2, -2, 4], [2, 2, 8], (m, 2, 3))
        px = rng.uniform(0, 640, (n, 2))
        l2 = rng.uniform(0, 640, (m, 2, 2))
        r = sospnp.estimate_pnpl_ransac(X, px, L, l2, K)
        assert not r.success and r.reason == "too_few_inliers", r
        assert np.isnan(r.R).all() and not r.inliers.any() and not r.line_inliers.any()


def test_ransac_is_deterministic_and_seeded():
    rng = np.random.default_rng(23)
    d, _, _ = with_outliers(rng, scene(rng, 10, 10, noise=0.5), 0.4)
    a = sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"], K, seed=5)
    b = sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"], K, seed=5)
    assert np.array_equal(a.R, b.R) and a.iterations == b.iterations
    C = a.covariance(0.5)
    assert C.shape == (6, 6) and np.all(np.linalg.eigvalsh(C) > 0)


def test_ransac_argument_errors():
    rng = np.random.default_rng(24)
    d = scene(rng, 1, 1)
    with pytest.raises(ValueError, match="at least 3"):
        sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"], K)
    d = scene(rng, 4, 4)
    with pytest.raises(ValueError, match="camera"):
        sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"], K, camera=K)
    with pytest.raises(ValueError, match="K"):
        sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"])
    with pytest.raises(ValueError, match="lines2d"):
        sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"][:2], K)
    with pytest.raises(ValueError, match="threshold_px"):
        sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"], K, threshold_px=-1)


def test_bearing_camera_residuals_and_ransac():
    """The bearing camera: a point's tangent-plane residual is refine_pose's; a line's is the sine
    of the angle of each observed end bearing to the plane of the projected 3D line."""
    rng = np.random.default_rng(31)
    cam = sospnp.Camera("bearing")
    d = scene(rng, 8, 8, noise=0.5)
    kinv = np.linalg.inv(K)

    def bear(px):
        b = np.concatenate([px, np.ones(px.shape[:-1] + (1,))], axis=-1) @ kinv.T
        return b / np.linalg.norm(b, axis=-1, keepdims=True)

    U, B = bear(d["px"]), bear(d["l2"])
    R0, t0 = perturb(rng, d["R"], d["t"], deg=1.0, dt=0.02)
    # the points alone: refine_pose's residual; lines add b . normalize((R P1 + t) x (R P2 + t))
    # per observed end bearing b
    pts = sospnp.refine_pose(d["X"], U, cam, R0, t0)
    both = sospnp.refine_pnpl(d["X"], U, d["L"], B, cam, pts.R, pts.t)
    lines_only = sospnp.refine_pnpl(np.zeros((0, 3)), np.zeros((0, 3)), d["L"], B, cam, R0, t0)

    def f(x):
        R = Rotation.from_rotvec(x[:3]).as_matrix() @ R0
        P = d["L"] @ R.T + t0 + x[3:]
        n = np.cross(P[:, 0], P[:, 1])
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return np.einsum("mkc,mc->mk", B, n).ravel()

    s = least_squares(f, np.zeros(6), xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
    Ro = Rotation.from_rotvec(s.x[:3]).as_matrix() @ R0
    assert np.abs(lines_only.R - Ro).max() < 1e-6
    assert np.abs(lines_only.t - (t0 + s.x[3:])).max() < 1e-6
    assert both.status == "converged" and both.n_used == 16
    out, bp, bl = with_outliers(rng, scene(rng, 15, 15, noise=0.5), 0.4)
    r = sospnp.estimate_pnpl_ransac(
        out["X"], bear(out["px"]), out["L"], bear(out["l2"]), camera=cam, threshold_rad=0.005
    )
    assert r.success and rot_err_deg(r.R, out["R"]) < 0.5
    assert r.inliers[~bp].all() and r.line_inliers[~bl].all()


def parallel_lines_scene(rng, m, n_outliers, direction):
    """m exact lines, all along `direction` (3D, camera frame) or random where None, one exact
    point and n_outliers points whose pixels are uniform in the image."""
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.uniform(-1, 1, 3)
    a = rng.uniform([-2, -1.5, 4.0], [2, 1.5, 8.0], (m, 3))
    d = np.tile(direction, (m, 1)) if direction is not None else rng.normal(size=(m, 3))
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    ends_c = np.stack([a, a + 1.5 * d], axis=1)  # camera frame
    xc = rng.uniform([-2, -1.5, 4.0], [2, 1.5, 8.0], (1 + n_outliers, 3))
    px = np.concatenate([project(xc[:1]), rng.uniform([0, 0], [640, 480], (n_outliers, 2))])
    return (xc - t) @ R, px, (ends_c - t) @ R, project(ends_c)


def test_ransac_parallel_lines_and_one_point_are_degenerate():
    # Lines all parallel leave the camera free to slide along them (docs/lines.md); the one
    # inlier point then fixes that slide from its own pixel, unchecked by any other datum: the
    # support is degenerate, as a line of points plus one point (docs/ransac.md). The same
    # scenes with lines in general directions succeed (the control).
    rng = np.random.default_rng(31)
    for trial in range(3):
        X, px, L, l2 = parallel_lines_scene(rng, 12, 5, np.array([0.3, 1.0, 0.2]))
        r = sospnp.estimate_pnpl_ransac(X, px, L, l2, K)
        assert not r.success and r.reason == "degenerate_inliers", (trial, r)
        assert r.best_support >= 12 and np.isnan(r.R).all()
        X, px, L, l2 = parallel_lines_scene(rng, 12, 5, None)
        r = sospnp.estimate_pnpl_ransac(X, px, L, l2, K)
        assert r.success and r.line_inliers.all() and r.inliers[0], (trial, r)
        assert r.inliers.sum() == 1
