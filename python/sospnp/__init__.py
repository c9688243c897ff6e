"""sospnp: certified globally optimal camera pose (PnP).

Conventions (used everywhere in sospnp):

* the pose is world-to-camera: ``x_cam = R @ X + t`` (pycolmap's ``cam_from_world``);
* the camera frame is OpenCV's: x right, y down, z forward;
* quaternions are Hamilton, ordered ``(w, x, y, z)``, with ``R = R(q)``.

The cost is the object-space error of Lu, Hager and Mjolsness (Eq. 1 of Keren, Osadchy,
Shahar, Sensors 2023): ``sum_i w_i ||(I - u_i u_i^T)(R X_i + t)||^2`` with unit bearings u_i.
"""

from __future__ import annotations

import numpy as np

from . import _core
from ._core import PnPResult, Solution

__version__ = _core.__version__
__all__ = ["solve_pnp", "PnPResult", "Solution", "__version__"]

_METHODS = ("relaxation",)


def _as_rows(a, name: str, cols: int) -> np.ndarray:
    """Any array-like of real numbers with shape (n, cols) -> C-contiguous float64."""
    if not isinstance(a, np.ndarray):
        try:
            a = np.asarray(a)
        except Exception as exc:  # ragged lists and the like
            raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (n, {cols}), got {a.shape}")
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.float64)
    return a


def _as_vector(a, name: str, n: int) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if a.ndim != 1 or a.shape[0] != n:
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if not np.isfinite(a).all() or (a < 0).any():
        raise ValueError(f"{name}: must be finite and non-negative")
    return a


def _as_camera_matrix(K) -> np.ndarray:
    K = np.asarray(K)
    if K.dtype.kind not in "fiu" or K.dtype == np.bool_:
        raise TypeError(f"K: expected real numbers, got dtype {K.dtype}")
    if K.shape != (3, 3):
        raise ValueError(f"K: expected a 3x3 camera matrix, got shape {K.shape}")
    K = np.ascontiguousarray(K, dtype=np.float64)
    if not np.isfinite(K).all():
        raise ValueError("K: contains NaN or infinite values")
    return K


def solve_pnp(
    points3d,
    points2d=None,
    K=None,
    *,
    bearings=None,
    weights=None,
    method: str = "relaxation",
) -> PnPResult:
    """Globally optimal, certified pose from n >= 3 correspondences.

    Give either pixels ``points2d`` (n, 2) with a pinhole camera matrix ``K`` (3, 3), or
    ``bearings`` (n, 3): viewing directions in the camera frame (any non-zero length).
    ``weights`` (n,) are optional non-negative per-point weights.

    ``method="relaxation"``: Algorithm 1, the 10x10 SOS relaxation solved by sospnp's own
    interior-point method, minimisers recovered from the moment matrix and polished by Newton
    steps on S^3.

    Returns a :class:`PnPResult` with ``R``, ``t``, ``q`` (w, x, y, z), ``cost`` (Eq. 1 at the
    pose), ``lower_bound`` (rigorous), ``gap``, ``rel_gap``, ``certified``, ``status``,
    ``iterations`` and ``solutions`` (all minima found, sorted by cost). ``certified`` is True
    only when ``gap <= 1e-9 * cost_scale + 1e-6 * cost``, which proves that no pose has a cost
    below ``cost - gap``.

    Raises ValueError or TypeError naming the offending argument on invalid input.
    """
    if not isinstance(method, str) or method not in _METHODS:
        raise ValueError(f"method: expected one of {_METHODS}, got {method!r}")
    X = _as_rows(points3d, "points3d", 3)
    n = X.shape[0]
    if n < 3:
        raise ValueError(f"points3d: need at least 3 points, got {n}")
    w = None if weights is None else _as_vector(weights, "weights", n)
    if bearings is not None:
        if points2d is not None or K is not None:
            raise ValueError("bearings: give either bearings or points2d with K, not both")
        U = _as_rows(bearings, "bearings", 3)
        if U.shape[0] != n:
            raise ValueError(f"bearings: expected {n} rows (one per 3D point), got {U.shape[0]}")
        return _core.solve_bearings(X, U, w, method)
    if points2d is None:
        raise ValueError("points2d: give points2d with K, or bearings")
    if K is None:
        raise ValueError("K: a 3x3 camera matrix is required with points2d")
    x = _as_rows(points2d, "points2d", 2)
    if x.shape[0] != n:
        raise ValueError(f"points2d: expected {n} rows (one per 3D point), got {x.shape[0]}")
    return _core.solve_pixels(X, x, _as_camera_matrix(K), w, method)
