"""The LM's per-point kernel for the pinhole and OpenCV models (Camera::project_many's chunked
path, src/geometry/camera.cc): its pixels against cv2.projectPoints, its domain against the
camera's, and its Jacobian (through the pose covariance sigma^2 (J^T J)^-1) against finite
differences of cv2.projectPoints, for every coefficient count, across chunk boundaries."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import sospnp
from sospnp import _core

K = np.array([[800.0, 0.0, 320.0], [0.0, 780.0, 240.0], [0.0, 0.0, 1.0]])
DISTS = {
    "pinhole": None,
    "k1": [-0.08, 0, 0, 0, 0],
    "4": [-0.25, 0.08, 5e-4, -5e-4],
    "5": [-0.25, 0.08, 5e-4, -5e-4, -0.01],
    "8 rational": [-0.25, 0.08, 5e-4, -5e-4, -0.01, 0.02, 0.01, 0.003],
    "12 prism": [-0.2, 0.05, 1e-3, -1e-3, 0.01, 0.0, 0.0, 0.0, 1e-3, -2e-4, 5e-4, 1e-4],
}


def _camera(dist):
    return sospnp.Camera.from_K(K, dist=None if dist is None else np.array(dist, float))


def _scene(rng, n):
    R = cv2.Rodrigues(rng.normal(0, 0.4, 3))[0]
    t = np.array([0.1, -0.2, 6.0])
    Xc = np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(4, 8, n)])
    return (Xc - t) @ R, R, t


def _cv2_pixels(X, R, t, dist):
    d = np.zeros(5) if dist is None else np.array(dist, float)
    return cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, d)[0].reshape(-1, 2)


@pytest.mark.parametrize("name", list(DISTS))
@pytest.mark.parametrize("n", [3, 64, 65, 200])
def test_kernel_pixels_match_cv2(name, n):
    rng = np.random.default_rng(n)
    X, R, t = _scene(rng, n)
    cam = _camera(DISTS[name])
    px = _cv2_pixels(X, R, t, DISTS[name])
    obs = px + rng.normal(0, 0.5, px.shape)
    rms = _core.reprojection_rms(X, obs, cam._native, R, t)
    ref = np.sqrt(np.mean(np.sum((px - obs) ** 2, 1)))
    assert abs(rms - ref) <= 1e-9 * ref
    # the single-point path (Camera.project) gives the same pixels up to rounding
    assert np.abs(cam.project(X @ R.T + t) - px).max() < 1e-8


@pytest.mark.parametrize("name", ["pinhole", "5", "8 rational"])
def test_kernel_domain(name):
    """A point behind the camera, or (distorted models) beyond the fold, anywhere in a chunk:
    the RMS over all points is infinite, as the camera's domain says."""
    rng = np.random.default_rng(3)
    X, R, t = _scene(rng, 130)
    cam = _camera(DISTS[name])
    obs = _cv2_pixels(X, R, t, DISTS[name])
    assert np.isfinite(_core.reprojection_rms(X, obs, cam._native, R, t))
    for i in (0, 63, 64, 129):
        Xb = X.copy()
        Xb[i] = R.T @ (np.array([0.0, 0.0, -1.0]) - t)  # behind the camera
        assert _core.reprojection_rms(Xb, obs, cam._native, R, t) == np.inf
        if name != "pinhole":  # far off axis: beyond the fold of the radial factor
            Xb[i] = R.T @ (np.array([50.0, 0.0, 1.0]) - t)
            assert _core.reprojection_rms(Xb, obs, cam._native, R, t) == np.inf


def _numeric_jacobian(X, R, t, dist):
    """d pixels / d (w, dt) with R(w) = exp([w]x) R, by central differences of cv2."""
    J = np.zeros((2 * len(X), 6))
    for k in range(6):
        h = 1e-6
        e = np.zeros(6)
        e[k] = h
        plus = _cv2_pixels(X, cv2.Rodrigues(e[:3])[0] @ R, t + e[3:], dist)
        e[k] = -h
        minus = _cv2_pixels(X, cv2.Rodrigues(e[:3])[0] @ R, t + e[3:], dist)
        J[:, k] = ((plus - minus) / (2 * h)).ravel()
    return J


@pytest.mark.parametrize("name", list(DISTS))
def test_kernel_jacobian_matches_finite_differences(name):
    rng = np.random.default_rng(11)
    X, R, t = _scene(rng, 70)
    cam = _camera(DISTS[name])
    obs = _cv2_pixels(X, R, t, DISTS[name])
    cov = np.asarray(_core.pose_covariance(X, obs, cam._native, R, t, 1.0))
    J = _numeric_jacobian(X, R, t, DISTS[name])
    ref = np.linalg.inv(J.T @ J)
    assert np.abs(cov - ref).max() <= 1e-5 * np.abs(ref).max()


@pytest.mark.parametrize("name", ["pinhole", "5", "8 rational"])
def test_kernel_simd_copies_give_the_same_bits(name):
    """Every copy of the kernel this build and CPU have (AVX-512, AVX2, portable): no FMA in
    any, so the LM's pose and the covariance are the same bits."""
    rng = np.random.default_rng(5)
    X, R, t = _scene(rng, 150)
    cam = _camera(DISTS[name])
    obs = _cv2_pixels(X, R, t, DISTS[name]) + rng.normal(0, 0.5, (150, 2))
    R0 = cv2.Rodrigues(np.array([0.01, -0.02, 0.01]))[0] @ R
    out = {}
    prev = _core._set_simd_limit(2)
    try:
        for limit in (2, 1, 0):
            _core._set_simd_limit(limit)
            lm = _core.refine_lm(X, obs, cam._native, R0, t + 0.05, "none", 1.0, 100)
            cov = np.asarray(_core.pose_covariance(X, obs, cam._native, R, t, 1.0))
            out.setdefault(_core._simd_name(), (lm.R.tobytes(), lm.t.tobytes(), cov.tobytes()))
    finally:
        _core._set_simd_limit(prev)
    assert "portable" in out
    for copy, bits in out.items():
        assert bits == out["portable"], copy
