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

from . import _core, robust
from ._core import PnPResult, Solution
from ._validation import as_camera_matrix, as_rows, as_vector, check_count, check_method
from .batch import STATUS_NAMES, BatchResult, solve_pnp_batch
from .camera import Camera
from .robust import RansacResult, RefinedResult, estimate_pose_ransac, pose_covariance, refine_pose

__version__ = _core.__version__
__all__ = [
    "solve_pnp",
    "solve_pnp_batch",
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
    "__version__",
]

def solve_pnp(
    points3d,
    points2d=None,
    K=None,
    *,
    bearings=None,
    weights=None,
    method: str = "auto",
    n_slices: int = 100,
    num_threads: int | None = None,
    camera=None,
    refine: str | None = None,
    loss: str = "none",
    loss_scale: float = 1.0,
    fast_certificate: bool = True,
) -> PnPResult:
    """Globally optimal, certified pose from n >= 3 correspondences.

    Give either pixels ``points2d`` (n, 2) with a pinhole camera matrix ``K`` (3, 3), or
    ``bearings`` (n, 3): viewing directions in the camera frame (any non-zero length).
    ``weights`` (n,) are optional non-negative per-point weights.

    Methods:

    * ``"auto"`` (default): Algorithm 1; when its bound does not certify the pose (the
      relaxation is not tight on this input), Algorithm 2 runs too and its best slice points are
      polished; the result keeps Algorithm 1's lower bound, and ``status`` is ``"certified"`` or
      ``"best_found"`` (best pose found, with its gap).
    * ``"relaxation"``: Algorithm 1 only: the 10x10 SOS relaxation, solved certify-first (see
      ``fast_certificate``) or by sospnp's own interior-point method, minimisers recovered from
      the moment matrix and polished by Newton steps on S^3.
    * ``"slices"``: Algorithm 2 only: the exact minima of p4 on ``n_slices`` great 2-spheres of
      S^3 (6x6 SDPs, exact by Hilbert's theorem), the best polished on S^3; ``cost`` is an upper
      bound, no lower bound (``status == "upper_bound"``). ``num_threads`` (None: all cores)
      native threads share the slices; the result does not depend on it.
    * ``"lasserre"``: a BASELINE, for comparison only (the NPnP formulation of Jubran et al.,
      IROS 2022): the 15x15 degree-4 Lasserre relaxation of min p4 s.t. |q|^2 = 1 (66-variable
      image form) in place of Algorithm 1, then the same extraction, polish and certificate. Its
      bound provably equals Algorithm 1's; it is about 10x slower.

    Returns a :class:`PnPResult` with ``R``, ``t``, ``q`` (w, x, y, z), ``cost`` (Eq. 1 at the
    pose), ``lower_bound`` (rigorous), ``gap``, ``rel_gap``, ``certified``, ``status``,
    ``iterations`` and ``solutions`` (all minima found, sorted by cost). ``certified`` is True
    only when ``gap <= 1e-9 * cost_scale + 1e-6 * cost``, which proves that no pose has a cost
    below ``cost - gap``.

    ``camera`` (a :class:`Camera`, keyword, instead of ``K``): pixels are converted to bearings
    through the camera model (distortion included). ``refine="lm"`` refines the certified
    optimum by Levenberg-Marquardt on reprojection error (``loss``: "none", "huber", "cauchy";
    ``loss_scale`` in pixels) and returns a :class:`RefinedResult`: the refined pose and its
    ``reprojection_rms``, with the certificate of the object-space optimum.

    ``fast_certificate`` (default True; relaxation and auto): certify-first. The linear estimate
    (smallest eigenvector of P) is polished by Newton on S^3 and certified by a dual certificate
    built in closed form (``iterations == 0``), else from the first interior-point iterates;
    when neither closes, the interior-point method runs on as before. False runs Algorithm 1's
    interior-point method the paper's way (for benchmarks of the SDP itself). The bound is
    rigorous either way; see README "How the certificate is computed".

    Raises ValueError or TypeError naming the offending argument on invalid input.
    """
    if refine not in (None, "none", "lm"):
        raise ValueError(f"refine: expected None or 'lm', got {refine!r}")
    if camera is not None or refine == "lm":
        if camera is not None and (K is not None or bearings is not None):
            raise ValueError("camera: give camera with points2d, not K or bearings")
        cam = Camera.from_K(as_camera_matrix(K)) if camera is None and K is not None else camera
        if cam is None and bearings is not None:
            cam, obs = Camera("bearing"), bearings
        else:
            if cam is None or points2d is None:
                raise ValueError("points2d: refine='lm' needs points2d with K or camera, "
                                 "or bearings")
            cam, obs = robust.as_camera(cam), points2d
        U = cam.pixels_to_bearings(obs)
        res = solve_pnp(points3d, bearings=U, weights=weights, method=method, n_slices=n_slices,
                        num_threads=num_threads, fast_certificate=fast_certificate)
        if refine != "lm":
            return res
        ref = refine_pose(points3d, obs, cam, res.R, res.t, loss=loss, loss_scale=loss_scale)
        return RefinedResult(res, ref, np.asarray(points3d, float), np.asarray(obs, float), cam)
    check_method(method)
    if not isinstance(fast_certificate, (bool, np.bool_)):
        raise TypeError(f"fast_certificate: expected a bool, got {type(fast_certificate).__name__}")
    fast = bool(fast_certificate)
    n_slices = check_count(n_slices, "n_slices", 2)
    num_threads = check_count(num_threads, "num_threads", 0, allow_none=True)
    X = as_rows(points3d, "points3d", 3)
    n = X.shape[0]
    if n < 3:
        raise ValueError(f"points3d: need at least 3 points, got {n}")
    w = None if weights is None else as_vector(weights, "weights", n)
    if bearings is not None:
        if points2d is not None or K is not None:
            raise ValueError("bearings: give either bearings or points2d with K, not both")
        U = as_rows(bearings, "bearings", 3)
        if U.shape[0] != n:
            raise ValueError(f"bearings: expected {n} rows (one per 3D point), got {U.shape[0]}")
        return _core.solve_bearings(X, U, w, method, "image", n_slices, num_threads, fast)
    if points2d is None:
        raise ValueError("points2d: give points2d with K, or bearings")
    if K is None:
        raise ValueError("K: a 3x3 camera matrix is required with points2d")
    x = as_rows(points2d, "points2d", 2)
    if x.shape[0] != n:
        raise ValueError(f"points2d: expected {n} rows (one per 3D point), got {x.shape[0]}")
    # K's finiteness and invertibility are checked in C++ (pixels_to_bearings).
    return _core.solve_pixels(X, x, as_camera_matrix(K, check_finite=False), w, method, "image",
                              n_slices, num_threads, fast)
