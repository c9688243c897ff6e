"""PoseLib drop-in: ``poselib.estimate_absolute_pose(points2D, points3D, camera, ransac_opt,
bundle_opt, initial_pose)`` -> ``(pose, info)`` with PoseLib 2.0's arguments and return values,
solved by sospnp's LO-RANSAC (certified solves on the inlier sets) and LM (docs/colmap.md).

``camera``: a ``poselib.Camera`` or PoseLib's dict ``{"model", "width", "height", "params"}``
(COLMAP's model names and parameter order), or a :class:`sospnp.Camera`. ``ransac_opt`` keys
used: ``max_reproj_error`` (px, default 12), ``success_prob`` (0.9999), ``max_iterations``
(100000), ``min_iterations`` (1000), ``seed`` (0); ``bundle_opt``: ``loss_type`` (TRIVIAL,
HUBER or CAUCHY, PoseLib's default CAUCHY), ``loss_scale`` (px; default half of
``max_reproj_error``, as PoseLib's Python binding), ``max_iterations`` (100). Other keys
of PoseLib's options are accepted and not used.

The pose is a ``poselib.CameraPose`` when poselib is installed, else a :class:`CameraPose` with
the same fields (``q`` (w, x, y, z), ``t``, ``R``, ``Rt``, ``center``); ``x_cam = R X + t``.
``info``: ``num_inliers``, ``inlier_ratio``, ``inliers`` (list of bool), ``iterations``,
``refinements``, ``model_score`` (sospnp's MSAC score), as PoseLib's.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from .camera import Camera

__all__ = ["estimate_absolute_pose", "CameraPose"]

_LOSSES = {"TRIVIAL": "none", "HUBER": "huber", "CAUCHY": "cauchy"}


class CameraPose:
    """PoseLib's CameraPose fields (used when poselib is not installed)."""

    def __init__(self, R: Any = None, t: Any = None) -> None:
        self.R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
        self.t = np.zeros(3) if t is None else np.asarray(t, dtype=np.float64).reshape(3)

    @property
    def q(self) -> np.ndarray:
        return _quat(self.R)

    @property
    def Rt(self) -> np.ndarray:
        return np.hstack([self.R, self.t[:, None]])

    @property
    def center(self) -> np.ndarray:
        return -self.R.T @ self.t

    def __repr__(self) -> str:
        return f"CameraPose(q={self.q}, t={self.t})"


