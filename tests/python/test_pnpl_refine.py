"""``sospnp.solve_pnpl(..., refine="lm")``: the certified PnPL optimum refined by LM on the
reprojection error of points and lines, against oracles written here: scipy.optimize.least_squares
on the residuals from their definition (points' pixel errors; per line the distances of the two
observed end pixels to the projected 3D line) from the same start, the ground truth of
noiseless scenes, and for bearings with plane normals the sine of the angle between planes."""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

sospnp = pytest.importorskip("sospnp")

K = O.default_K()


def _project(Xc):
    p = Xc @ K.T
    return p[..., :2] / p[..., 2:]


def scene(rng, n, m, noise):
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.uniform(-1, 1, 3)
    lo, hi = np.array([-2, -1.5, 4.0]), np.array([2, 1.5, 8.0])
    xc, lc = rng.uniform(lo, hi, (n, 3)), rng.uniform(lo, hi, (m, 2, 3))
    # the image segment: a sub-segment of the projection, its end pixels noisy
    s = np.column_stack([rng.uniform(0, 0.3, m), rng.uniform(0.7, 1.0, m)])[..., None]
    ends = lc[:, :1] + s * (lc[:, 1:] - lc[:, :1])
    px = _project(xc) + rng.normal(scale=noise, size=(n, 2))
    l2 = _project(ends) + rng.normal(scale=noise, size=(m, 2, 2))
    return (xc - t) @ R, px, (lc - t) @ R, l2, R, t


def residuals(X, px, L, l2, R, t):
    """Points: pixel errors; lines: l . p / |(K^-T l)_xy| per observed end pixel p (homogeneous),
    l = K^-T ((R P1 + t) x (R P2 + t)) the projected line in pixels."""
    r = [(_project(X @ R.T + t) - px).ravel()]
    if len(L):
        ln = np.cross(L[:, 0] @ R.T + t, L[:, 1] @ R.T + t) @ np.linalg.inv(K)
        ln /= np.linalg.norm(ln[:, :2], axis=1, keepdims=True)
        h = np.concatenate([l2, np.ones(l2.shape[:2] + (1,))], axis=2)
        r.append(np.einsum("mkc,mc->mk", h, ln).ravel())
    return np.concatenate(r)


