"""Pose covariance from the Gauss-Newton normal equations against Monte Carlo scatter."""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")

import oracles as O  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402


@pytest.mark.parametrize("model", ["pinhole", "opencv"])
def test_covariance_matches_monte_carlo(model):
    rng = np.random.default_rng(11 if model == "pinhole" else 12)
    n, sigma, draws = 25, 1.0, 2000
    cam = (
        sospnp.Camera("pinhole", fx=800, fy=800, cx=640, cy=480)
        if model == "pinhole"
        else sospnp.Camera("opencv", fx=800, fy=810, cx=640, cy=480, dist=[-0.15, 0.04, 1e-3, 0, 0])
    )
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = np.array([0.2, -0.1, 5.0])
    Pc = np.column_stack([rng.uniform(-0.6, 0.6, (n, 2)), np.ones(n)]) * rng.uniform(3, 8, (n, 1))
    X = (Pc - t) @ R
    x0 = cam.project(Pc)
    C = sospnp.pose_covariance(X, x0, cam, R, t, sigma)
    assert C.shape == (6, 6) and np.allclose(C, C.T) and np.all(np.linalg.eigvalsh(C) > 0)
    samples = np.empty((draws, 6))
    for k in range(draws):
        x = x0 + rng.normal(scale=sigma, size=x0.shape)
        r = sospnp.refine_pose(X, x, cam, R, t)  # the reprojection-error optimum for this draw
        samples[k, :3] = Rotation.from_matrix(r.R @ R.T).as_rotvec()  # left perturbation
        samples[k, 3:] = r.t - t
    Cmc = np.cov(samples.T)
    # 2000 draws: the standard error of a variance is sqrt(2/2000) ~ 3%
    d = np.sqrt(np.diag(C))
    assert np.all(np.abs(np.sqrt(np.diag(Cmc)) / d - 1) < 0.15)
    rel = np.linalg.norm(Cmc - C) / np.linalg.norm(C)
    assert rel < 0.15, f"relative Frobenius difference {rel:.3f}"
    corr, corr_mc = C / np.outer(d, d), Cmc / np.outer(d, d)
    assert np.abs(corr - corr_mc).max() < 0.1


def test_result_covariance_methods(rng):
    cam = sospnp.Camera("pinhole", fx=800, fy=800, cx=640, cy=480)
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = np.array([0, 0, 6.0])
    Pc = np.column_stack([rng.uniform(-0.5, 0.5, (30, 2)), np.ones(30)]) * rng.uniform(
        3, 8, (30, 1)
    )
    X = (Pc - t) @ R
    x = cam.project(Pc) + rng.normal(scale=0.5, size=(30, 2))
    res = sospnp.solve_pnp(X, x, camera=cam, refine="lm")
    C = res.covariance(0.5)
    assert np.allclose(C, sospnp.pose_covariance(X, x, cam, res.R, res.t, 0.5))
    rr = sospnp.estimate_pose_ransac(X, x, cam)
    assert rr.covariance(2.0).shape == (6, 6)
    assert np.allclose(
        4 * sospnp.pose_covariance(X, x, cam, res.R, res.t, 1.0),
        sospnp.pose_covariance(X, x, cam, res.R, res.t, 2.0),
    )
    with pytest.raises(ValueError, match="sigma"):
        sospnp.pose_covariance(X, x, cam, res.R, res.t, 0.0)
