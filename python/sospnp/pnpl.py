"""Points and lines on real images: LO-RANSAC, LM refinement and the pose covariance
(docs/lines.md). The certified solve itself is :func:`sospnp.solve_pnpl`.

Conventions as everywhere in sospnp: ``x_cam = R @ X + t``, OpenCV camera frame,
q = (w, x, y, z). A line's residual in the LM is the pair of signed distances (pixels) of the two
observed end pixels of its segment (any sub-segment of the projection) to the projected 3D line,
as PoseLib's point-line bundle (docs/lines.md).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np

from . import _core
from ._validation import (
    as_camera_matrix,
    as_rotation,
    as_translation,
    check_camera,
    check_line_weights,
    check_lines2d,
    check_lines3d,
    check_loss,
    check_max_iterations,
    check_observations,
    check_pnpl_points3d,
    check_ransac_arguments,
    check_sigma,
    check_weights,
)
from .camera import Camera
from .options import SolveOptions, native_options
from .robust import RansacResult, RefinedResult

_ransac_pnpl_as_is = _core.ransac_pnpl_as_is  # the fast path (a module global: tests swap it)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = [
    "estimate_pnpl_ransac",
    "refine_pnpl",
    "pnpl_covariance",
    "PnplRansacResult",
    "PnplRefinedResult",
]


def _camera_of(K, camera) -> Camera:
    """The camera of a points-and-lines call: ``camera`` (a Camera, a dict of its parameters or a
    3x3 K) or ``K``, exactly one (a local rule: solve_pnpl's check_pnpl_observations also takes
    bearings and normals, which these functions do not)."""
    if camera is not None:
        if K is not None:
            raise ValueError("camera: give camera or K, not both")
        return check_camera(camera)
    if K is None:
        raise ValueError("K: a 3x3 camera matrix (or camera=) is required")
    return Camera.from_K(as_camera_matrix(K, "K"))


def _data(points3d, points2d, lines3d, lines2d, cam: Camera) -> tuple:
    """The four arrays' layouts (n or m may be 0) -> C-contiguous float64; values in C++."""
    X = check_pnpl_points3d(points3d)
    L = check_lines3d(lines3d)
    dim = cam.observation_dim
    x = check_observations(points2d, "points2d", dim, X.shape[0])
    lx = check_lines2d(lines2d, dim, L.shape[0])
    return X, x, L, lx


def refine_pnpl(
    points3d: ArrayLike, points2d: ArrayLike, lines3d: ArrayLike, lines2d: ArrayLike,
    camera: Union[Camera, dict, ArrayLike], R: ArrayLike, t: ArrayLike,
    *, loss: str = "none", loss_scale: float = 1.0, max_iterations: int = 100,
    weights: Optional[ArrayLike] = None, line_weights: Optional[ArrayLike] = None,
) -> Any:  # fmt: skip
    """Levenberg-Marquardt from (R, t) on the points' reprojection error and, per line, the
    signed distances of the two observed end pixels to the projected 3D line (pixels, in the
    undistorted image to first order; for the bearing camera, sines of the angles of the end
    bearings to the projected line's plane), through the camera model.

    ``points3d`` (n, 3), ``points2d`` (n, 2); ``lines3d`` (m, 2, 3), ``lines2d`` (m, 2, 2) (n or
    m may be 0); ``camera``: a :class:`Camera`, a dict of its parameters or a 3x3 K; ``weights``
    (n,), ``line_weights`` (m,): finite, >= 0 (None: all 1). A point or a line with a 3D point
    outside the camera's valid domain is skipped, decided at every iteration. Returns the
    result of :func:`sospnp.refine_pose` (R, t, q, rms over the used residuals, initial_rms,
    iterations, converged, status, refined, n_used, n_skipped: points and lines together, cost).
    """
    cam = check_camera(camera)
    scale = check_loss(loss, loss_scale)
    iters = check_max_iterations(max_iterations)
    X, x, L, lx = _data(points3d, points2d, lines3d, lines2d, cam)
    Rm, tv = as_rotation(R, "R"), as_translation(t, "t")
    w = check_weights(weights, X.shape[0], finite=True)
    v = check_line_weights(line_weights, L.shape[0])
    return _core.refine_pnpl_lm(X, x, L, lx, cam._native, Rm, tv, loss, scale, iters, w, v)


