"""Real-image pose: LO-RANSAC with the certified solver, LM refinement, pose covariance.

Conventions as everywhere in sospnp: ``x_cam = R @ X + t``, OpenCV camera frame, q = (w, x, y, z).
The 6-vector of a pose perturbation (covariances) is ``(w, dt)`` with ``R = expm([w]x) R0``
(rotation tangent vector in the camera frame) and ``t = t0 + dt``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from . import _core
from ._core import PnPResult, Solution
from ._validation import (
    as_camera_matrix,
    as_rotation,
    as_translation,
    check_camera,
    check_loss,
    check_max_iterations,
    check_observations,
    check_points3d,
    check_ransac_arguments,
    check_sigma,
    check_weights,
)
from .camera import Camera
from .options import SolveOptions, native_options

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray


as_camera_arg = check_camera  # the rule of the camera argument (sospnp._validation)


def _observations(points2d, camera: Camera, n: int) -> np.ndarray:
    return check_observations(points2d, "points2d", camera.observation_dim, n, finite=True)


def _points(points3d) -> np.ndarray:
    return check_points3d(points3d, finite=True)


def pose_covariance(
    points3d: ArrayLike,
    points2d: ArrayLike,
    camera: Camera | dict | ArrayLike,
    R: ArrayLike,
    t: ArrayLike,
    sigma_px: float,
    *,
    weights: Optional[ArrayLike] = None,
) -> NDArray[np.float64]:
    """6x6 covariance of (w, t) at the pose from the Gauss-Newton normal equations over the
    points in the camera's valid domain, ``sigma_px^2 (J^T W J)^-1``, for observation noise
    ``sigma_px / sqrt(w_i)`` (pixels; radians of the tangent-plane residual for the bearing
    camera; ``weights`` None: all 1). ``camera``: a :class:`Camera`, a dict of its parameters or
    a 3x3 K; ``R`` (3, 3), ``t`` (3,). See docs/refinement.md."""
    cam = as_camera_arg(camera)
    X = _points(points3d)
    x = _observations(points2d, cam, X.shape[0])
    sigma = check_sigma(sigma_px)
    Rm = as_rotation(R, "R")
    tv = as_translation(t, "t")
    w = check_weights(weights, X.shape[0], finite=True)
    return np.asarray(_core.pose_covariance(X, x, cam._native, Rm, tv, sigma, w))


def refine_pose(
    points3d: ArrayLike,
    points2d: ArrayLike,
    camera: Camera | dict | ArrayLike,
    R: ArrayLike,
    t: ArrayLike,
    *,
    loss: str = "none",
    loss_scale: float = 1.0,
    max_iterations: int = 100,
    weights: Optional[ArrayLike] = None,
) -> Any:
    """Levenberg-Marquardt on reprojection error through the camera model from (R, t)
    (docs/refinement.md).

    Minimises ``sum_i w_i rho(|r_i|^2)`` over the points in the camera's valid domain
    (``Camera.in_domain``: e.g. in front of a pinhole camera); the others are skipped, decided
    at every iteration. ``camera``: a :class:`Camera`, a dict of its parameters or a 3x3 K;
    ``weights`` (n,) finite, >= 0 (None: all 1; weight k counts as k copies of the point).
    Returns an object with R, t, q, rms (over the used points), initial_rms, iterations,
    converged, ``status`` ("converged", "max_iterations" or "nothing_to_refine": fewer than 3
    points of positive weight in the domain at the start, the start pose returned unchanged),
    ``refined`` (status != "nothing_to_refine"), ``n_used``, ``n_skipped`` (at the result) and
    ``cost``."""
    cam = as_camera_arg(camera)
    scale = check_loss(loss, loss_scale)
    iters = check_max_iterations(max_iterations)
    X = _points(points3d)
    x = _observations(points2d, cam, X.shape[0])
    Rm = as_rotation(R, "R")
    tv = as_translation(t, "t")
    w = check_weights(weights, X.shape[0], finite=True)
    return _core.refine_lm(X, x, cam._native, Rm, tv, loss, scale, iters, w)


class _NativeField:
    """A result field read from the result's ``_native`` (or, ``of_certificate``, from its
    ``certificate``) on first access, then kept in the instance's ``__dict__``, which shadows
    this non-data descriptor from then on (as functools.cached_property, without its lock)."""

    __slots__ = ("name", "of_certificate")

    def __init__(self, of_certificate: bool) -> None:
        self.of_certificate = of_certificate
        self.name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, objtype: Any = None) -> Any:
        if obj is None:
            return self
        src = obj.certificate if self.of_certificate else obj._native
        value = obj.__dict__[self.name] = getattr(src, self.name)
        return value


def _native_field(of_certificate: bool = False) -> Any:
    return _NativeField(of_certificate)


class _PoseResult:
    """What the robust results share: the pose ``R``, ``t``, ``q`` (world to camera), the
    ``certificate`` (:class:`PnPResult`) of its certified solve, and the data solved on (for
    ``covariance``)."""

    R: NDArray[np.float64]
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    certificate: PnPResult
    _data: tuple[Any, ...]


class RefinedResult(_PoseResult):
    """A :class:`PnPResult` refined by LM on reprojection error.

    ``R``, ``t``, ``q`` are the refined pose; ``reprojection_rms`` its RMS error (pixels, over
    the ``n_used`` points in the camera's valid domain; ``n_skipped`` the others);
    ``initial_rms`` that of the certified object-space optimum; ``lm_iterations``,
    ``converged``, ``lm_status`` ("converged", "max_iterations", "nothing_to_refine": fewer
    than 3 points in the domain, the certified pose returned unrefined) and ``refined``
    (``lm_status != "nothing_to_refine"``). The certificate fields (``certified``,
    ``lower_bound``, ``gap``, ``status``,
    ``cost``, ``solutions``, ...) are those of the object-space optimum, available unchanged
    (and as ``certificate``, the :class:`PnPResult`)."""

    reprojection_rms: float
    initial_rms: float
    lm_iterations: int
    converged: bool
    lm_status: str
    refined: bool
    n_used: int
    n_skipped: int

    def __init__(
        self,
        certificate: PnPResult,
        refined: Any,
        points3d: np.ndarray,
        points2d: np.ndarray,
        camera: Optional[Camera],
        weights: Optional[np.ndarray] = None,
    ) -> None:
        self.certificate = certificate
        # the native fields are already numpy float64 arrays, float, int, bool
        self.R = refined.R
        self.t = refined.t
        self.q = refined.q
        self.reprojection_rms = refined.rms
        self.initial_rms = refined.initial_rms
        self.lm_iterations = refined.iterations
        self.converged = refined.converged
        self.lm_status = refined.status
        self.refined = refined.refined
        self.n_used = refined.n_used
        self.n_skipped = refined.n_skipped
        self._data = (points3d, points2d, camera, weights)

    # The object-space certificate's fields, typed as in PnPResult.
    @property
    def cost(self) -> float:
        return self.certificate.cost

    @property
    def gamma(self) -> float:
        return self.certificate.gamma

    @property
    def lower_bound(self) -> float:
        return self.certificate.lower_bound

    @property
    def upper_bound(self) -> float:
        return self.certificate.upper_bound

    @property
    def slice_bound(self) -> float:
        return self.certificate.slice_bound

    @property
    def gap(self) -> float:
        return self.certificate.gap

    @property
    def rel_gap(self) -> float:
        return self.certificate.rel_gap

    @property
    def cost_scale(self) -> float:
        return self.certificate.cost_scale

    @property
    def certified(self) -> bool:
        return self.certificate.certified

    @property
    def status(self) -> str:
        return self.certificate.status

    @property
    def iterations(self) -> int:
        return self.certificate.iterations

    @property
    def slice_iterations(self) -> int:
        return self.certificate.slice_iterations

    @property
    def n_slices(self) -> int:
        return self.certificate.n_slices

    @property
    def n_points(self) -> int:
        return self.certificate.n_points

    @property
    def n_positive_depth(self) -> int:
        return self.certificate.n_positive_depth

    @property
    def solutions(self) -> list[Solution]:
        return self.certificate.solutions

    if not TYPE_CHECKING:

        def __getattr__(self, name):  # any other field of the certificate
            if name.startswith("__") or name in ("certificate", "_data"):
                raise AttributeError(name)
            return getattr(self.certificate, name)

    def covariance(self, sigma_px: float) -> NDArray[np.float64]:
        """6x6 covariance of (w, t) at the refined pose (see :func:`pose_covariance`; the solve's
        weights, if any)."""
        X, x, cam, w = self._data[:4]
        return pose_covariance(X, x, cam, self.R, self.t, sigma_px, weights=w)

    def __repr__(self) -> str:
        c = self.certificate
        return (
            f"{type(self).__name__}(status={c.status!r}, certified={c.certified}, "
            f"reprojection_rms={self.reprojection_rms:.6g})"
        )


class RansacResult(_PoseResult):
    """Result of :func:`estimate_pose_ransac`.

    ``R``, ``t``, ``q``: the pose; ``inliers`` (bool, n), ``n_inliers``; ``certificate``: the
    :class:`PnPResult` of the certified solve on the final inlier set, whose ``certified``,
    ``lower_bound``, ``gap``, ``status``, ``cost`` are also attributes here; ``iterations``
    (RANSAC samples), ``n_local_optimisations``, ``reprojection_rms`` (over the inliers, pixels
    or radians), ``score`` (MSAC), ``refined`` (LM ran and was kept).

    ``success``: the returned pose has at least ``min_inliers`` inliers (the minimum applied:
    the option, or its default rule) and their 3D points are not all but one on a line
    (docs/ransac.md).
    ``reason`` says why: ``"ok"``, ``"too_few_inliers"`` (no model, or the best one has fewer
    than ``min_inliers``) or ``"degenerate_inliers"``. On failure ``R``, ``t``, ``q`` are NaN,
    no point is an inlier, and ``best_support`` (the inlier count of the best model found, also
    set on success) tells how close it came."""

    # Each field is read from the native result on first access and then kept (_NativeField):
    # a call pays only for the fields its caller reads (each read makes a Python object).
    R: NDArray[np.float64] = _native_field()
    t: NDArray[np.float64] = _native_field()
    q: NDArray[np.float64] = _native_field()
    certificate: PnPResult = _native_field()
    inliers: NDArray[np.bool_] = _native_field()
    n_inliers: int = _native_field()
    iterations: int = _native_field()
    n_local_optimisations: int = _native_field()
    reprojection_rms: float = _native_field()
    score: float = _native_field()
    refined: bool = _native_field()
    success: bool = _native_field()
    reason: str = _native_field()
    min_inliers: int = _native_field()
    best_support: int = _native_field()
    certified: bool = _native_field(of_certificate=True)
    lower_bound: float = _native_field(of_certificate=True)
    gap: float = _native_field(of_certificate=True)
    rel_gap: float = _native_field(of_certificate=True)
    cost: float = _native_field(of_certificate=True)
    status: str = _native_field(of_certificate=True)

    def __init__(
        self,
        native: Any,
        points3d: np.ndarray,
        points2d: np.ndarray,
        camera: Camera | np.ndarray | None,
    ) -> None:
        self._native = native  # its fields are numpy float64 / bool arrays, int, float, bool, str
        self._data = (points3d, points2d, camera)

    def covariance(self, sigma_px: float) -> NDArray[np.float64]:
        """6x6 covariance of (w, t) at the returned pose over the inliers."""
        X, x, cam = self._data[:3]  # cam: a Camera or a checked K
        m = self.inliers
        return pose_covariance(X[m], x[m], cam, self.R, self.t, sigma_px)

    def __repr__(self) -> str:
        return (
            f"RansacResult(success={self.success}, reason={self.reason!r}, "
            f"n_inliers={self.n_inliers}, status={self.status!r}, "
            f"certified={self.certified}, iterations={self.iterations}, "
            f"reprojection_rms={self.reprojection_rms:.4g})"
        )


def estimate_pose_ransac(
    points3d: ArrayLike,
    points2d: ArrayLike,
    camera: Camera | dict | ArrayLike,
    *,
    threshold_px: float = 4.0,
    threshold_rad: Optional[float] = None,
    confidence: float = 0.9999,
    max_iterations: int = 10000,
    min_iterations: int = 0,
    seed: int = 0,
    method: str = "auto",
    options: Optional[SolveOptions] = None,
    refine: Optional[str] = None,
    loss: str = "none",
    loss_scale: float = 1.0,
    min_inliers: Optional[int] = None,
) -> RansacResult:
    """Robust pose from correspondences with outliers (LO-RANSAC).

    Hypotheses: P3P on random minimal samples (``seed``: deterministic); score: MSAC on the
    reprojection error in pixels through ``camera`` (a :class:`Camera`, a dict of its
    parameters, or a 3x3 K: the pinhole ``Camera.from_K(K)``); every new best hypothesis is
    locally optimised by the certified global solver (:func:`solve_pnp`, ``method`` or
    ``options``, a :class:`SolveOptions`) on its inliers; sampling stops adaptively at
    ``confidence`` (or ``max_iterations``; at least ``min_iterations`` samples); the final pose
    is the certified solve on all inliers. ``refine="lm"`` then refines on reprojection error
    (``loss``: none/huber/cauchy, ``loss_scale`` pixels; both only with ``refine="lm"``).

    ``success`` needs ``min_inliers`` inliers at the returned pose (default None: 6; 5 when
    n = 6; all n when n = 4, 5; 4 when n = 3) whose 3D points are not all but one on a line;
    otherwise ``success`` is False and ``reason`` says why (docs/ransac.md). Uniformly random
    correspondences give ``success=False, reason="too_few_inliers"``.

    For the ``"bearing"`` camera ``points2d`` are (n, 3) bearings and the threshold is the angle
    ``threshold_rad`` (default: ``threshold_px / 1000``, i.e. 4 px at a 1000 px focal length).
    """
    cam: Camera | np.ndarray
    native_camera: Any
    if type(camera) is np.ndarray:
        # a K: the pinhole camera Camera::from_K(K), made (and checked) in C++; the Camera
        # object is made only if covariance() asks for it
        cam = native_camera = as_camera_matrix(camera, "camera")
        is_bearing, dim = False, 2
    else:
        cam = camera_obj = check_camera(camera)
        native_camera, is_bearing = camera_obj._native, camera_obj.is_bearing
        dim = 3 if is_bearing else 2
    opts = native_options(options, method)
    args = check_ransac_arguments(
        is_bearing,
        opts,
        (threshold_px, threshold_rad, confidence, max_iterations, min_iterations, seed),
        (refine, loss, loss_scale, min_inliers),
    )
    # layouts here; the values (finite points3d, points2d) are checked in C++, same messages
    X = check_points3d(points3d)
    x = check_observations(points2d, "points2d", dim, X.shape[0])
    native = _core.ransac(X, x, native_camera, *args)
    return RansacResult(native, X, x, cam)
