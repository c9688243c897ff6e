"""Points and lines seen by a camera rig (docs/lines.md, "Rigs"), and many PnPL problems in one
call.

Conventions of :mod:`sospnp.rig`: ``x_cam = R_k @ x_rig + t_k`` for camera k, the result is
rig-from-world ``x_rig = R @ X + t``. A line seen by camera k gives the plane residual
``n_k . (R_k (R P + t) + t_k) = (R_k.T n_k) . (R P + t - c_k)``: a rank-one projector with the ray
origin ``c_k``, the same shape as a rig point's, so the cost

    sum_i w_i |(I - u_i u_i^T)(R X_i + t - c_i)|^2 + sum_j v_j sum_k (n_j . (R P_jk + t - d_j))^2

(rig frame) is minimised globally and certified as :func:`sospnp.solve_pnpl`'s, with a
gravity prior (``gravity=``, docs/gravity.md) ``weight * |R @ world - camera|^2`` added, its
``camera`` vector in the RIG frame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from . import _core
from . import _validation as rules
from .batch import BatchResult
from .options import SolveOptions, native_gravity, native_options

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ._core import PnPResult
    from .gravity import GravityPrior

__all__ = ["solve_generalized_pnpl", "solve_pnpl_batch", "solve_generalized_pnpl_batch"]


def solve_generalized_pnpl(
    points3d: ArrayLike, bearings: ArrayLike, origins: ArrayLike, lines3d: ArrayLike,
    line_normals: ArrayLike, line_origins: ArrayLike, *, line_axes: Optional[ArrayLike] = None,
    weights: Optional[ArrayLike] = None, line_weights: Optional[ArrayLike] = None,
    options: Optional[SolveOptions] = None, method: str = "auto", n_slices: int = 100,
    num_threads: Optional[int] = None, fast_certificate: bool = True,
    gravity: Optional[GravityPrior] = None,
) -> PnPResult:  # fmt: skip
    """Globally optimal, certified rig pose (rig-from-world) from points and lines given in the
    rig frame (the low level of :meth:`sospnp.Rig.solve_pnpl`).

    * ``points3d`` (n, 3) with ``bearings`` (n, 3) and ``origins`` (n, 3): the ray of each point
      (the centre of the camera that saw it); n may be 0;
    * ``lines3d`` (m, 2, 3) with ``line_normals`` (m, 3), the normal of each image line's plane
      rotated into the rig frame (``R_k.T @ n``), and ``line_origins`` (m, 3), the centre of the
      camera that saw it; m may be 0;
    * ``line_axes`` (m, 3): that camera's optical axis in the rig frame (``R_k.T @ [0, 0, 1]``),
      along which the in-front proof measures the depth of the line's points (None: z);
    * ``weights`` (n,), ``line_weights`` (m,): non-negative, default all ones.

    Options as :func:`sospnp.solve_pnp`. Returns a :class:`sospnp.PnPResult` (``n_points`` =
    n + 2 m, "in front" along each point's bearing and each line point's camera axis). Without
    lines the result is :func:`sospnp.solve_generalized_pnp`'s; with one centre c and every
    axis z, :func:`sospnp.solve_pnpl`'s with t shifted by c. Degenerate inputs (n + m < 3, the
    projectors' sum singular, points on one line, lines alone all parallel) give
    ``status == "degenerate"``. ``gravity``: a :class:`sospnp.GravityPrior` whose ``camera``
    vector is in the rig frame (docs/gravity.md): the cost gains ``weight * |R @ world -
    camera|^2`` and two blocks (points or lines) suffice, as for :func:`sospnp.solve_pnpl`.
    Raises ValueError or TypeError naming the argument."""
    opts = native_options(options, method, n_slices, num_threads, fast_certificate)
    g = native_gravity(gravity)
    X, U, C, L, N, D, A = _rig_frame_arrays(
        points3d, bearings, origins, lines3d, line_normals, line_origins, line_axes
    )
    w = rules.check_weights(weights, X.shape[0])
    v = rules.check_line_weights(line_weights, L.shape[0])
    return _core.solve_generalized_pnpl(X, U, C, L, N, D, A, w, v, opts, g)


def _rig_frame_arrays(
    points3d: ArrayLike, bearings: ArrayLike, origins: ArrayLike, lines3d: ArrayLike,
    line_normals: ArrayLike, line_origins: ArrayLike, line_axes: ArrayLike | None,
) -> tuple:  # fmt: skip
    """The rig-frame arrays of solve_generalized_pnpl(_batch) through their rules -> (points3d,
    bearings, origins, lines3d, line_normals, line_origins, line_axes ((0, 3) for None))."""
    X = rules.check_pnpl_points3d(points3d)
    L = rules.check_lines3d(lines3d)
    n, m = X.shape[0], L.shape[0]
    U = rules.check_observations(bearings, "bearings", 3, n)
    C = rules.check_observations(origins, "origins", 3, n)
    N = rules.check_line_normals(line_normals, m)
    D = rules.check_line_rows(line_origins, "line_origins", m)
    return X, U, C, L, N, D, rules.check_line_axes(line_axes, m)


def rig_line_rays(rig: Any, lines2d: ArrayLike, line_camera_index: ArrayLike, m: int) -> tuple:
    """End pixels (m, 2, d) of the image segments of cameras ``line_camera_index`` (m,) ->
    rig-frame plane normals, camera centres and optical axes, each (m, 3)."""
    x = rules.check_lines2d(lines2d, rig.observation_dim, m)
    if not np.isfinite(x).all():
        raise ValueError("lines2d: contains NaN or infinite values")
    k = rules.check_camera_index(line_camera_index, m, len(rig), "line_camera_index")
    if m == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    C, U = rig._native.rays(np.ascontiguousarray(x.reshape(2 * m, -1)), np.repeat(k, 2))
    U = np.asarray(U).reshape(m, 2, 3)
    if not np.isfinite(U).all():
        raise ValueError("lines2d: a pixel could not be undistorted (no inverse)")
    N = np.cross(U[:, 0], U[:, 1])
    s = np.linalg.norm(N, axis=1)
    bad = np.flatnonzero(~(s > 1e-12))
    if bad.size:
        raise ValueError(
            f"lines2d: segment {bad[0]} has two ends along the same bearing (a line needs two "
            "distinct end pixels)"
        )
    axes = np.array([R[2] for R, _ in rig.cam_from_rig]).reshape(-1, 3)[k]
    D = np.asarray(C).reshape(m, 2, 3)[:, 0]
    return np.ascontiguousarray(N / s[:, None]), np.ascontiguousarray(D), np.ascontiguousarray(axes)


def _required(v: Optional[ArrayLike], name: str) -> ArrayLike:
    if v is None:
        raise ValueError(f"{name}: required with a rig ((n, 2), (n,), (m, 2, 2), (m,))")
    return v


def solve_rig_pnpl(
    rig: Any,
    points3d: ArrayLike,
    points2d: Optional[ArrayLike],
    camera_index: Optional[ArrayLike],
    lines3d: Optional[ArrayLike],
    lines2d: Optional[ArrayLike],
    line_camera_index: Optional[ArrayLike],
    opts: Any,
    weights: Optional[ArrayLike] = None,
    line_weights: Optional[ArrayLike] = None,
    gravity: Optional[GravityPrior] = None,
) -> PnPResult:
    """:meth:`sospnp.Rig.solve_pnpl` with its options made (``opts``, a SolveOptionsNative)."""
    g = native_gravity(gravity)
    points2d = _required(points2d, "points2d")
    camera_index = _required(camera_index, "camera_index")
    lines2d = _required(lines2d, "lines2d")
    line_camera_index = _required(line_camera_index, "line_camera_index")
    X = rules.check_pnpl_points3d(points3d)
    L = rules.check_lines3d(lines3d)
    n, m = X.shape[0], L.shape[0]
    x = rules.check_observations(points2d, "points2d", rig.observation_dim, n, finite=True)
    k = rules.check_camera_index(camera_index, n, len(rig))
    C, U = rig._native.rays(x, k)
    C, U = np.asarray(C).reshape(n, 3), np.asarray(U).reshape(n, 3)
    if not np.isfinite(U).all():
        raise ValueError("points2d: a pixel could not be undistorted (no inverse)")
    N, D, A = rig_line_rays(rig, lines2d, line_camera_index, m)
    w = rules.check_weights(weights, n)
    v = rules.check_line_weights(line_weights, m)
    return _core.solve_generalized_pnpl(X, U, C, L, N, D, A, w, v, opts, g)


def solve_pnpl_batch(
    points3d: ArrayLike, points2d: ArrayLike | None = None, offsets: ArrayLike | None = None,
    lines3d: ArrayLike | None = None, lines2d: ArrayLike | None = None,
    line_offsets: ArrayLike | None = None, K: ArrayLike | None = None, *,
    bearings: ArrayLike | None = None, line_normals: ArrayLike | None = None,
    options: SolveOptions | None = None, method: str = "auto", num_threads: int | None = None,
) -> BatchResult:  # fmt: skip
    """Solve m PnPL problems given as flat arrays (as :func:`sospnp.solve_pnp_batch`): problem
    i owns points ``offsets[i]:offsets[i+1]`` and lines ``line_offsets[i]:line_offsets[i+1]``.

    ``points3d`` (N, 3), ``lines3d`` (M, 2, 3), with either ``points2d`` (N, 2) and ``lines2d``
    (M, 2, 2) end pixels through ``K`` ((3, 3) or one per problem, (m, 3, 3); checked before any
    solve), or ``bearings`` (N, 3) and ``line_normals`` (M, 3). Each result equals
    :func:`sospnp.solve_pnpl`'s on that problem, whatever ``num_threads``; a problem that fails
    gets its status code and a NaN pose, the others are unaffected. Returns a
    :class:`sospnp.BatchResult`; the GIL is released, Ctrl-C stops the batch."""
    opts = native_options(options, method)
    if options is not None and num_threads is None:
        num_threads = options.num_threads
    threads = rules.check_num_threads(num_threads)
    X = rules.as_rows(points3d, "points3d", 3)
    L = rules.check_lines3d(lines3d)
    o, lo = _both_offsets(offsets, line_offsets, X.shape[0], L.shape[0])
    m = o.shape[0] - 1
    if bearings is not None or line_normals is not None:
        if points2d is not None or lines2d is not None or K is not None:
            raise ValueError(
                "bearings: give bearings and line_normals, or points2d and lines2d with K"
            )
        if bearings is None or line_normals is None:
            name = "bearings" if bearings is None else "line_normals"
            raise ValueError(f"{name}: bearings and line_normals go together")
        obs = rules.check_observations(bearings, "bearings", 3, X.shape[0])
        lobs = rules.check_line_normals(line_normals, L.shape[0])
        Ks = None
    else:
        if points2d is None or lines2d is None:
            name = "points2d" if points2d is None else "lines2d"
            raise ValueError(
                f"{name}: give points2d and lines2d with K, or bearings and line_normals"
            )
        obs = rules.check_observations(points2d, "points2d", 2, X.shape[0])
        lobs = rules.check_lines2d(lines2d, 2, L.shape[0])
        Ks = rules.check_batch_K(K, m)
    d = _core.solve_pnpl_batch(X, obs, o, L, lobs, lo, Ks, opts, threads)
    d["certified"] = d["certified"].astype(bool)
    return BatchResult(**d)


def _both_offsets(offsets: Any, line_offsets: Any, n: int, m: int) -> tuple:
    """The points' and the lines' CSR offsets of a PnPL batch, as many of each."""
    if offsets is None:
        raise ValueError("offsets: required (m + 1 row offsets of the points, CSR style)")
    if line_offsets is None:
        raise ValueError("line_offsets: required (m + 1 row offsets of the lines, CSR style)")
    o = rules.check_offsets(offsets, n)
    lo = rules.check_offsets(line_offsets, m, "line_offsets", "lines")
    if lo.shape != o.shape:
        raise ValueError(
            f"line_offsets: expected {o.shape[0]} entries (as offsets), got {lo.shape[0]}"
        )
    return o, lo


def solve_generalized_pnpl_batch(
    points3d: ArrayLike,
    bearings: ArrayLike,
    origins: ArrayLike,
    offsets: ArrayLike,
    lines3d: ArrayLike,
    line_normals: ArrayLike,
    line_origins: ArrayLike,
    line_offsets: ArrayLike,
    *,
    line_axes: ArrayLike | None = None,
    options: SolveOptions | None = None,
    method: str = "auto",
    num_threads: int | None = None,
) -> BatchResult:
    """Many rig PnPL problems in one call (native threads): problem i owns rows
    ``offsets[i]:offsets[i+1]`` of ``points3d``, ``bearings``, ``origins`` (each (N, 3)) and
    ``line_offsets[i]:line_offsets[i+1]`` of ``lines3d`` (M, 2, 3), ``line_normals``,
    ``line_origins`` and ``line_axes`` (each (M, 3); None: all z), as
    :func:`solve_generalized_pnpl` takes them. Each row equals that call's result; a bad
    problem gets its own status. Returns a :class:`sospnp.BatchResult`."""
    opts = native_options(options, method)
    if options is not None and num_threads is None:
        num_threads = options.num_threads
    threads = rules.check_num_threads(num_threads)
    X, U, C, L, N, D, A = _rig_frame_arrays(
        points3d, bearings, origins, lines3d, line_normals, line_origins, line_axes
    )
    if line_axes is None:
        A = None  # the batch's "all z"
    o, lo = _both_offsets(offsets, line_offsets, X.shape[0], L.shape[0])
    d = _core.solve_generalized_pnpl_batch(X, U, C, o, L, N, D, A, lo, opts, threads)
    d["certified"] = d["certified"].astype(bool)
    return BatchResult(**d)
