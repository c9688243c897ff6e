"""Multi-camera rigs: certified generalized (non-central) PnP, LO-RANSAC, LM refinement.

Conventions (PoseLib's ``CameraRig`` and pycolmap's ``Rig``; stated once here):

* camera k's pose in the rig is ``cam_from_rig[k] = (R_k, t_k)``: ``x_cam = R_k @ x_rig + t_k``;
* the rig's pose, the result of every solver here, is rig-from-world: ``x_rig = R @ X + t``,
  so a world point is seen by camera k at ``x_cam = R_k @ (R @ X + t) + t_k``;
* camera k's centre in the rig frame is ``c_k = -R_k.T @ t_k``; observation i (camera
  ``camera_index[i]``, bearing ``u_i`` in that camera) is the ray ``c_k + s R_k.T @ u_i``;
* camera frames are OpenCV's (x right, y down, z forward); quaternions (w, x, y, z).

The cost is Eq. (1) with ray origins, ``sum_i w_i ||(I - u_i u_i^T)(R X_i + t - c_i)||^2`` (rig
frame), minimised globally and certified as :func:`sospnp.solve_pnp` does (the same quartic in
the quaternion, docs/rigs.md). With one camera at the identity it is the
central problem and every result equals the central one.

A gravity prior (``gravity=``, a :class:`sospnp.GravityPrior`, docs/gravity.md) adds
``weight * |R @ world - camera|^2`` with R the rig's rotation, so its ``camera`` vector is the
vertical in the RIG frame: a reading ``g_k`` in camera k's frame is ``R_k.T @ g_k`` there
(:meth:`Rig.gravity_prior` does that rotation).

Rig file (JSON; ``sospnp solve --rig``, :meth:`Rig.from_dict`)::

    {"cameras": [
       {"model": "pinhole", "fx": 800, "fy": 800, "cx": 320, "cy": 240,
        "cam_from_rig": {"R": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "t": [0, 0, 0]}},
       {"model": "opencv", "fx": 800, "fy": 800, "cx": 320, "cy": 240, "dist": [-0.1, 0, 0, 0],
        "cam_from_rig": {"q": [0.966, 0, 0.259, 0], "t": [-0.5, 0, 0]}}]}

Each camera takes the keywords of :class:`sospnp.Camera`; ``cam_from_rig`` has ``t`` and either
``R`` (3x3) or ``q`` (w, x, y, z); it defaults to the identity.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Union

import numpy as np

from . import _core
from . import _validation as rules
from .batch import BatchResult
from .camera import Camera, as_camera
from .gravity import GravityPrior
from .options import SolveOptions, native_gravity, native_options
from .robust import RansacResult, RefinedResult, _points

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ._core import PnPResult, RansacResultNative, RefineResultNative

__all__ = [
    "Rig",
    "solve_generalized_pnp",
    "solve_generalized_pnp_batch",
    "gp3p",
    "estimate_generalized_pose_ransac",
    "refine_generalized_pose",
    "generalized_pose_covariance",
]


def _quat_to_rotation(q: ArrayLike) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _pose(p: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A pose as (R, t), a 3x4 [R | t] or 4x4 matrix, or a dict with t and R or q."""
    if isinstance(p, dict):
        unknown = set(p) - {"R", "q", "t"}
        if unknown:
            raise ValueError(f"{name}: unknown keys {sorted(unknown)} (expected R or q, and t)")
        if ("R" in p) == ("q" in p):
            raise ValueError(f"{name}: give exactly one of R (3x3) and q (w, x, y, z)")
        if "q" in p:
            q = np.asarray(p["q"], dtype=float)
            if q.shape != (4,) or not np.isfinite(q).all() or not np.linalg.norm(q) > 0:
                raise ValueError(f"{name}: q must be 4 finite numbers, not all zero")
            R = _quat_to_rotation(q)
        else:
            R = p["R"]
        t = p.get("t", np.zeros(3))
    elif isinstance(p, (tuple, list)) and len(p) == 2:
        R, t = p
    else:
        M = np.asarray(p)
        if M.shape not in ((3, 4), (4, 4)):
            raise ValueError(f"{name}: expected (R, t), a 3x4 or 4x4 matrix, or a dict, got {p!r}")
        R, t = M[:3, :3], M[:3, 3]
    try:
        R = np.asarray(R, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: R and t must be real numbers") from None
    if R.shape != (3, 3) or t.shape != (3,):
        raise ValueError(f"{name}: expected R (3, 3) and t (3,), got {R.shape} and {t.shape}")
    if not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise ValueError(f"{name}: contains NaN or infinite values")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or not np.linalg.det(R) > 0:
        raise ValueError(f"{name}: R is not a rotation matrix")
    return np.ascontiguousarray(R), np.ascontiguousarray(t)


def solve_generalized_pnp(
    points3d: ArrayLike,
    bearings: ArrayLike,
    origins: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    options: SolveOptions | None = None,
    method: str = "auto",
    n_slices: int = 100,
    num_threads: int | None = None,
    fast_certificate: bool = True,
    gravity: GravityPrior | None = None,
) -> PnPResult:
    """Globally optimal, certified rig pose from n >= 3 rays (generalized / non-central PnP).

    Ray i leaves ``origins[i]`` (n, 3) (the centre of the camera that saw point i, rig frame)
    along ``bearings[i]`` (n, 3) (rig frame, any non-zero length) toward ``points3d[i]`` (n, 3).
    Returns a :class:`sospnp.PnPResult` whose pose is rig-from-world, ``x_rig = R @ X + t``, with
    ``cost`` (Eq. 1 with origins), ``lower_bound`` (rigorous), ``gap``, ``certified``,
    ``status``, ``solutions``, as :func:`sospnp.solve_pnp` (``options`` or the keyword options
    too). When every origin is the same point the result is solve_pnp's, its translation
    shifted by that point. Degenerate rays (all parallel, all points on one line) give
    ``status == "degenerate"``.

    ``gravity``: a :class:`sospnp.GravityPrior` with its ``camera`` vector in the rig frame (the
    module docstring): the cost gains ``weight * |R @ world - camera|^2``, certified with it;
    two rays then suffice and points on one line are solved unless the line is parallel to
    ``world`` (as for :func:`sospnp.solve_pnp`).

    Raises ValueError or TypeError naming the offending argument on invalid input."""
    opts = native_options(options, method, n_slices, num_threads, fast_certificate)
    g = native_gravity(gravity)
    X = rules.check_points3d(points3d, minimum=3 if g is None else 2)
    n = X.shape[0]
    U = rules.check_observations(bearings, "bearings", 3, n)
    C = rules.check_observations(origins, "origins", 3, n)
    return _core.solve_generalized(X, U, C, rules.check_weights(weights, n), opts, g)


def solve_generalized_pnp_batch(
    points3d: ArrayLike,
    bearings: ArrayLike,
    origins: ArrayLike,
    offsets: ArrayLike,
    *,
    options: SolveOptions | None = None,
    method: str = "auto",
    num_threads: int | None = None,
) -> BatchResult:
    """Many rig problems in one call (native threads): problem i owns rows
    ``offsets[i]:offsets[i+1]`` of ``points3d``, ``bearings``, ``origins`` (each (N, 3)).
    ``method`` or ``options`` as :func:`sospnp.solve_pnp_batch`. Returns a
    :class:`sospnp.BatchResult` (poses rig-from-world); a bad problem gets its own status
    (``invalid_input``, ``degenerate``) and never stops the batch."""
    opts = native_options(options, method)
    if options is not None and num_threads is None:
        num_threads = options.num_threads
    threads = rules.check_num_threads(num_threads)
    X = rules.as_rows(points3d, "points3d", 3)
    U = rules.check_observations(bearings, "bearings", 3, X.shape[0])
    C = rules.check_observations(origins, "origins", 3, X.shape[0])
    o = rules.check_offsets(offsets, X.shape[0])
    d = _core.solve_generalized_batch(X, U, C, o, opts, threads)
    d["certified"] = d["certified"].astype(bool)
    return BatchResult(**d)


def gp3p(
    points3d: ArrayLike, bearings: ArrayLike, origins: ArrayLike
) -> list[tuple[np.ndarray, np.ndarray]]:
    """All rig poses (R, t), ``x_rig = R @ X + t``, with the three points on the three rays
    (``origins[i] + s_i bearings[i]``, s_i > 0): sospnp's minimal generalized solver."""
    X = rules.as_rows(points3d, "points3d", 3)
    U = rules.as_rows(bearings, "bearings", 3)
    C = rules.as_rows(origins, "origins", 3)
    for name, a in (("points3d", X), ("bearings", U), ("origins", C)):
        if a.shape != (3, 3):
            raise ValueError(f"{name}: expected shape (3, 3) (three rows), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"{name}: contains NaN or infinite values")
    return [(np.asarray(R), np.asarray(t)) for R, t in _core.gp3p(X, U, C)]


class Rig:
    """A camera rig: ``Rig(cameras, cam_from_rig=None)``.

    ``cameras``: a list of :class:`sospnp.Camera` (or their dicts), all pixel cameras or all
    ``"bearing"``; ``cam_from_rig``: one pose per camera, each (R, t), a 3x4/4x4 matrix or a dict
    with t and R or q (default: all identity). See the module docstring for the conventions.

    >>> rig = Rig([Camera("pinhole", fx=800, fy=800, cx=320, cy=240)] * 2,
    ...           [(np.eye(3), [0, 0, 0]), (np.eye(3), [-0.5, 0, 0])])
    >>> res = rig.solve(points3d, pixels, camera_index)       # certified rig_from_world
    """

    def __init__(self, cameras: Any, cam_from_rig: Any = None) -> None:
        if isinstance(cameras, (Camera, dict)) or not hasattr(cameras, "__len__"):
            raise TypeError("cameras: expected a list of sospnp.Camera")
        cams = [as_camera(c) for c in cameras]
        if not cams:
            raise ValueError("cameras: a rig needs at least one camera")
        if cam_from_rig is None:
            cam_from_rig = [(np.eye(3), np.zeros(3))] * len(cams)
        if len(cam_from_rig) != len(cams):
            raise ValueError(
                f"cam_from_rig: expected {len(cams)} poses (one per camera), "
                f"got {len(cam_from_rig)}"
            )
        poses = [_pose(p, f"cam_from_rig[{k}]") for k, p in enumerate(cam_from_rig)]
        if len({c.is_bearing for c in cams}) > 1:
            raise ValueError("cameras: 'bearing' cameras and pixel cameras cannot share a rig")
        self.cameras = cams
        self.cam_from_rig = poses
        self._native = _core.RigNative(
            [c._native for c in cams],
            np.ascontiguousarray([R for R, _ in poses]),
            np.ascontiguousarray([t for _, t in poses]),
        )

    def __len__(self) -> int:
        return len(self.cameras)

    @property
    def observation_dim(self) -> int:
        return self.cameras[0].observation_dim

    @property
    def centres(self) -> np.ndarray:
        """(k, 3) camera centres in the rig frame, ``-R_k.T @ t_k``."""
        return np.array([-R.T @ t for R, t in self.cam_from_rig])

    # -- file format ------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: Any) -> Rig:
        """From the JSON rig description of the module docstring."""
        if not isinstance(d, dict) or not isinstance(d.get("cameras"), list):
            raise ValueError(
                "rig: expected {'cameras': [ {camera keywords, 'cam_from_rig': "
                "{'R' or 'q', 't'}}, ... ]}"
            )
        cams, poses = [], []
        for k, c in enumerate(d["cameras"]):
            if not isinstance(c, dict):
                raise ValueError(f"rig: cameras[{k}] must be an object")
            c = dict(c)
            poses.append(c.pop("cam_from_rig", (np.eye(3), np.zeros(3))))
            try:
                cams.append(Camera(**c))
            except TypeError as exc:
                raise ValueError(f"rig: cameras[{k}]: {exc}") from None
        return cls(cams, poses)

    def to_dict(self) -> dict:
        out = []
        for cam, (R, t) in zip(self.cameras, self.cam_from_rig):
            c = cam.to_dict()
            c["cam_from_rig"] = {"R": R.tolist(), "t": t.tolist()}
            out.append(c)
        return {"cameras": out}

    def gravity_prior(
        self, world: ArrayLike, measured: ArrayLike, weight: float, camera_index: int = 0
    ) -> GravityPrior:
        """The :class:`sospnp.GravityPrior` of a vertical ``measured`` (3,) in camera
        ``camera_index``'s frame (e.g. its IMU's reading), for the rig's solves: ``camera`` is
        ``R_k.T @ measured``, the same direction in the rig frame (``x_cam = R_k @ x_rig +
        t_k``); ``world`` and ``weight`` as given."""
        if not isinstance(camera_index, (int, np.integer)) or isinstance(camera_index, bool):
            raise TypeError(f"camera_index: expected an int, got {type(camera_index).__name__}")
        if not 0 <= camera_index < len(self):
            raise ValueError(f"camera_index: must be in 0..{len(self) - 1}, got {camera_index}")
        g = rules.check_gravity(GravityPrior(world, measured, weight))
        R_k = self.cam_from_rig[camera_index][0]
        return GravityPrior(np.array(g[:3]), R_k.T @ np.array(g[3:6]), g[6])

    # -- mapping ----------------------------------------------------------------------------
    def _obs(
        self, points2d: ArrayLike, camera_index: ArrayLike, n: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        d = self.observation_dim
        if n is None:
            x = rules.as_rows(points2d, "points2d", d)
            n = x.shape[0]
        x = rules.check_observations(points2d, "points2d", d, n, finite=True)
        return x, rules.check_camera_index(camera_index, n, len(self))

    def rays(self, points2d: ArrayLike, camera_index: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Observations (n, 2) pixels (or (n, 3) bearings) of cameras ``camera_index`` (n,) ->
        ``(origins, bearings)``, each (n, 3), in the rig frame (unit bearings; NaN where a
        pixel cannot be undistorted)."""
        x, k = self._obs(points2d, camera_index)
        C, U = self._native.rays(x, k)
        return np.asarray(C), np.asarray(U)

    def project(
        self, points3d: ArrayLike, camera_index: ArrayLike, R: ArrayLike, t: ArrayLike
    ) -> np.ndarray:
        """Pixels of world points in cameras ``camera_index`` at rig pose x_rig = R X + t."""
        X = rules.as_rows(points3d, "points3d", 3)
        k = rules.check_camera_index(camera_index, X.shape[0], len(self))
        xr = X @ np.asarray(R, float).T + np.asarray(t, float).reshape(3)
        out = np.empty((X.shape[0], self.observation_dim))
        for j, (cam, (Rc, tc)) in enumerate(zip(self.cameras, self.cam_from_rig)):
            m = k == j
            if m.any():
                out[m] = cam.project(xr[m] @ Rc.T + tc)
        return out

    # -- solvers ----------------------------------------------------------------------------
    def solve(
        self,
        points3d: ArrayLike,
        points2d: ArrayLike,
        camera_index: ArrayLike,
        *,
        options: SolveOptions | None = None,
        method: str = "auto",
        n_slices: int = 100,
        num_threads: int | None = None,
        fast_certificate: bool = True,
        refine: str | None = None,
        loss: str = "none",
        loss_scale: float = 1.0,
        gravity: GravityPrior | None = None,
    ) -> Union[PnPResult, RefinedRigResult]:
        """Certified rig pose (rig-from-world) from pixels: the rays of :meth:`rays` through
        :func:`solve_generalized_pnp` (in C++, ``solve_rig_pnp``), with ``options`` or the
        keyword options of :func:`sospnp.solve_pnp`. ``refine="lm"`` then refines on
        reprojection error (:meth:`refine`) and returns a :class:`RefinedRigResult` with the
        certificate; ``loss`` and ``loss_scale`` only with it. ``gravity``: a prior in the rig
        frame, as for :func:`solve_generalized_pnp` (not with ``refine="lm"``)."""
        opts = native_options(options, method, n_slices, num_threads, fast_certificate)
        loss_scale = rules.check_refine_loss(refine, loss, loss_scale)
        g = native_gravity(gravity, refine)
        X = rules.check_points3d(points3d, finite=True, minimum=3 if g is None else 2)
        x, k = self._obs(points2d, camera_index, X.shape[0])
        res = _core.solve_rig(X, x, k, self._native, opts, g)
        if refine != "lm":
            return res
        ref = self.refine(X, x, k, res.R, res.t, loss=loss, loss_scale=loss_scale)
        return RefinedRigResult(res, ref, X, x, k, self)

    def solve_pnpl(
        self, points3d: ArrayLike, points2d: ArrayLike, camera_index: ArrayLike,
        lines3d: ArrayLike, lines2d: ArrayLike, line_camera_index: ArrayLike, *,
        weights: ArrayLike | None = None, line_weights: ArrayLike | None = None,
        options: SolveOptions | None = None, method: str = "auto", n_slices: int = 100,
        num_threads: int | None = None, fast_certificate: bool = True,
        gravity: GravityPrior | None = None,
    ) -> PnPResult:  # fmt: skip
        """Certified rig pose (rig-from-world) from points and lines (docs/lines.md, "Rigs"):
        ``points3d`` (n, 3) seen at ``points2d`` (n, 2) pixels by cameras ``camera_index`` (n,),
        ``lines3d`` (m, 2, 3) seen as segments ``lines2d`` (m, 2, 2) (end pixels) by cameras
        ``line_camera_index`` (m,) (n or m may be 0), each pixel through its camera's model.
        The rays and the rig-frame plane normals, camera centres and axes go to
        :func:`sospnp.solve_generalized_pnpl`; ``weights``, ``line_weights`` and the options as
        :func:`sospnp.solve_pnpl`. A rig of one camera at the identity gives solve_pnpl's
        result. ``gravity``: a prior in the rig frame, as for :func:`solve_generalized_pnp` (two
        blocks, points or lines, then suffice)."""
        from .pnpl_rig import solve_rig_pnpl

        opts = native_options(options, method, n_slices, num_threads, fast_certificate)
        return solve_rig_pnpl(
            self, points3d, points2d, camera_index, lines3d, lines2d, line_camera_index, opts,
            weights, line_weights, gravity,
        )  # fmt: skip

    def ransac(
        self, points3d: ArrayLike, points2d: ArrayLike, camera_index: ArrayLike, **kwargs: Any
    ) -> GeneralizedRansacResult:
        """:func:`estimate_generalized_pose_ransac` on this rig."""
        return estimate_generalized_pose_ransac(points3d, points2d, camera_index, self, **kwargs)

    def refine(
        self, points3d: ArrayLike, points2d: ArrayLike, camera_index: ArrayLike,
        R: ArrayLike, t: ArrayLike,
        *, loss: str = "none", loss_scale: float = 1.0, max_iterations: int = 100,
    ) -> RefineResultNative:  # fmt: skip
        """:func:`refine_generalized_pose` on this rig."""
        return refine_generalized_pose(
            points3d,
            points2d,
            camera_index,
            self,
            R,
            t,
            loss=loss,
            loss_scale=loss_scale,
            max_iterations=max_iterations,
        )

    def covariance(
        self, points3d: ArrayLike, points2d: ArrayLike, camera_index: ArrayLike,
        R: ArrayLike, t: ArrayLike, sigma_px: float,
    ) -> np.ndarray:  # fmt: skip
        """:func:`generalized_pose_covariance` on this rig."""
        return generalized_pose_covariance(points3d, points2d, camera_index, self, R, t, sigma_px)

    def reprojection_rms(
        self, points3d: ArrayLike, points2d: ArrayLike, camera_index: ArrayLike,
        R: ArrayLike, t: ArrayLike,
    ) -> float:  # fmt: skip
        X = _points(points3d)
        x, k = self._obs(points2d, camera_index, X.shape[0])
        return float(_core.generalized_reprojection_rms(X, x, k, self._native, *_rt(R, t)))

    def __repr__(self) -> str:
        return f"Rig({len(self)} cameras: {', '.join(c.model for c in self.cameras)})"


def _rt(R: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    R = np.ascontiguousarray(R, dtype=np.float64)
    t = np.ascontiguousarray(np.asarray(t, dtype=np.float64).reshape(-1))
    if R.shape != (3, 3) or t.shape != (3,):
        raise ValueError(f"R, t: expected shapes (3, 3) and (3,), got {R.shape} and {t.shape}")
    if not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise ValueError("R, t: contain NaN or infinite values")
    return R, t


def _as_rig(rig: Any) -> Rig:
    if isinstance(rig, Rig):
        return rig
    if isinstance(rig, dict):
        return Rig.from_dict(rig)
    raise TypeError(f"rig: expected a sospnp.Rig, got {type(rig).__name__}")


def refine_generalized_pose(
    points3d: ArrayLike, points2d: ArrayLike, camera_index: ArrayLike,
    rig: Rig | dict, R: ArrayLike, t: ArrayLike,
    *, loss: str = "none", loss_scale: float = 1.0, max_iterations: int = 100,
    weights: ArrayLike | None = None,
) -> RefineResultNative:  # fmt: skip
    """Levenberg-Marquardt on the rig's reprojection error (pixels in each observation's
    camera; tangent-plane angle for bearing cameras) from the rig pose (R, t); ``loss``:
    none/huber/cauchy with ``loss_scale``, ``weights`` and the skipping of observations outside
    their camera's valid domain as :func:`sospnp.refine_pose` (docs/refinement.md).
    Perturbation ``R = expm([w]x) R0`` (w in the rig frame), ``t = t0 + dt``. Returns R, t, q,
    rms, initial_rms, iterations, converged, status, refined, n_used, n_skipped, cost."""
    rig = _as_rig(rig)
    loss_scale = rules.check_loss(loss, loss_scale)
    iters = rules.check_max_iterations(max_iterations)
    X = _points(points3d)
    x, k = rig._obs(points2d, camera_index, X.shape[0])
    w = rules.check_weights(weights, X.shape[0], finite=True)
    R0, t0 = _rt(R, t)
    return _core.refine_generalized_lm_weighted(
        X, x, k, rig._native, R0, t0, loss, loss_scale, iters, w
    )


def generalized_pose_covariance(
    points3d: ArrayLike, points2d: ArrayLike, camera_index: ArrayLike,
    rig: Rig | dict, R: ArrayLike, t: ArrayLike, sigma_px: float,
    *, weights: ArrayLike | None = None,
) -> np.ndarray:  # fmt: skip
    """6x6 covariance of (w, dt) at the rig pose (perturbation as in
    :func:`refine_generalized_pose`), ``sigma_px^2 (J^T W J)^-1`` over the observations in
    their camera's valid domain, for noise ``sigma_px / sqrt(w_i)``."""
    rig = _as_rig(rig)
    X = _points(points3d)
    x, k = rig._obs(points2d, camera_index, X.shape[0])
    sigma = rules.check_sigma(sigma_px)
    w = rules.check_weights(weights, X.shape[0], finite=True)
    R0, t0 = _rt(R, t)
    return np.asarray(
        _core.generalized_pose_covariance_weighted(X, x, k, rig._native, R0, t0, sigma, w)
    )


class RefinedRigResult(RefinedResult):
    """A rig :class:`sospnp.PnPResult` refined by LM on reprojection error: the fields of
    :class:`sospnp.RefinedResult` (the pose rig-from-world); the certificate fields are those of
    the object-space optimum (also as ``certificate``)."""

    def __init__(
        self,
        certificate: PnPResult,
        refined: RefineResultNative,
        points3d: np.ndarray,
        points2d: np.ndarray,
        camera_index: np.ndarray,
        rig: Rig,
    ) -> None:
        super().__init__(certificate, refined, points3d, points2d, None)
        self._data = (points3d, points2d, camera_index, rig)

    def covariance(self, sigma_px: float) -> np.ndarray:
        X, x, k, rig = self._data
        return generalized_pose_covariance(X, x, k, rig, self.R, self.t, sigma_px)


class GeneralizedRansacResult(RansacResult):
    """Result of :func:`estimate_generalized_pose_ransac`: the fields of
    :class:`sospnp.RansacResult`, the pose rig-from-world; ``certificate`` is the
    :func:`solve_generalized_pnp` result on the final inliers."""

    def __init__(
        self,
        native: RansacResultNative,
        points3d: np.ndarray,
        points2d: np.ndarray,
        camera_index: np.ndarray,
        rig: Rig,
    ) -> None:
        super().__init__(native, points3d, points2d, None)
        self._data = (points3d, points2d, camera_index, rig)

    def covariance(self, sigma_px: float) -> np.ndarray:
        X, x, k, rig = self._data
        m = self.inliers
        return generalized_pose_covariance(X[m], x[m], k[m], rig, self.R, self.t, sigma_px)


def estimate_generalized_pose_ransac(
    points3d: ArrayLike,
    points2d: ArrayLike,
    camera_index: ArrayLike,
    rig: Rig | dict,
    *,
    threshold_px: float = 4.0,
    threshold_rad: float | None = None,
    confidence: float = 0.9999,
    max_iterations: int = 10000,
    min_iterations: int = 0,
    seed: int = 0,
    method: str = "auto",
    options: SolveOptions | None = None,
    refine: str | None = None,
    loss: str = "none",
    loss_scale: float = 1.0,
    min_inliers: int | None = None,
) -> GeneralizedRansacResult:
    """Robust rig pose from correspondences with outliers (LO-RANSAC over rays).

    Hypotheses: sospnp's gP3P (:func:`gp3p`) on seeded random minimal samples; score: MSAC on
    the reprojection error of each observation in its own camera (pixels; for bearing cameras
    the angle ``threshold_rad``, default ``threshold_px / 1000``); a point behind its camera is
    never an inlier; every new best hypothesis is re-solved by the certified
    :func:`solve_generalized_pnp` on its inliers (``method`` or ``options``); adaptive stopping
    at ``confidence``; the final pose is the certified solve on all inliers, ``refine="lm"``
    then refines it (``loss``, ``loss_scale``: only with it). Poses are rig-from-world.
    Arguments, ``min_inliers`` and ``success``/``reason`` as :func:`sospnp.estimate_pose_ransac`
    (docs/ransac.md)."""
    rig = _as_rig(rig)
    opts = native_options(options, method)
    args = rules.check_ransac_arguments(
        rig.observation_dim == 3,
        opts,
        (threshold_px, threshold_rad, confidence, max_iterations, min_iterations, seed),
        (refine, loss, loss_scale, min_inliers),
    )
    X = _points(points3d)
    x, k = rig._obs(points2d, camera_index, X.shape[0])
    native = _core.generalized_ransac(X, x, k, rig._native, *args)
    return GeneralizedRansacResult(native, X, x, k, rig)
