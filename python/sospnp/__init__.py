"""sospnp: certified globally optimal camera pose (PnP).

Conventions (used everywhere in sospnp):

* the pose is world-to-camera: ``x_cam = R @ X + t`` (pycolmap's ``cam_from_world``);
* the camera frame is OpenCV's: x right, y down, z forward;
* quaternions are Hamilton, ordered ``(w, x, y, z)``, with ``R = R(q)``.

The cost is the object-space error of Lu, Hager and Mjolsness (Eq. 1 of Keren, Osadchy,
Shahar, Sensors 2023): ``sum_i w_i ||(I - u_i u_i^T)(R X_i + t)||^2`` with unit bearings u_i.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, Optional, Union, overload

from . import _core
from ._core import PnPResult, Solution
from ._validation import (
    as_camera_matrix,
    check_camera,
    check_line_weights,
    check_lines3d,
    check_observations,
    check_pnpl_observations,
    check_pnpl_points3d,
    check_points3d,
    check_refine_loss,
    check_rig_pnpl_call,
    check_weights,
)
from .batch import STATUS_NAMES, BatchResult, solve_pnp_batch
from .camera import Camera
from .gravity import GravityPrior
from .options import SdpOptions, SolveOptions, native_gravity, native_options
from .pnpl import (
    PnplRansacResult,
    PnplRefinedResult,
    estimate_pnpl_ransac,
    pnpl_covariance,
    refine_pnpl,
)
from .pnpl import refine_certified as _refine_certified_pnpl
from .pnpl_rig import (
    solve_generalized_pnpl,
    solve_generalized_pnpl_batch,
    solve_pnpl_batch,
    solve_rig_pnpl,
)
from .rig import (
    Rig,
    estimate_generalized_pose_ransac,
    generalized_pose_covariance,
    refine_generalized_pose,
    solve_generalized_pnp,
    solve_generalized_pnp_batch,
)
from .robust import (
    RansacResult,
    RefinedResult,
    estimate_pose_ransac,
    pose_covariance,
    refine_pose,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__version__: str = getattr(_core, "__version__")  # noqa: B009 (not in the generated stub)
__all__ = [
    "solve_pnp",
    "solve_pnp_batch",
    "SolveOptions",
    "SdpOptions",
    "PnPResult",
    "Solution",
    "BatchResult",
    "STATUS_NAMES",
    "Camera",
    "estimate_pose_ransac",
    "RansacResult",
    "RefinedResult",
    "refine_pose",
    "pose_covariance",
    "Rig",
    "solve_generalized_pnp",
    "solve_generalized_pnp_batch",
    "estimate_generalized_pose_ransac",
    "refine_generalized_pose",
    "generalized_pose_covariance",
    "solve_pnpl",
    "solve_pnpl_batch",
    "solve_generalized_pnpl",
    "solve_generalized_pnpl_batch",
    "estimate_pnpl_ransac",
    "refine_pnpl",
    "pnpl_covariance",
    "PnplRansacResult",
    "PnplRefinedResult",
    "GravityPrior",
    "__version__",
]

_solve_as_is = _core.solve_as_is
_solve_pnpl_as_is = _core.solve_pnpl_as_is
_NO_LOSS = "none"  # the default of loss (the same interned object)


@overload
def solve_pnp(
    points3d: ArrayLike,
    points2d: Optional[ArrayLike] = ...,
    K: Optional[ArrayLike] = ...,
    *,
    bearings: Optional[ArrayLike] = ...,
    weights: Optional[ArrayLike] = ...,
    camera: Union[Camera, dict, None] = ...,
    options: Optional[SolveOptions] = ...,
    method: str = ...,
    n_slices: int = ...,
    num_threads: Optional[int] = ...,
    fast_certificate: bool = ...,
    gravity: Optional[GravityPrior] = ...,
    refine: Literal["lm"],
    loss: str = ...,
    loss_scale: float = ...,
) -> RefinedResult: ...


@overload
def solve_pnp(
    points3d: ArrayLike,
    points2d: Optional[ArrayLike] = ...,
    K: Optional[ArrayLike] = ...,
    *,
    bearings: Optional[ArrayLike] = ...,
    weights: Optional[ArrayLike] = ...,
    camera: Union[Camera, dict, None] = ...,
    options: Optional[SolveOptions] = ...,
    method: str = ...,
    n_slices: int = ...,
    num_threads: Optional[int] = ...,
    fast_certificate: bool = ...,
    gravity: Optional[GravityPrior] = ...,
    refine: Optional[Literal["none"]] = ...,
    loss: Literal["none"] = ...,
    loss_scale: float = ...,
) -> PnPResult: ...


@overload
def solve_pnp(
    points3d: ArrayLike,
    points2d: Optional[ArrayLike] = ...,
    K: Optional[ArrayLike] = ...,
    *,
    bearings: Optional[ArrayLike] = ...,
    weights: Optional[ArrayLike] = ...,
    camera: Union[Camera, dict, None] = ...,
    options: Optional[SolveOptions] = ...,
    method: str = ...,
    n_slices: int = ...,
    num_threads: Optional[int] = ...,
    fast_certificate: bool = ...,
    gravity: Optional[GravityPrior] = ...,
    refine: Optional[str] = ...,
    loss: str = ...,
    loss_scale: float = ...,
) -> Union[PnPResult, RefinedResult]: ...


def solve_pnp(
    points3d: ArrayLike,
    points2d: Optional[ArrayLike] = None,
    K: Optional[ArrayLike] = None,
    *,
    bearings: Optional[ArrayLike] = None,
    weights: Optional[ArrayLike] = None,
    camera: Union[Camera, dict, None] = None,
    options: Optional[SolveOptions] = None,
    method: str = "auto",
    n_slices: int = 100,
    num_threads: Optional[int] = None,
    fast_certificate: bool = True,
    gravity: Optional[GravityPrior] = None,
    refine: Optional[str] = None,
    loss: str = "none",
    loss_scale: float = 1.0,
) -> Union[PnPResult, RefinedResult]:
    """Globally optimal, certified pose from n >= 3 correspondences.

    Observations, exactly one of:

    * ``points2d`` (n, 2) pixels with ``K`` (3, 3), a pinhole camera matrix
      ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`` (up to scale; upper-triangular with positive
      focal lengths, else ValueError): K is the pinhole camera ``Camera.from_K(K)``;
    * ``points2d`` with ``camera`` (a :class:`Camera`: pinhole, OpenCV, fisheye, ...; or a dict
      of its parameters): pixels go through the camera model, distortion included (for
      ``Camera("bearing")`` the "pixels" are (n, 3) bearings);
    * ``bearings`` (n, 3): viewing directions in the camera frame (any non-zero length).

    Pixels become bearings in one place, the camera's ``to_bearings`` (C++), as
    ``normalize(K^-1 [u, v, 1])`` for a pinhole camera. ``weights`` (n,) are optional
    non-negative per-point weights.

    Options, grouped as in C++ (``options=SolveOptions(...)``) or as keyword arguments (the
    keywords must keep their defaults when ``options`` is given):

    * ``method``: ``"auto"`` (default): Algorithm 1; when its bound does not certify the pose
      (the relaxation is not tight on this input), Algorithm 2 runs too and its best slice
      points are polished; the result keeps Algorithm 1's lower bound, and ``status`` is
      ``"certified"`` or ``"best_found"`` (best pose found, with its gap).
      ``"relaxation"``: Algorithm 1 only: the 10x10 SOS relaxation, solved certify-first (see
      ``fast_certificate``) or by sospnp's own interior-point method, minimisers recovered from
      the moment matrix and polished by Newton steps on S^3.
      ``"slices"``: Algorithm 2 only: the exact minima of p4 on ``n_slices`` great 2-spheres of
      S^3 (6x6 SDPs, exact by Hilbert's theorem), the best polished on S^3; ``cost`` is an upper
      bound, no lower bound (``status == "upper_bound"``).
      ``"lasserre"``: a BASELINE, for comparison only (the NPnP formulation of Jubran et al.,
      IROS 2022): the 15x15 degree-4 Lasserre relaxation of min p4 s.t. |q|^2 = 1 in place of
      Algorithm 1, then the same extraction, polish and certificate; same bound, ~10x slower.
    * ``n_slices`` (default 100): slices of Algorithm 2; ``num_threads`` (None: all cores):
      native threads sharing them; the result does not depend on it.
    * ``fast_certificate`` (default True; relaxation and auto): certify-first. The linear
      estimate (smallest eigenvector of P) is polished by Newton on S^3 and certified by a dual
      certificate built in closed form (``iterations == 0``), else from the first
      interior-point iterates; when neither closes, the interior-point method runs on. False
      runs Algorithm 1's interior-point method the paper's way (for benchmarks of the SDP
      itself). The bound is rigorous either way; see README "How the certificate is computed".
    * ``SolveOptions(formulation="moment")`` (options only): the paper's 34-variable SDP form
      for the interior-point method instead of the 21-variable image form; same bound.

    Returns a :class:`PnPResult` with ``R``, ``t``, ``q`` (w, x, y, z), ``cost`` (Eq. 1 at the
    pose), ``lower_bound`` (rigorous), ``gap``, ``rel_gap``, ``certified``, ``status``,
    ``iterations`` and ``solutions`` (the distinct minima found: ``solutions[0]`` is the pose
    returned, the others follow by increasing cost; see include/sospnp/types.h for the
    tolerance that makes two minima the same). ``certified`` is True
    only when ``gap <= 1e-9 * cost_scale + 1e-6 * cost``, which proves that no pose has a cost
    below ``cost - gap``.

    ``gravity``: a :class:`GravityPrior` (a known vertical, e.g. from an IMU; docs/gravity.md):
    the cost becomes Eq. 1 plus ``weight * |R @ world - camera|^2`` (unit vectors), minimised
    and certified as one; ``cost`` and the bounds include the prior's term. With a prior, two
    points suffice and collinear points are solved unless their line is parallel to ``world``.
    Not with ``refine="lm"`` (the LM knows no prior). ``None`` (default): no prior.

    ``refine="lm"`` refines the certified optimum by Levenberg-Marquardt on reprojection error
    through the camera (``loss``: "none", "huber", "cauchy"; ``loss_scale`` in pixels; both
    only with ``refine="lm"``; the LM minimises the same ``weights``' weighted sum) and returns a
    :class:`RefinedResult`: the refined pose and its ``reprojection_rms``, ``n_used`` /
    ``n_skipped`` (points outside the camera's valid domain, e.g. behind it, are skipped) and
    ``lm_status``, with the certificate of the object-space optimum (docs/refinement.md).

    Raises ValueError or TypeError naming the offending argument on invalid input.
    """
    # the defaults come back by identity (native_options' first case; a native object held
    # here, not in the options module, would outlive _core at exit: nanobind reports a leak)
    opts = native_options(options, method, n_slices, num_threads, fast_certificate)
    if (
        refine is not None
        or loss is not _NO_LOSS
        or type(loss_scale) is not float
        or loss_scale != 1.0
    ):
        loss_scale = check_refine_loss(refine, loss, loss_scale)  # not the defaults
    camera_obj: Optional[Camera] = None
    cam: Any  # None (bearings), a CameraNative, or a K for C++ Camera::from_K
    obs: Any
    if bearings is not None:
        if points2d is not None or K is not None or camera is not None:
            raise ValueError(
                "bearings: give bearings alone, or points2d with K or camera, not both"
            )
        cam, obs = None, bearings
    elif points2d is None:
        raise ValueError("points2d: give points2d with K or camera, or bearings")
    elif camera is not None:
        if K is not None:
            raise ValueError("camera: give camera or K, not both")
        camera_obj = camera if type(camera) is Camera else check_camera(camera)
        cam, obs = camera_obj._native, points2d
    elif K is not None:
        cam, obs = K, points2d  # a 3x3 K: the pinhole camera Camera::from_K(K), made in C++
    else:
        raise ValueError("K: a 3x3 camera matrix (or camera=) is required with points2d")
    # The arrays go to C++ as they are when they already are what their rules return (C++
    # checks what it reads: the values, the K); otherwise C++ returns None before any check
    # and the rules of sospnp._validation convert them or raise, once.
    X: Any = points3d
    w: Any = weights
    if gravity is not None:
        g = native_gravity(gravity, refine)
        X, obs, cam, w = _checked_arrays(points3d, obs, cam, weights, camera_obj, 2)
        return _core.solve(X, obs, cam, w, opts, g)
    res = _solve_as_is(X, obs, cam, w, opts)
    if res is None:
        X, obs, cam, w = _checked_arrays(points3d, obs, cam, weights, camera_obj)
        res = _core.solve(X, obs, cam, w, opts)
    if refine != "lm":
        return res
    if camera_obj is None:
        camera_obj = Camera("bearing") if cam is None else Camera.from_K(cam)
    ref = _core.refine_lm(X, obs, camera_obj._native, res.R, res.t, loss, loss_scale, 100, w)
    return RefinedResult(res, ref, X, obs, camera_obj, w)


def _checked_arrays(
    points3d: ArrayLike,
    obs: ArrayLike,
    cam: Any,
    weights: Optional[ArrayLike],
    camera_obj: Optional[Camera],
    min_points: int = 3,
) -> tuple:
    """solve_pnp's arrays through their rules (sospnp._validation), in the order of its
    signature -> (points3d, observations, camera (None, a CameraNative or a checked K),
    weights)."""
    X = check_points3d(points3d, minimum=min_points)
    n = X.shape[0]
    if cam is None:
        obs = check_observations(obs, "bearings", 3, n)
    elif camera_obj is not None:
        obs = check_observations(obs, "points2d", camera_obj.observation_dim, n)
    else:
        cam = as_camera_matrix(cam, "K")
        obs = check_observations(obs, "points2d", 2, n)
    return X, obs, cam, check_weights(weights, n)


def solve_pnpl(
    points3d: ArrayLike,
    points2d: Optional[ArrayLike] = None,
    lines3d: Optional[ArrayLike] = None,
    lines2d: Optional[ArrayLike] = None,
    K: Optional[ArrayLike] = None,
    *,
    camera: Union[Camera, dict, None] = None,
    bearings: Optional[ArrayLike] = None,
    line_normals: Optional[ArrayLike] = None,
    weights: Optional[ArrayLike] = None,
    line_weights: Optional[ArrayLike] = None,
    options: Optional[SolveOptions] = None,
    method: str = "auto",
    n_slices: int = 100,
    num_threads: Optional[int] = None,
    fast_certificate: bool = True,
    refine: Optional[str] = None,
    loss: str = "none",
    loss_scale: float = 1.0,
    rig: Optional[Rig] = None,
    camera_index: Optional[ArrayLike] = None,
    line_camera_index: Optional[ArrayLike] = None,
    gravity: Optional[GravityPrior] = None,
) -> Union[PnPResult, PnplRefinedResult]:
    """Globally optimal, certified pose from points and lines (PnPL; docs/lines.md).

    The cost adds to Eq. (1)'s points a plane residual for each of two points of every 3D line:
    ``sum_i w_i |(I - u_i u_i^T)(R X_i + t)|^2 + sum_j v_j sum_k (n_j . (R P_jk + t))^2``, n_j
    the unit normal of the plane through the camera centre and image line j.

    * ``points3d`` (n, 3) with ``points2d`` (n, 2) pixels; n may be 0 (arrays of shape (0, 3),
      (0, 2));
    * ``lines3d`` (m, 2, 3): two distinct points of each 3D line (the ends of a segment), with
      ``lines2d`` (m, 2, 2): two distinct pixels of its image line (any sub-segment: only the
      image line matters); m may be 0;
    * through ``K`` (3, 3) or ``camera`` (any :class:`Camera` model: pixels become bearings by
      its ``to_bearings``; the bearing camera takes (n, 3) and (m, 2, 3) bearings), or with
      ``bearings`` (n, 3) and ``line_normals`` (m, 3) in place of pixels and a camera;
    * ``weights`` (n,) and ``line_weights`` (m,): non-negative, default all ones.

    Options as :func:`solve_pnp` (``options`` or the keywords). Returns a :class:`PnPResult`
    whose fields mean what they mean for :func:`solve_pnp`, except that "in front" counts the
    points along their bearings and the lines' points by their depth z together
    (``n_points = n + 2 m``). Inputs that leave the pose free give ``status == "degenerate"``:
    n + m < 3, the projectors' sum singular (all normals in one plane, e.g. lines all parallel),
    or, with no points, lines all parallel or all through one point. Without lines the result
    is :func:`solve_pnp`'s. ``gravity``: a :class:`GravityPrior` as for :func:`solve_pnp`;
    with one, two points or a point and a line can fix the pose (two lines leave the
    translation along the intersection of their planes free: ``degenerate``).

    ``refine="lm"`` (``loss``, ``loss_scale`` as :func:`solve_pnp`'s) refines the certified
    optimum by :func:`refine_pnpl` (LM on the points' reprojection error and the distances of
    the segments' end pixels to the projected 3D lines, through the camera; with bearings and
    line normals, the bearing camera's: a line's two residuals square-sum to the squared sine
    of the angle between its observed plane and the projected line's) and returns a
    :class:`PnplRefinedResult`, the refined pose with the certificate of the object-space
    optimum (docs/lines.md).

    With ``rig`` (a :class:`Rig`), ``camera_index`` (n,) and ``line_camera_index`` (m,) name
    the camera of each point and line, pixels go through each camera's model and the pose is
    rig-from-world: :meth:`Rig.solve_pnpl` (docs/lines.md, "Rigs"); ``gravity`` then has its
    ``camera`` vector in the RIG frame (:meth:`Rig.gravity_prior` rotates a camera's reading).

    Raises ValueError or TypeError naming the offending argument on invalid input.
    """
    opts = native_options(options, method, n_slices, num_threads, fast_certificate)
    if (
        refine is not None
        or loss is not _NO_LOSS
        or type(loss_scale) is not float
        or loss_scale != 1.0
    ):
        loss_scale = check_refine_loss(refine, loss, loss_scale)
    if rig is not None:
        check_rig_pnpl_call(rig, K, camera, bearings, line_normals, refine)
        return solve_rig_pnpl(
            rig, points3d, points2d, camera_index, lines3d, lines2d, line_camera_index, opts,
            weights, line_weights, gravity,
        )  # fmt: skip
    g = native_gravity(gravity, refine)
    # The arrays go to C++ as they are when they already are what their rules return (C++
    # checks their values); otherwise C++ returns None before any check and the rules below
    # convert them or raise, once. A camera other than a Camera (a dict, a K) goes the rules' way.
    if g is None and refine is None and (camera is None or type(camera) is Camera):
        res = _solve_pnpl_as_is(
            points3d, lines3d, points2d, lines2d, K, camera if camera is None else camera._native,
            bearings, line_normals, weights, line_weights, opts,
        )  # fmt: skip
        if res is not None:
            return res
    X = check_pnpl_points3d(points3d)
    L = check_lines3d(lines3d)
    n, m = X.shape[0], L.shape[0]
    obs, lobs, cam = check_pnpl_observations(
        points2d, lines2d, K, camera, bearings, line_normals, n, m
    )
    w, v = check_weights(weights, n), check_line_weights(line_weights, m)
    res = _core.solve_pnpl(X, obs, L, lobs, cam, w, v, opts, g)
    if refine != "lm":
        return res
    return _refine_certified_pnpl(res, (X, obs, L, lobs), cam, w, v, loss, loss_scale)
