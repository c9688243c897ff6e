"""Real-image pose: LO-RANSAC with the certified solver, LM refinement, pose covariance.

Conventions as everywhere in sospnp: ``x_cam = R @ X + t``, OpenCV camera frame, q = (w, x, y, z).
The 6-vector of a pose perturbation (covariances) is ``(w, dt)`` with ``R = expm([w]x) R0``
(rotation tangent vector in the camera frame) and ``t = t0 + dt``.
"""

from __future__ import annotations

import numpy as np

from . import _core
from ._validation import as_rows, check_method
from .camera import Camera, as_camera

LOSSES = ("none", "huber", "cauchy")


def _observations(points2d, camera: Camera, n: int) -> np.ndarray:
    d = camera.observation_dim
    x = as_rows(points2d, "points2d", d)
    if x.shape[0] != n:
        raise ValueError(f"points2d: expected {n} rows (one per 3D point), got {x.shape[0]}")
    if not np.isfinite(x).all():
        raise ValueError("points2d: contains NaN or infinite values")
    return x


def _points(points3d) -> np.ndarray:
    X = as_rows(points3d, "points3d", 3)
    if X.shape[0] < 3:
        raise ValueError(f"points3d: need at least 3 points, got {X.shape[0]}")
    if not np.isfinite(X).all():
        raise ValueError("points3d: contains NaN or infinite values")
    return X


def _check_loss(loss, loss_scale):
    if not isinstance(loss, str) or loss not in LOSSES:
        raise ValueError(f"loss: expected one of {LOSSES}, got {loss!r}")
    loss_scale = float(loss_scale)
    if not (loss_scale > 0 and np.isfinite(loss_scale)):
        raise ValueError(f"loss_scale: must be positive and finite, got {loss_scale!r}")
    return loss_scale


def pose_covariance(points3d, points2d, camera, R, t, sigma_px: float) -> np.ndarray:
    """6x6 covariance of (w, t) at the pose from the Gauss-Newton normal equations,
    ``sigma_px^2 (J^T J)^-1``, for isotropic observation noise ``sigma_px`` (pixels; radians
    of the tangent-plane residual for the bearing camera)."""
    camera = as_camera(camera)
    X = _points(points3d)
    x = _observations(points2d, camera, X.shape[0])
    sigma = float(sigma_px)
    if not (sigma > 0 and np.isfinite(sigma)):
        raise ValueError("sigma_px: must be positive and finite")
    R = np.ascontiguousarray(R, dtype=np.float64)
    t = np.ascontiguousarray(np.asarray(t, dtype=np.float64).reshape(3))
    return np.asarray(_core.pose_covariance(X, x, camera._native, R, t, sigma))


def refine_pose(points3d, points2d, camera, R, t, *, loss: str = "none", loss_scale: float = 1.0,
                max_iterations: int = 100):
    """Levenberg-Marquardt on reprojection error through the camera model from (R, t).

    Returns an object with R, t, q, rms, initial_rms, iterations, converged."""
    camera = as_camera(camera)
    loss_scale = _check_loss(loss, loss_scale)
    X = _points(points3d)
    x = _observations(points2d, camera, X.shape[0])
    R = np.ascontiguousarray(R, dtype=np.float64)
    t = np.ascontiguousarray(np.asarray(t, dtype=np.float64).reshape(3))
    return _core.refine_lm(X, x, camera._native, R, t, loss, loss_scale, int(max_iterations))


class RefinedResult:
    """A :class:`PnPResult` refined by LM on reprojection error.

    ``R``, ``t``, ``q`` are the refined pose; ``reprojection_rms`` its RMS error (pixels);
    ``initial_rms`` that of the certified object-space optimum. The certificate fields
    (``certified``, ``lower_bound``, ``gap``, ``status``, ``cost``, ``solutions``, ...) are those of
    the object-space optimum, available unchanged (and as ``certificate``)."""

    def __init__(self, certificate, refined, points3d, points2d, camera):
        self.certificate = certificate
        self.R = np.asarray(refined.R)
        self.t = np.asarray(refined.t)
        self.q = np.asarray(refined.q)
        self.reprojection_rms = refined.rms
        self.initial_rms = refined.initial_rms
        self.lm_iterations = refined.iterations
        self.converged = refined.converged
        self._data = (points3d, points2d, camera)

    def __getattr__(self, name):
        if name.startswith("__") or name == "certificate":
            raise AttributeError(name)
        return getattr(self.certificate, name)

    def covariance(self, sigma_px: float) -> np.ndarray:
        """6x6 covariance of (w, t) at the refined pose (see :func:`pose_covariance`)."""
        X, x, cam = self._data
        return pose_covariance(X, x, cam, self.R, self.t, sigma_px)

    def __repr__(self):
        c = self.certificate
        return (f"RefinedResult(status={c.status!r}, certified={c.certified}, "
                f"reprojection_rms={self.reprojection_rms:.6g})")