def pnpl_covariance(
    points3d: ArrayLike, points2d: ArrayLike, lines3d: ArrayLike, lines2d: ArrayLike,
    camera: Union[Camera, dict, ArrayLike], R: ArrayLike, t: ArrayLike, sigma_px: float,
    *, weights: Optional[ArrayLike] = None, line_weights: Optional[ArrayLike] = None,
) -> NDArray[np.float64]:  # fmt: skip
    """6x6 covariance of (w, t) at the pose, ``sigma_px^2 (J^T W J)^-1`` over the residuals of
    :func:`refine_pnpl` in the camera's valid domain (as :func:`sospnp.pose_covariance`)."""
    cam = check_camera(camera)
    X, x, L, lx = _data(points3d, points2d, lines3d, lines2d, cam)
    sigma = check_sigma(sigma_px)
    Rm, tv = as_rotation(R, "R"), as_translation(t, "t")
    w = check_weights(weights, X.shape[0], finite=True)
    v = check_line_weights(line_weights, L.shape[0])
    return np.asarray(_core.pnpl_covariance(X, x, L, lx, cam._native, Rm, tv, sigma, w, v))


class PnplRefinedResult(RefinedResult):
    """Result of :func:`sospnp.solve_pnpl` with ``refine="lm"``: the certified PnPL optimum
    refined by :func:`refine_pnpl` (LM on the reprojection error of the points and the lines
    through the camera). The fields of :class:`sospnp.RefinedResult`: ``R``, ``t``, ``q`` the
    refined pose, ``reprojection_rms`` over the ``n_used`` items (points and lines together),
    ``lm_status``, ...; the certificate fields (``certified``, ``lower_bound``, ``gap``,
    ``status``, ``cost``, ...) are those of the object-space optimum, the start of the LM."""

    _lines: tuple[Any, ...]  # lines3d, their observations as refined, line_weights

    def covariance(self, sigma_px: float) -> NDArray[np.float64]:
        """6x6 covariance of (w, t) at the refined pose over the points and lines
        (:func:`pnpl_covariance`; the solve's weights)."""
        X, x, cam, w = self._data[:4]
        L, lx, v = self._lines
        return pnpl_covariance(X, x, L, lx, cam, self.R, self.t, sigma_px, weights=w,
                               line_weights=v)  # fmt: skip


class _Unrefined:
    """The LM's result fields for a certificate without a pose (NaN): "nothing_to_refine"."""

    def __init__(self, certificate: Any, n_items: int) -> None:
        self.R, self.t, self.q = certificate.R, certificate.t, certificate.q
        self.rms = self.initial_rms = float("nan")
        self.iterations, self.converged, self.status = 0, False, "nothing_to_refine"
        self.refined, self.n_used, self.n_skipped = False, 0, n_items


def _end_bearings(normals: np.ndarray) -> np.ndarray:
    """Two orthonormal bearings spanning the plane of each unit normal (m, 3) -> (m, 2, 3): the
    bearing camera's segment ends of a plane given by its normal (the LM's two residuals of a
    line then square-sum to |P n'|^2, n' the projected line's unit normal and P the projector
    onto the plane: the same for any orthonormal pair)."""
    a = np.cross(normals, np.eye(3)[np.argmin(np.abs(normals), axis=1)])
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    return np.stack([a, np.cross(normals, a)], axis=1)


def refine_certified(
    certificate: Any, data: tuple, native_camera: Any, weights: Any, line_weights: Any,
    loss: str, loss_scale: float,
) -> PnplRefinedResult:  # fmt: skip
    """solve_pnpl's ``refine="lm"``: :func:`refine_pnpl` from the certified pose ``certificate``
    on the solve's checked arrays ``data`` (points3d, observations, lines3d, line observations:
    end pixels, or unit normals when ``native_camera`` is None, the bearing camera then)."""
    X, x, L, lx = data
    cam = Camera("bearing") if native_camera is None else Camera.__new__(Camera)
    if native_camera is None:
        lx = _end_bearings(lx)
    else:
        cam._native = native_camera
    w = None if weights is None else check_weights(weights, X.shape[0], finite=True)
    v = line_weights  # as solve_pnpl checked it; its values are checked in C++
    ref: Any
    if math.isfinite(certificate.t[0]):  # no pose: R and t are all NaN together
        ref = _core.refine_pnpl_lm(
            X, x, L, lx, cam._native, certificate.R, certificate.t, loss, loss_scale, 100, w, v
        )
    else:  # no pose to start from (e.g. "degenerate"): returned as it is
        ref = _Unrefined(certificate, X.shape[0] + L.shape[0])
    res = PnplRefinedResult(certificate, ref, X, x, cam, w)
    res._lines = (L, lx, v)
    return res


class _InlierSplit:
    """``inliers`` and ``line_inliers`` of a PnplRansacResult: the native inliers (the points',
    then the lines') split on first access of either, both then kept in the instance's
    ``__dict__`` (which shadows this non-data descriptor)."""

    def __get__(self, obj: Any, objtype: Any = None) -> Any:
        if obj is None:
            return self
        both = np.asarray(obj._native.inliers, dtype=bool)
        n = obj._data[0].shape[0]
        obj.inliers, obj.line_inliers = both[:n], both[n:]
        return obj.__dict__[self.name]

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name