def least_squares_from(f, R0, t0):
    def g(x):
        return f(Rotation.from_rotvec(x[:3]).as_matrix() @ R0, t0 + x[3:])

    s = least_squares(g, np.zeros(6), xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
    return Rotation.from_rotvec(s.x[:3]).as_matrix() @ R0, t0 + s.x[3:]


@pytest.mark.parametrize("n,m", [(6, 10), (0, 6), (3, 3), (8, 0)])
def test_refined_pose_is_the_least_squares_minimum_from_the_certified_start(n, m):
    rng = np.random.default_rng(O.stable_seed("solve-pnpl-lm", n, m))
    for _ in range(3):
        X, px, L, l2, R, t = scene(rng, n, m, noise=1.5)
        res = sospnp.solve_pnpl(X, px, L, l2, K, refine="lm")
        plain = sospnp.solve_pnpl(X, px, L, l2, K)
        assert isinstance(res, sospnp.PnplRefinedResult)
        # the start is the certified optimum, kept as the certificate
        assert res.certificate.certified and res.certified == plain.certified
        assert np.array_equal(res.certificate.R, plain.R) and res.lower_bound == plain.lower_bound

        def f(Ri, ti, X=X, px=px, L=L, l2=l2):
            return residuals(X, px, L, l2, Ri, ti)

        Ro, to = least_squares_from(f, plain.R, plain.t)
        assert res.lm_status == "converged" and res.refined and res.n_used == n + m
        # the same minimum: the costs agree to rounding, the poses to 1e-8 (t: 5e-8, the flat
        # direction of six lines without points is fixed only that well in floating point)
        assert np.sum(f(res.R, res.t) ** 2) <= np.sum(f(Ro, to) ** 2) * (1 + 1e-12)
        assert np.abs(res.R - Ro).max() < 1e-8
        assert np.abs(res.t - to).max() < 5e-8
        rr = residuals(X, px, L, l2, res.R, res.t)
        assert res.reprojection_rms == pytest.approx(np.sqrt(np.sum(rr**2) / (n + m)), rel=1e-9)
        assert res.reprojection_rms <= res.initial_rms


@pytest.mark.parametrize("n,m", [(5, 5), (0, 4)])
def test_noiseless_scene_refines_to_the_truth(n, m):
    rng = np.random.default_rng(O.stable_seed("solve-pnpl-lm-exact", n, m))
    X, px, L, l2, R, t = scene(rng, n, m, noise=0.0)
    res = sospnp.solve_pnpl(X, px, L, l2, K, refine="lm")
    assert res.certified and res.lm_status == "converged"
    assert np.abs(res.R - R).max() < 1e-9 and np.abs(res.t - t).max() < 1e-9
    assert res.reprojection_rms < 1e-7


def test_bearings_and_normals_minimise_the_angle_between_planes():
    """With bearings and plane normals (no camera) the lines' residual square-sums to the
    squared sine of the angle between the observed plane and the projected line's plane."""
    rng = np.random.default_rng(41)
    _, _, L, l2, R, t = scene(rng, 0, 8, noise=1.0)
    b = np.concatenate([l2, np.ones(l2.shape[:2] + (1,))], axis=2) @ np.linalg.inv(K).T
    N = np.cross(b[:, 0], b[:, 1])
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    none = np.zeros((0, 3))
    res = sospnp.solve_pnpl(none, None, L, None, bearings=none, line_normals=N, refine="lm")

    def f(Ri, ti):  # (I - N N^T) n_proj, |.|^2 = sin^2 of the angle between the planes
        n = np.cross(L[:, 0] @ Ri.T + ti, L[:, 1] @ Ri.T + ti)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return (n - np.sum(n * N, axis=1, keepdims=True) * N).ravel()

    Ro, to = least_squares_from(f, res.certificate.R, res.certificate.t)
    assert res.lm_status == "converged" and res.n_used == 8
    assert np.abs(res.R - Ro).max() < 1e-8 and np.abs(res.t - to).max() < 1e-8
    assert O.rotation_angle_between(res.R, R) < np.radians(1.0)


def test_covariance_and_loss_are_refine_pnpl_s():
    rng = np.random.default_rng(42)
    X, px, L, l2, _, _ = scene(rng, 6, 6, noise=1.0)
    px[0] += 40.0  # one outlier for the robust loss
    res = sospnp.solve_pnpl(X, px, L, l2, K, refine="lm", loss="huber", loss_scale=2.0)
    c = res.certificate
    ref = sospnp.refine_pnpl(X, px, L, l2, K, c.R, c.t, loss="huber", loss_scale=2.0)
    assert np.array_equal(res.R, ref.R) and np.array_equal(res.t, ref.t)
    C = sospnp.pnpl_covariance(X, px, L, l2, K, res.R, res.t, 0.7)
    assert np.array_equal(res.covariance(0.7), C)


def test_no_pose_is_nothing_to_refine_and_bad_arguments_name_themselves():
    X, px = np.array([[0, 0, 5.0]]), np.array([[320, 240.0]])
    L, l2 = np.array([[[1, 0, 5], [1, 1, 6.0]]]), np.array([[[400, 240], [400, 300.0]]])
    res = sospnp.solve_pnpl(X, px, L, l2, K, refine="lm")  # n + m < 3
    assert res.status == "degenerate" and res.lm_status == "nothing_to_refine"
    assert not res.refined and np.all(np.isnan(res.R))
    with pytest.raises(ValueError, match="loss"):
        sospnp.solve_pnpl(X, px, L, l2, K, loss="huber")
    with pytest.raises(ValueError, match="refine"):
        sospnp.solve_pnpl(X, px, L, l2, K, refine="gauss")