class RansacResult:
    """Result of :func:`estimate_pose_ransac`.

    ``R``, ``t``, ``q``: the pose; ``inliers`` (bool, n), ``n_inliers``; ``certificate``: the
    :class:`PnPResult` of the certified solve on the final inlier set, whose ``certified``,
    ``lower_bound``, ``gap``, ``status``, ``cost`` are also attributes here; ``iterations``
    (RANSAC samples), ``n_local_optimisations``, ``reprojection_rms`` (over the inliers, pixels
    or radians), ``refined`` (LM ran), ``success``."""

    def __init__(self, native, points3d, points2d, camera):
        self.R = np.asarray(native.R)
        self.t = np.asarray(native.t)
        self.q = np.asarray(native.q)
        self.inliers = np.asarray(native.inliers, dtype=bool)
        self.n_inliers = int(native.n_inliers)
        self.iterations = int(native.iterations)
        self.n_local_optimisations = int(native.n_local_optimisations)
        self.reprojection_rms = float(native.reprojection_rms)
        self.score = float(native.score)
        self.refined = bool(native.refined)
        self.success = bool(native.success)
        self.certificate = native.certificate
        c = self.certificate
        self.certified = bool(c.certified)
        self.lower_bound = c.lower_bound
        self.gap = c.gap
        self.rel_gap = c.rel_gap
        self.cost = c.cost
        self.status = c.status
        self._data = (points3d, points2d, camera)

    def covariance(self, sigma_px: float) -> np.ndarray:
        """6x6 covariance of (w, t) at the returned pose over the inliers."""
        X, x, cam = self._data
        m = self.inliers
        return pose_covariance(X[m], x[m], cam, self.R, self.t, sigma_px)

    def __repr__(self):
        return (f"RansacResult(n_inliers={self.n_inliers}, status={self.status!r}, "
                f"certified={self.certified}, iterations={self.iterations}, "
                f"reprojection_rms={self.reprojection_rms:.4g})")


def estimate_pose_ransac(points3d, points2d, camera, *, threshold_px: float = 4.0,
                         threshold_rad: float | None = None, confidence: float = 0.9999,
                         max_iterations: int = 10000, min_iterations: int = 0, seed: int = 0,
                         method: str = "auto", refine: str | None = None, loss: str = "none",
                         loss_scale: float = 1.0) -> RansacResult:
    """Robust pose from correspondences with outliers (LO-RANSAC).

    Hypotheses: P3P on random minimal samples (``seed``: deterministic); score: MSAC on the
    reprojection error in pixels through ``camera`` (a :class:`Camera`, or a 3x3 K); every new
    best hypothesis is locally optimised by the certified global solver (:func:`solve_pnp`,
    ``method``) on its inliers; sampling stops adaptively at ``confidence`` (or
    ``max_iterations``); the final pose is the certified solve on all inliers.
    ``refine="lm"`` then refines on reprojection error (``loss``: none/huber/cauchy,
    ``loss_scale`` pixels).

    For the ``"bearing"`` camera ``points2d`` are (n, 3) bearings and the threshold is the angle
    ``threshold_rad`` (default: ``threshold_px / 1000``, i.e. 4 px at a 1000 px focal length).
    """
    if not isinstance(camera, Camera):
        if isinstance(camera, dict):
            camera = Camera(**camera)
        else:
            camera = Camera.from_K(camera)
    check_method(method)
    if refine not in (None, "none", "lm"):
        raise ValueError(f"refine: expected None or 'lm', got {refine!r}")
    loss_scale = _check_loss(loss, loss_scale)
    X = _points(points3d)
    x = _observations(points2d, camera, X.shape[0])
    if camera.is_bearing:
        th = float(threshold_px) / 1000.0 if threshold_rad is None else float(threshold_rad)
    else:
        th = float(threshold_px)
    if not (th > 0 and np.isfinite(th)):
        raise ValueError(f"threshold_px: must be positive and finite, got {th!r}")
    confidence = float(confidence)
    if not (0 < confidence < 1):
        raise ValueError(f"confidence: must be in (0, 1), got {confidence!r}")
    if isinstance(max_iterations, bool) or int(max_iterations) < 1:
        raise ValueError(f"max_iterations: expected an integer >= 1, got {max_iterations!r}")
    seed = int(seed)
    if seed < 0:
        raise ValueError("seed: must be >= 0")
    native = _core.ransac(X, x, camera._native, th, confidence, int(max_iterations), seed, method,
                          refine == "lm", loss, loss_scale, int(min_iterations))
    return RansacResult(native, X, x, camera)