def _quat(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z), w >= 0, of a rotation matrix (Shepperd's method)."""
    m = R
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    qa = np.asarray(q)
    qa /= np.linalg.norm(qa)
    return qa if qa[0] >= 0 else -qa


def _camera(camera: Any) -> Camera:
    if isinstance(camera, Camera):
        return camera
    if isinstance(camera, dict):
        try:
            model, params = camera["model"], camera["params"]
        except KeyError as e:
            raise ValueError(f"camera: the dict needs 'model' and 'params' (missing {e})") from None
        w, h = int(camera.get("width", 0) or 0), int(camera.get("height", 0) or 0)
    elif hasattr(camera, "model_name") and hasattr(camera, "params"):
        model, params = camera.model_name(), camera.params
        w, h = int(camera.width), int(camera.height)
    else:
        raise TypeError(
            "camera: expected a poselib.Camera, PoseLib's camera dict or a "
            f"sospnp.Camera, got {type(camera).__name__}"
        )
    # PoseLib allows width = height = 0 (unknown): the image size does not enter the model
    return Camera.from_colmap(str(model), max(w, 1), max(h, 1), np.asarray(params, float))


def _pose_out(R: np.ndarray, t: np.ndarray) -> Any:
    try:
        import poselib
    except ImportError:
        return CameraPose(R, t)
    p = poselib.CameraPose()
    p.q = _quat(R)
    p.t = np.asarray(t, dtype=np.float64).reshape(3)
    return p


def _opt(d: Optional[dict], name: str) -> dict:
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise TypeError(f"{name}: expected a dict of PoseLib options, got {type(d).__name__}")
    return d


def _failure_info(iterations: int, n: int) -> dict:
    """PoseLib's info dict when no pose was found."""
    return {
        "refinements": 0,
        "iterations": iterations,
        "num_inliers": 0,
        "inlier_ratio": 0.0,
        "model_score": float("inf"),
        "inliers": [False] * n,
    }


def estimate_absolute_pose(
    points2D: Any,
    points3D: Any,
    camera: Any,
    ransac_opt: Optional[dict] = None,
    bundle_opt: Optional[dict] = None,
    initial_pose: Any = None,
) -> tuple[Any, dict]:
    """``poselib.estimate_absolute_pose`` -> ``(pose, info)`` (see the module docstring).
    ``initial_pose`` (a CameraPose): its inliers seed the search as a first hypothesis in
    PoseLib; here it is scored against the RANSAC pose and the better one is refined."""
    from ._validation import as_rows
    from .robust import estimate_pose_ransac, refine_pose

    ro, bo = _opt(ransac_opt, "ransac_opt"), _opt(bundle_opt, "bundle_opt")
    cam = _camera(camera)
    x = as_rows(points2D, "points2D", 2)
    X = as_rows(points3D, "points3D", 3)
    if len(x) != len(X):
        raise ValueError(f"points2D: expected {len(X)} rows (one per 3D point), got {len(x)}")
    th = float(ro.get("max_reproj_error", 12.0))
    loss_type = str(bo.get("loss_type", "CAUCHY")).upper()
    if loss_type not in _LOSSES:
        raise ValueError(
            f"bundle_opt: loss_type must be one of {sorted(_LOSSES)}, got {loss_type!r}"
        )
    max_it = int(ro.get("max_iterations", 100000))
    res = estimate_pose_ransac(
        X,
        x,
        cam,
        threshold_px=th,
        confidence=min(float(ro.get("success_prob", 0.9999)), 1.0),
        max_iterations=max_it,
        min_iterations=min(int(ro.get("min_iterations", 1000)), max_it),
        seed=int(ro.get("seed", 0)),
    )
    n = len(X)

    def inliers_of(R: np.ndarray, t: np.ndarray) -> np.ndarray:
        Xc = X @ R.T + t
        px = np.asarray(cam.project(Xc))
        e = np.sum((px - x) ** 2, axis=1)
        return (Xc[:, 2] > 0) & (e < th * th)

    if not res.success and initial_pose is None:
        return _pose_out(np.eye(3), np.zeros(3)), _failure_info(int(res.iterations), n)
    R, t = np.asarray(res.R), np.asarray(res.t).reshape(3)
    m = inliers_of(R, t) if res.success else np.zeros(n, bool)
    if initial_pose is not None:
        R0, t0 = np.asarray(initial_pose.R, float), np.asarray(initial_pose.t, float).reshape(3)
        m0 = inliers_of(R0, t0)
        if m0.sum() > m.sum():
            R, t, m = R0, t0, m0
    refinements = 0
    if m.sum() >= 3:
        ref = refine_pose(
            X[m],
            x[m],
            cam,
            R,
            t,
            loss=_LOSSES[loss_type],
            loss_scale=float(bo.get("loss_scale", 0.5 * th)),
            max_iterations=max(1, int(bo.get("max_iterations", 100))),
        )
        if np.isfinite(ref.R).all() and np.isfinite(ref.t).all():
            R, t = np.asarray(ref.R), np.asarray(ref.t).reshape(3)
            m = inliers_of(R, t)
            refinements = 1
    info = {
        "refinements": refinements,
        "iterations": int(res.iterations),
        "num_inliers": int(m.sum()),
        "inlier_ratio": float(m.sum()) / max(n, 1),
        "model_score": float(res.score),
        "inliers": [bool(v) for v in m],
    }
    return _pose_out(R, t), info