def _inlier_split() -> Any:
    return _InlierSplit()


class PnplRansacResult(RansacResult):
    """Result of :func:`estimate_pnpl_ransac`: the fields of :class:`RansacResult`, with
    ``inliers`` (bool, n) the points' and ``line_inliers`` (bool, m) the lines'; ``n_inliers``,
    ``min_inliers`` and ``best_support`` count points and lines together."""

    inliers: NDArray[np.bool_] = _inlier_split()
    line_inliers: NDArray[np.bool_] = _inlier_split()

    def __init__(self, native: Any, data: tuple, camera: Any) -> None:  # a Camera or a K
        X, x, L, lx = data
        super().__init__(native, X, x, camera)
        self._data = (X, x, camera, L, lx)

    def covariance(self, sigma_px: float) -> NDArray[np.float64]:
        """6x6 covariance of (w, t) at the returned pose over the inlier points and lines."""
        X, x, cam, L, lx = self._data  # cam: a Camera or a K (the fast path's)
        p, m = self.inliers, self.line_inliers
        return pnpl_covariance(X[p], x[p], L[m], lx[m], cam, self.R, self.t, sigma_px)

    def __repr__(self) -> str:
        return (
            f"PnplRansacResult(success={self.success}, reason={self.reason!r}, "
            f"n_inliers={self.n_inliers}, status={self.status!r}, "
            f"certified={self.certified}, iterations={self.iterations}, "
            f"reprojection_rms={self.reprojection_rms:.4g})"
        )


def estimate_pnpl_ransac(
    points3d: ArrayLike, points2d: ArrayLike, lines3d: ArrayLike, lines2d: ArrayLike,
    K: Optional[ArrayLike] = None,
    *, camera: Union[Camera, dict, None] = None,
    threshold_px: float = 4.0, threshold_rad: Optional[float] = None, confidence: float = 0.9999,
    max_iterations: int = 10000, min_iterations: int = 0, seed: int = 0,
    method: str = "auto", options: Optional[SolveOptions] = None,
    refine: Optional[str] = None, loss: str = "none", loss_scale: float = 1.0,
    min_inliers: Optional[int] = None,
) -> PnplRansacResult:  # fmt: skip
    """Robust pose from point and line correspondences with outliers (LO-RANSAC).

    Hypotheses: minimal samples of any three items (``seed``: deterministic), solved by the
    solver of their mix (P3P, P2P1L, P1P2L, P3L); score: MSAC on the points' reprojection error
    and the lines' error (the RMS of the distances of the two projected 3D points to the
    observed image line), in pixels through ``K`` or ``camera``; every new best hypothesis
    re-solved by :func:`sospnp.solve_pnpl` on its inliers; the final pose is the certified solve
    on all inliers, ``refine="lm"`` then :func:`refine_pnpl` on them. Arguments and the success
    rule as :func:`sospnp.estimate_pose_ransac`, counted over points and lines together (an
    item behind the camera is never an inlier); uniformly random correspondences give
    ``success=False, reason="too_few_inliers"``. ``points3d`` (n, 3), ``points2d`` (n, 2),
    ``lines3d`` (m, 2, 3), ``lines2d`` (m, 2, 2) (n or m may be 0, n + m >= 3).
    """
    # The arrays and options go to C++ as they are when they already are what their rules
    # return or accept (C++ checks the arrays' values); otherwise C++ returns None before any
    # check and the rules below convert them or raise, once, in their order.
    if camera is None or type(camera) is Camera:
        try:
            opts = native_options(options, method)
        except (TypeError, ValueError):
            opts = None  # the rules raise it, after the camera's
        if opts is not None:
            native = _ransac_pnpl_as_is(
                points3d, points2d, lines3d, lines2d, K,
                camera if camera is None else camera._native,
                threshold_px, threshold_rad, confidence, max_iterations, min_iterations, seed,
                opts, refine, loss, loss_scale, min_inliers,
            )  # fmt: skip
            if native is not None:
                data = (points3d, points2d, lines3d, lines2d)
                return PnplRansacResult(native, data, K if camera is None else camera)
    cam = _camera_of(K, camera)
    opts = native_options(options, method)
    args = check_ransac_arguments(
        cam.is_bearing,
        opts,
        (threshold_px, threshold_rad, confidence, max_iterations, min_iterations, seed),
        (refine, loss, loss_scale, min_inliers),
    )
    X, x, L, lx = data = _data(points3d, points2d, lines3d, lines2d, cam)
    native = _core.ransac_pnpl(X, x, L, lx, cam._native, *args)
    return PnplRansacResult(native, data, cam)
