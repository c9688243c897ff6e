"""COLMAP interop: cameras, poses (``pycolmap.Rigid3d``, cam_from_world) and the 2D-3D
observations of a registered image as :func:`sospnp.solve_pnp` inputs.

sospnp's pose ``x_cam = R X + t`` is COLMAP's ``cam_from_world``. COLMAP's pixel coordinates
(the centre of the top-left pixel at (0.5, 0.5)) go with COLMAP's principal point, so pixels and
camera of one model are used together unchanged.

Two readers of a model's observations for one image:

* :func:`image_correspondences` from a ``pycolmap.Reconstruction`` (or a model folder, read by
  pycolmap, which is then needed: ``pip install pycolmap``);
* :func:`read_text_correspondences` from a model in COLMAP's text format (``cameras.txt``,
  ``images.txt``, ``points3D.txt``), in plain Python, without pycolmap.

pycolmap's absolute-pose API with its arguments and return values (docs/colmap.md):
:func:`estimate_absolute_pose`, :func:`refine_absolute_pose` and
:func:`estimate_and_refine_absolute_pose` (what hloc's localizer calls).

Both return a :class:`Correspondences`: ``points3d`` (n, 3), ``points2d`` (n, 2), ``camera`` (a
:class:`sospnp.Camera`), ``point3D_ids`` (n,), ``point2D_idxs`` (n,) and the model's own pose
``R``, ``t`` of the image (its cam_from_world), so that
``solve_pnp(c.points3d, c.points2d, camera=c.camera)`` re-estimates it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from .camera import Camera

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "to_rigid3d",
    "from_rigid3d",
    "camera_from_pycolmap",
    "image_correspondences",
    "read_text_correspondences",
    "Correspondences",
    "estimate_absolute_pose",
    "refine_absolute_pose",
    "estimate_and_refine_absolute_pose",
]


def _pycolmap():
    try:
        import pycolmap
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "sospnp.colmap: this function needs pycolmap (pip install pycolmap)"
        ) from e
    return pycolmap


@dataclass
class Correspondences:
    points3d: np.ndarray
    points2d: np.ndarray
    camera: Camera
    point3D_ids: np.ndarray
    point2D_idxs: np.ndarray
    R: np.ndarray
    t: np.ndarray


def to_rigid3d(
    result: Any = None, *, R: ArrayLike | None = None, t: ArrayLike | None = None
) -> Any:
    """A sospnp result (anything with ``R`` and ``t``) or ``R``, ``t`` -> ``pycolmap.Rigid3d``
    (cam_from_world)."""
    pycolmap = _pycolmap()
    if result is not None:
        if R is not None or t is not None:
            raise ValueError("result: give a result or R and t, not both")
        R, t = result.R, result.t
    if R is None or t is None:
        raise ValueError("R: give a result, or R and t")
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64).reshape(3, 1)
    if R.shape != (3, 3):
        raise ValueError(f"R: expected a 3x3 rotation, got shape {R.shape}")
    return pycolmap.Rigid3d(np.hstack([R, t]))


def from_rigid3d(rigid: Any) -> tuple[np.ndarray, np.ndarray]:
    """``pycolmap.Rigid3d`` (cam_from_world) -> (R (3, 3), t (3,))."""
    M = np.asarray(rigid.matrix(), dtype=np.float64)
    return M[:, :3].copy(), M[:, 3].copy()


def camera_from_pycolmap(camera: Any) -> Camera:
    """``pycolmap.Camera`` -> :class:`sospnp.Camera` (same as ``Camera.from_pycolmap``)."""
    return Camera.from_pycolmap(camera)


def _image_of(rec, image):
    if isinstance(image, str):
        try:
            im = rec.find_image_with_name(image)
        except (KeyError, ValueError, IndexError, RuntimeError):
            im = None
        if im is None:
            raise ValueError(f"image: no image named {image!r} in the reconstruction")
        return im
    if isinstance(image, bool) or not isinstance(image, (int, np.integer)):
        raise TypeError(f"image: expected an image id or name, got {type(image).__name__}")
    if not rec.exists_image(int(image)):
        raise ValueError(f"image: no image with id {int(image)} in the reconstruction")
    return rec.image(int(image))


def image_correspondences(reconstruction: Any, image: int | str) -> Correspondences:
    """The 2D-3D observations of one registered image (``image``: its id or name) of a
    ``pycolmap.Reconstruction`` (or the path of a model folder, read by pycolmap)."""
    pycolmap = _pycolmap()
    rec = reconstruction
    if isinstance(rec, (str, os.PathLike)):
        rec = pycolmap.Reconstruction(str(rec))
    im = _image_of(rec, image)
    if not im.has_pose:
        raise ValueError(f"image: {im.name!r} is not registered (no pose)")
    ids, idxs, X, x = [], [], [], []
    for k, p in enumerate(im.points2D):
        if p.has_point3D():
            ids.append(p.point3D_id)
            idxs.append(k)
            X.append(rec.point3D(p.point3D_id).xyz)
            x.append(p.xy)
    R, t = from_rigid3d(im.cam_from_world())
    cam = Camera.from_pycolmap(rec.camera(im.camera_id))
    return Correspondences(
        np.asarray(X, dtype=np.float64).reshape(-1, 3),
        np.asarray(x, dtype=np.float64).reshape(-1, 2),
        cam,
        np.asarray(ids, dtype=np.int64),
        np.asarray(idxs, dtype=np.int64),
        R,
        t,
    )


def _quat_to_R(qw, qx, qy, qz):
    q = np.array([qw, qx, qy, qz], dtype=np.float64)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _lines(path):
    with open(path) as f:
        for line in f:
            s = line.strip()
            if s and not s.startswith("#"):
                yield s


def read_text_correspondences(model_dir: str | os.PathLike, image: int | str) -> Correspondences:
    """The 2D-3D observations of one image (id or name) of a COLMAP text model (the folder with
    cameras.txt, images.txt, points3D.txt), without pycolmap."""
    model_dir = os.fspath(model_dir)
    cams = {}
    for s in _lines(os.path.join(model_dir, "cameras.txt")):
        f = s.split()
        cams[int(f[0])] = (f[1], int(f[2]), int(f[3]), [float(v) for v in f[4:]])
    found = None
    with open(os.path.join(model_dir, "images.txt")) as fh:
        rows = [r.strip() for r in fh if not r.lstrip().startswith("#")]
    # images.txt: two lines per image (the second, the points, may be empty)
    for i in range(0, len(rows) - 1, 2):
        f = rows[i].split()
        if not f:
            continue
        iid, name = int(f[0]), f[9]
        if (isinstance(image, str) and name == image) or (
            not isinstance(image, str) and iid == int(image)
        ):
            found = (f, rows[i + 1].split())
            break
    if found is None:
        raise ValueError(f"image: {image!r} not in {model_dir}/images.txt")
    (f, pts) = found
    R = _quat_to_R(*map(float, f[1:5]))
    t = np.array([float(v) for v in f[5:8]])
    cam_id = int(f[8])
    if cam_id not in cams:
        raise ValueError(f"image: camera {cam_id} not in cameras.txt")
    xy = np.array(pts, dtype=np.float64).reshape(-1, 3) if pts else np.zeros((0, 3))
    pid = xy[:, 2].astype(np.int64)
    keep = np.flatnonzero(pid >= 0)
    xyz = {}
    want = set(pid[keep].tolist())
    for s in _lines(os.path.join(model_dir, "points3D.txt")):
        g = s.split(maxsplit=4)
        k = int(g[0])
        if k in want:
            xyz[k] = (float(g[1]), float(g[2]), float(g[3]))
    missing = want - set(xyz)
    if missing:
        raise ValueError(f"image: points3D.txt lacks points {sorted(missing)[:5]}")
    X = np.array([xyz[k] for k in pid[keep]], dtype=np.float64).reshape(-1, 3)
    m, w, h, params = cams[cam_id]
    return Correspondences(
        X,
        xy[keep, :2].copy(),
        Camera.from_colmap(m, w, h, params),
        pid[keep],
        keep.astype(np.int64),
        R,
        t,
    )


# -- pycolmap's absolute-pose API (what hloc calls) ---------------------------------------------

_EST_DEFAULTS = {
    "max_error": 12.0,
    "confidence": 0.99999,
    "min_num_trials": 100,
    "max_num_trials": 10000,
    "random_seed": -1,
}
_REF_DEFAULTS = {"max_num_iterations": 100, "loss_function_scale": 1.0}


def _options(opts, name: str, defaults: dict, nested: Optional[str] = None) -> dict:
    """pycolmap options (an options object, a dict as its ``todict()``, or None) -> a dict."""
    if opts is None:
        return dict(defaults)
    d = opts.todict() if hasattr(opts, "todict") else opts
    if not isinstance(d, dict):
        raise TypeError(f"{name}: expected pycolmap options or a dict, got {type(opts).__name__}")
    flat = dict(d)
    if nested is not None and isinstance(flat.get(nested), dict):
        flat.update(flat.pop(nested))
    for flag in (
        "estimate_focal_length",
        "refine_focal_length",
        "refine_extra_params",
        "use_position_prior",
    ):
        if flat.get(flag):
            raise ValueError(
                f"{name}: {flag}=True is not supported by sospnp (the camera is "
                "fixed; use pycolmap for self-calibration)"
            )
    out = dict(defaults)
    out.update({k: v for k, v in flat.items() if k in defaults})
    return out


def _camera_of(camera) -> Camera:
    if isinstance(camera, Camera):
        return camera
    return Camera.from_pycolmap(camera)


def _inputs(points2D, points3D, camera):
    from ._validation import as_rows

    x = as_rows(points2D, "points2D", 2)
    X = as_rows(points3D, "points3D", 3)
    if len(x) != len(X):
        raise ValueError(f"points2D: expected {len(X)} rows (one per 3D point), got {len(x)}")
    return x, X, _camera_of(camera)


def _covariance(X, x, cam, R, t) -> np.ndarray:
    """COLMAP's 6x6 covariance of cam_from_world (rotation tangent, translation), unit pixel
    noise: sospnp's pose covariance in the rotation half-angle tangent of Ceres' quaternion
    manifold (q' = [cos|d|, sin|d| d/|d|] q: a rotation by 2|d|)."""
    from .robust import pose_covariance

    S = pose_covariance(X, x, cam, R, t, 1.0)
    D = np.array([0.5, 0.5, 0.5, 1.0, 1.0, 1.0])
    return S * np.outer(D, D)


def _three_point_pose(X, x, cam) -> Optional[dict]:
    """Exactly 3 correspondences: the certified solve's pose (the lowest of P3P's poses with
    every point in front), or None when there is none."""
    from . import solve_pnp

    res = solve_pnp(X, x, camera=cam)
    R, t = np.asarray(res.R), np.asarray(res.t)
    if not (np.isfinite(R).all() and np.isfinite(t).all()) or res.n_positive_depth < 3:
        return None
    return {
        "cam_from_world": to_rigid3d(R=R, t=t),
        "num_inliers": 3,
        "inlier_mask": np.ones(3, dtype=bool),
    }


def estimate_absolute_pose(
    points2D: ArrayLike, points3D: ArrayLike, camera: Any, estimation_options: Any = None
) -> Optional[dict]:
    """``pycolmap.estimate_absolute_pose``: LO-RANSAC without the final non-linear refinement.

    ``points2D`` (m, 2) pixels, ``points3D`` (m, 3), ``camera`` a ``pycolmap.Camera`` (or a
    :class:`sospnp.Camera`), ``estimation_options`` a ``pycolmap.AbsolutePoseEstimationOptions``
    or its dict (``ransac.max_error`` px, ``confidence``, ``min_num_trials``,
    ``max_num_trials``, ``random_seed``; -1: sospnp's fixed seed 0). Returns None when no pose
    is found, else ``{"cam_from_world": pycolmap.Rigid3d, "num_inliers": int,
    "inlier_mask": (m,) bool}``. The pose is sospnp's certified optimum on the inliers
    (:func:`sospnp.estimate_pose_ransac`), with its success rule (docs/ransac.md), except for
    exactly 3 points: as pycolmap, their pose (the certified solve's, with every point in front)
    with 3 inliers (every P3P pose fits its three points, so this says nothing of outliers)."""
    from .robust import estimate_pose_ransac

    o = _options(estimation_options, "estimation_options", _EST_DEFAULTS, nested="ransac")
    x, X, cam = _inputs(points2D, points3D, camera)
    if len(X) < 3:
        return None
    if len(X) == 3:  # as pycolmap: the pose of the 3 points, all inliers (nothing is tested)
        return _three_point_pose(X, x, cam)
    seed = int(o["random_seed"])
    res = estimate_pose_ransac(
        X,
        x,
        cam,
        threshold_px=float(o["max_error"]),
        confidence=min(float(o["confidence"]), 1.0),
        max_iterations=int(o["max_num_trials"]),
        min_iterations=min(int(o["min_num_trials"]), int(o["max_num_trials"])),
        seed=seed if seed >= 0 else 0,
    )
    if not res.success:
        return None
    return {
        "cam_from_world": to_rigid3d(res),
        "num_inliers": int(res.n_inliers),
        "inlier_mask": np.asarray(res.inliers, dtype=bool).copy(),
    }


def refine_absolute_pose(
    cam_from_world: Any,
    points2D: ArrayLike,
    points3D: ArrayLike,
    inlier_mask: ArrayLike,
    camera: Any,
    refinement_options: Any = None,
    return_covariance: bool = False,
) -> Optional[dict]:
    """``pycolmap.refine_absolute_pose``: Levenberg-Marquardt on the reprojection error of the
    inliers from ``cam_from_world`` (a ``pycolmap.Rigid3d``), with COLMAP's Cauchy loss of
    scale ``loss_function_scale`` px, at most ``max_num_iterations``. Returns
    ``{"cam_from_world": Rigid3d}`` (and ``"covariance"``: 6x6, COLMAP's (rotation tangent,
    translation) order, unit pixel noise, without the loss' down-weighting) or None."""
    from .robust import refine_pose

    o = _options(refinement_options, "refinement_options", _REF_DEFAULTS)
    x, X, cam = _inputs(points2D, points3D, camera)
    m = np.asarray(inlier_mask).reshape(-1)
    if m.shape[0] != len(X):
        raise ValueError(f"inlier_mask: expected {len(X)} values, got {m.shape[0]}")
    m = m.astype(bool)
    if m.sum() < 3:
        return None
    R0, t0 = from_rigid3d(cam_from_world)
    ref = refine_pose(
        X[m],
        x[m],
        cam,
        R0,
        t0,
        loss="cauchy",
        loss_scale=float(o["loss_function_scale"]),
        max_iterations=max(1, int(o["max_num_iterations"])),
    )
    R, t = np.asarray(ref.R), np.asarray(ref.t).reshape(3)
    if not (np.isfinite(R).all() and np.isfinite(t).all()):
        return None
    out = {"cam_from_world": to_rigid3d(R=R, t=t)}
    if return_covariance:
        out["covariance"] = _covariance(X[m], x[m], cam, R, t)
    return out


def estimate_and_refine_absolute_pose(
    points2D: ArrayLike,
    points3D: ArrayLike,
    camera: Any,
    estimation_options: Any = None,
    refinement_options: Any = None,
    return_covariance: bool = False,
) -> Optional[dict]:
    """``pycolmap.estimate_and_refine_absolute_pose`` (what hloc's localizer calls): LO-RANSAC
    (:func:`estimate_absolute_pose`) then the refinement of :func:`refine_absolute_pose` on its
    inliers. Returns None, or ``{"cam_from_world", "num_inliers", "inlier_mask"}`` (and
    ``"covariance"``) as pycolmap."""
    est = estimate_absolute_pose(points2D, points3D, camera, estimation_options)
    if est is None:
        return None
    ref = refine_absolute_pose(
        est["cam_from_world"],
        points2D,
        points3D,
        est["inlier_mask"],
        camera,
        refinement_options,
        return_covariance,
    )
    if ref is None:
        return None
    est.update(ref)
    return est
