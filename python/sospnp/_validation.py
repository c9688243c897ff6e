"""The one rule of each argument of sospnp's public entry points (solve_pnp, the batches, the
rig, the LO-RANSACs, refinement, covariance, cv, colmap): one function per rule, each naming the
argument in its ValueError or TypeError. The argument goes one way, entry point -> these rules
-> sospnp._core, which takes C-contiguous float64 arrays as they are (no call back here). The
values a solve reads anyway (NaN in points, the camera matrix K, the counts) are checked in
C++, with the messages of these rules (``InvalidInput`` arrives as ``ValueError``).
``_core.solve`` (solve_pnp) takes its arrays as they are when they already are what these rules
return and hands the call back (None) otherwise: the rules then run once, on that call only."""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING, Any

import numpy as np

from .gravity import GravityPrior

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .camera import Camera

METHODS = ("auto", "relaxation", "slices", "lasserre")
F64 = np.dtype(np.float64)
FORMULATIONS = ("image", "moment")


def _real_array(a: Any, name: str) -> np.ndarray:
    if not isinstance(a, np.ndarray):
        try:
            a = np.asarray(a)
        except Exception as exc:  # ragged lists and the like
            raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    return a


def as_rows(a: ArrayLike, name: str, cols: int) -> np.ndarray:
    """Any array-like of real numbers with shape (n, cols) -> C-contiguous float64; OpenCV's
    point layouts (n, 1, cols) and (1, n, cols) are the same rows."""
    a = _real_array(a, name)
    if a.ndim == 3 and a.shape[2] == cols and 1 in a.shape[:2]:
        a = a.reshape(-1, cols)
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (n, {cols}), got {a.shape}")
    if a.dtype is not F64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.float64)
    return a


def as_vector(a: ArrayLike, name: str, n: int) -> np.ndarray:
    """Array-like of n real numbers -> C-contiguous float64 (values are checked in C++)."""
    a = _real_array(a, name)
    if a.ndim != 1 or a.shape[0] != n:
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


def as_camera_matrix(K: ArrayLike, name: str = "K") -> np.ndarray:
    """A 3x3 real array -> C-contiguous float64. What makes it a camera matrix (finite,
    upper-triangular, positive focal lengths) is checked in C++ (``check_camera_matrix``)."""
    if type(K) is np.ndarray and K.dtype is F64 and K.shape == (3, 3) and K.flags.c_contiguous:
        return K
    K = _real_array(K, name)
    if K.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 camera matrix, got shape {K.shape}")
    if K.dtype is not F64 or not K.flags.c_contiguous:
        K = np.ascontiguousarray(K, dtype=np.float64)
    return K


def as_rotation(R: ArrayLike, name: str = "R") -> np.ndarray:
    """A 3x3 finite real array (a rotation matrix; orthogonality is the caller's) -> float64."""
    R = _real_array(R, name)
    if R.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 rotation matrix, got shape {R.shape}")
    R = np.ascontiguousarray(R, dtype=np.float64)
    if not np.isfinite(R).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return R


def as_translation(t: ArrayLike, name: str = "t") -> np.ndarray:
    """A translation given as (3,), (3, 1) or (1, 3) -> (3,) finite float64."""
    a = _real_array(t, name)
    if a.size != 3 or a.ndim > 2 or (a.ndim == 2 and 1 not in a.shape):
        raise ValueError(f"{name}: expected a translation of shape (3,), got {a.shape}")
    a = np.ascontiguousarray(a, dtype=np.float64).reshape(3)
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return a


def check_method(method: Any) -> str:
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    return method


def check_formulation(formulation: Any) -> str:
    if not isinstance(formulation, str) or formulation not in FORMULATIONS:
        raise ValueError(f"formulation: expected one of {FORMULATIONS}, got {formulation!r}")
    return formulation


def check_count(value: Any, name: str, minimum: int, allow_none: bool = False) -> int:
    """An integer >= minimum (bools and floats refused); None -> 0 where allowed."""
    if value is None and allow_none:
        return 0
    if type(value) is not int and (
        isinstance(value, (bool, np.bool_))  # int: the fast path
        or not isinstance(value, numbers.Integral)
    ):
        raise TypeError(f"{name}: expected an integer, got {value!r}")
    value = int(value)
    if value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if value > 2**31 - 1:
        raise ValueError(f"{name}: expected an integer < 2**31, got {value!r}")
    return value


def check_bool(value: Any, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}: expected a bool, got {type(value).__name__}")
    return bool(value)


def check_real(
    value: Any,
    name: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    lo: float | None = None,
    hi: float | None = None,
) -> float:
    """A finite real number (bools refused), optionally > 0, >= 0 or in the open interval
    (lo, hi)."""
    t = type(value)  # float and int: the fast path (the ABC checks cost ~0.3 us)
    if (
        t is not float
        and t is not int
        and (isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real))
    ):
        raise TypeError(f"{name}: expected a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    if positive and not v > 0:
        raise ValueError(f"{name}: must be positive, got {value!r}")
    if nonnegative and not v >= 0:
        raise ValueError(f"{name}: must be >= 0, got {value!r}")
    if lo is not None and hi is not None and not lo < v < hi:
        raise ValueError(f"{name}: must be in ({lo:g}, {hi:g}), got {value!r}")
    return v


# ---- the shared parameters of the entry points --------------------------------------------

LOSSES = ("none", "huber", "cauchy")
REFINES = (None, "none", "lm")


def rows(a: ArrayLike, name: str, cols: int) -> np.ndarray:
    """:func:`as_rows`, with a C-contiguous float64 (n, cols) array taken as it is inline."""
    if (
        type(a) is np.ndarray
        and a.dtype is F64
        and a.ndim == 2
        and a.shape[1] == cols
        and a.flags.c_contiguous
    ):
        return a
    return as_rows(a, name, cols)


def check_points3d(points3d: ArrayLike, *, finite: bool = False, minimum: int = 3) -> np.ndarray:
    """(n, 3) world points, n >= minimum (3; 2 with a gravity prior) (finite: also their values,
    else checked in C++)."""
    X = rows(points3d, "points3d", 3)
    if X.shape[0] < minimum:
        raise ValueError(f"points3d: need at least {minimum} points, got {X.shape[0]}")
    if finite and not np.isfinite(X).all():
        raise ValueError("points3d: contains NaN or infinite values")
    return X


def check_observations(
    obs: ArrayLike, name: str, dim: int, n: int, *, finite: bool = False
) -> np.ndarray:
    """(n, dim) pixels (dim 2) or bearings (dim 3), one row per 3D point."""
    x = rows(obs, name, dim)
    if x.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows (one per 3D point), got {x.shape[0]}")
    if finite and not np.isfinite(x).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return x


def check_weights(weights: ArrayLike | None, n: int, *, finite: bool = False) -> np.ndarray | None:
    """None, or (n,) weights (finite: also their values, finite and >= 0; else checked in C++,
    where the solver also refuses all zero)."""
    if weights is None:
        return None
    if (
        type(weights) is np.ndarray
        and weights.dtype is F64
        and weights.shape == (n,)
        and weights.flags.c_contiguous
    ):
        w = weights
    else:
        w = as_vector(weights, "weights", n)
    if finite and not (np.isfinite(w).all() and (w >= 0).all()):
        raise ValueError("weights: must be finite and >= 0")
    return w


_CAMERA_CLASS: Any = None


def _camera_class() -> Any:
    """sospnp.camera.Camera, imported once (camera.py imports this module: not at load time; an
    import statement per call costs about a microsecond)."""
    global _CAMERA_CLASS
    if _CAMERA_CLASS is None:
        from .camera import Camera

        _CAMERA_CLASS = Camera
    return _CAMERA_CLASS


def check_camera(camera: Any, name: str = "camera") -> Camera:
    """A sospnp.Camera, a dict of its parameters, or a 3x3 camera matrix K (the pinhole camera
    ``Camera.from_K(K)``, checked in C++) -> Camera; anything else: TypeError naming ``name``."""
    cls = _camera_class()
    if isinstance(camera, cls):
        return camera
    if isinstance(camera, dict):
        return cls(**camera)
    if isinstance(camera, np.ndarray):
        return cls.from_K(as_camera_matrix(camera, name))
    if isinstance(camera, (list, tuple)):
        try:
            K = np.asarray(camera, dtype=np.float64)
        except (TypeError, ValueError):
            K = None
        if K is not None and K.shape == (3, 3):
            return cls.from_K(K)
    raise TypeError(
        f"{name}: expected a sospnp.Camera, a dict of its parameters or a 3x3 camera "
        f"matrix K, got {type(camera).__name__} (a K with distortion: "
        "sospnp.Camera.from_K(K, dist))"
    )


def check_refine(refine: Any) -> str | None:
    if not (refine is None or (isinstance(refine, str) and refine in REFINES)):
        raise ValueError(f"refine: expected None, 'none' or 'lm', got {refine!r}")
    return refine


def check_loss(loss: Any, loss_scale: Any) -> float:
    """The robust loss of LM refinement and its scale (> 0)."""
    if not isinstance(loss, str) or loss not in LOSSES:
        raise ValueError(f"loss: expected one of {LOSSES}, got {loss!r}")
    return check_real(loss_scale, "loss_scale", positive=True)


def check_refine_loss(refine: Any, loss: Any, loss_scale: Any) -> float:
    """``refine`` and its ``loss``: loss= and loss_scale= apply only with refine='lm'."""
    if refine is None and loss == "none" and loss_scale == 1.0 and type(loss_scale) is float:
        return 1.0  # the default (the fast path of every plain solve)
    check_refine(refine)
    if refine != "lm" and (type(loss) is not str or loss != "none" or loss_scale != 1.0):
        raise ValueError("loss: loss= and loss_scale= apply only with refine='lm'")
    return check_loss(loss, loss_scale)


def check_threshold(threshold_px: Any, threshold_rad: Any, is_bearing: bool) -> float:
    """The RANSAC inlier threshold: pixels, or for bearing cameras the angle threshold_rad
    (default threshold_px / 1000); threshold_rad is refused for pixel cameras."""
    th = check_real(threshold_px, "threshold_px", positive=True)
    if is_bearing:
        return (
            th / 1000.0
            if threshold_rad is None
            else check_real(threshold_rad, "threshold_rad", positive=True)
        )
    if threshold_rad is not None:
        raise ValueError("threshold_rad: only for the 'bearing' camera (use threshold_px)")
    return th


def check_confidence(confidence: Any) -> float:
    return check_real(confidence, "confidence", lo=0.0, hi=1.0)


def check_max_iterations(max_iterations: Any) -> int:
    return check_count(max_iterations, "max_iterations", 1)


def check_min_iterations(min_iterations: Any) -> int:
    return check_count(min_iterations, "min_iterations", 0)


def check_seed(value: Any, name: str = "seed") -> int:
    """A random seed: an integer in [0, 2**64) (bools, floats and strings refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {value!r}")
    v = int(value)
    if not 0 <= v < 2**64:
        raise ValueError(f"{name}: expected an integer in [0, 2**64), got {value!r}")
    return v


def check_min_inliers(min_inliers: Any) -> int:
    """RANSAC's success rule: None (the default rule, 0 to C++) or an integer >= 3."""
    return check_count(min_inliers, "min_inliers", 3, allow_none=True)


def check_ransac_arguments(is_bearing: bool, opts: Any, search: tuple, final: tuple) -> tuple:
    """The LO-RANSAC options checked once for the central and the rig entry points alike.

    ``search``: (threshold_px, threshold_rad, confidence, max_iterations, min_iterations, seed),
    the sampling loop; ``final``: (refine, loss, loss_scale, min_inliers), the last step. ->
    the native ransac calls' arguments after the observations and the camera: (threshold,
    confidence, max_iterations, seed, opts, refine_lm, loss, loss_scale, min_iterations,
    min_inliers)."""
    threshold_px, threshold_rad, confidence, max_iterations, min_iterations, seed = search
    refine, loss, loss_scale, min_inliers = final
    loss_scale = check_refine_loss(refine, loss, loss_scale)
    # checked in this order (the first bad argument is the one reported), then laid out
    th = check_threshold(threshold_px, threshold_rad, is_bearing)
    confidence = check_confidence(confidence)
    iters, min_iters = check_max_iterations(max_iterations), check_min_iterations(min_iterations)
    seed, min_inl = check_seed(seed), check_min_inliers(min_inliers)
    return th, confidence, iters, seed, opts, refine == "lm", loss, loss_scale, min_iters, min_inl


def check_num_threads(num_threads: Any) -> int:
    """None (all cores) -> 0, or an integer >= 0."""
    return check_count(num_threads, "num_threads", 0, allow_none=True)


def check_sigma(sigma_px: Any) -> float:
    return check_real(sigma_px, "sigma_px", positive=True)


def check_offsets(
    offsets: ArrayLike, n_points: int, name: str = "offsets", what: str = "points"
) -> np.ndarray:
    """CSR offsets of a batch: m + 1 non-decreasing integers from 0 to the number of points
    (``line_offsets``: of lines)."""
    o = np.asarray(offsets)
    if o.dtype.kind not in "iu":
        raise TypeError(f"{name}: expected integers, got dtype {o.dtype}")
    if o.ndim != 1 or o.shape[0] < 1:
        raise ValueError(f"{name}: expected shape (m + 1,), got {o.shape}")
    o = np.ascontiguousarray(o, dtype=np.int64)
    if o[0] != 0:
        raise ValueError(f"{name}: must start at 0")
    if (np.diff(o) < 0).any():
        raise ValueError(f"{name}: must be non-decreasing")
    if o[-1] != n_points:
        raise ValueError(
            f"{name}: last entry must equal the number of {what} ({n_points}), got {o[-1]}"
        )
    return o


def check_camera_index(
    camera_index: ArrayLike, n: int, k: int, name: str = "camera_index"
) -> np.ndarray:
    """(n,) integers in 0..k-1 (the rig camera of each observation; ``line_camera_index``: of
    each line) -> int32."""
    a = np.asarray(camera_index)
    if a.dtype.kind not in "iu":
        raise TypeError(f"{name}: expected integers, got dtype {a.dtype}")
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    if n and (a.min() < 0 or a.max() >= k):
        raise ValueError(f"{name}: entries must be in 0..{k - 1}, got {a.min()}..{a.max()}")
    return np.ascontiguousarray(a, dtype=np.int32)


# ---- the gravity prior (solve_pnp, solve_pnpl, their rig forms) ------------------------------


def _gravity_vector(v: Any, field: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"gravity: {field} must be 3 real numbers, got {v!r}") from None
    if a.shape != (3,):
        raise ValueError(f"gravity: {field} must have shape (3,), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"gravity: {field} must be finite, got {a.tolist()}")
    if not a.any():
        raise ValueError(f"gravity: {field} must not be zero")
    b = a / np.abs(a).max()  # no overflow in the norm
    return b / np.linalg.norm(b)


def check_gravity(gravity: Any) -> tuple:
    """A sospnp.GravityPrior (the callers take None for no prior): world and camera 3 finite
    values, not all zero (normalised), weight finite >= 0 -> (world, camera, weight) as 7
    floats."""
    if not isinstance(gravity, GravityPrior):
        raise TypeError(
            f"gravity: expected a sospnp.GravityPrior or None, got {type(gravity).__name__}"
        )
    w = _gravity_vector(gravity.world, "world")
    c = _gravity_vector(gravity.camera, "camera")
    weight = check_real(gravity.weight, "gravity: weight", nonnegative=True)
    return (*w.tolist(), *c.tolist(), weight)


def check_gravity_call(gravity: Any, refine: Any = None) -> tuple | None:
    """``gravity`` of a solve: None (no prior) -> None; not with refine='lm' (its LM knows no
    prior); else check_gravity's 7 floats."""
    if gravity is None:
        return None
    if refine == "lm":
        raise ValueError("gravity: not with refine='lm' (its LM knows no prior)")
    return check_gravity(gravity)


def check_batch_K(K: ArrayLike | None, m: int) -> np.ndarray:
    """A batch's pinhole K with pixels: (3, 3) for every problem or (m, 3, 3), real numbers ->
    C-contiguous float64 (k, 3, 3) (the values are checked in C++, each K once)."""
    if K is None:
        raise ValueError("K: required with points2d")
    Ks = np.asarray(K)
    if Ks.dtype.kind not in "fiu":
        raise TypeError(f"K: expected real numbers, got dtype {Ks.dtype}")
    if Ks.shape == (3, 3):
        Ks = Ks[None]
    if Ks.ndim != 3 or Ks.shape[1:] != (3, 3) or Ks.shape[0] not in (1, m):
        raise ValueError(f"K: expected shape (3, 3) or ({m}, 3, 3), got {np.shape(K)}")
    return np.ascontiguousarray(Ks, dtype=np.float64)


# ---- points and lines (solve_pnpl) ---------------------------------------------------------


def check_pnpl_points3d(points3d: ArrayLike) -> np.ndarray:
    """(n, 3) world points, n >= 0 (lines may carry the pose; values checked in C++)."""
    return rows(points3d, "points3d", 3)


def check_lines3d(lines3d: ArrayLike | None) -> np.ndarray:
    """(m, 2, 3): two distinct 3D points of each line, m >= 0 (values checked in C++)."""
    if (
        type(lines3d) is np.ndarray
        and lines3d.dtype is F64
        and lines3d.ndim == 3
        and lines3d.shape[1:] == (2, 3)
        and lines3d.flags.c_contiguous
    ):
        return lines3d  # as it is (the fast path)
    if lines3d is None:
        raise ValueError(
            "lines3d: expected an (m, 2, 3) array of two points per 3D line (m may be 0)"
        )
    a = _real_array(lines3d, "lines3d")
    if a.ndim != 3 or a.shape[1:] != (2, 3):
        raise ValueError(f"lines3d: expected shape (m, 2, 3), got {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


def check_lines2d(lines2d: ArrayLike, dim: int, m: int) -> np.ndarray:
    """(m, 2, dim): the two end pixels (dim 2; bearings for the bearing camera, dim 3) of the
    image segment of each 3D line (any two distinct points of its image line)."""
    a = _real_array(lines2d, "lines2d")
    if a.ndim != 3 or a.shape[1:] != (2, dim):
        raise ValueError(f"lines2d: expected shape (m, 2, {dim}), got {a.shape}")
    if a.shape[0] != m:
        raise ValueError(f"lines2d: expected {m} segments (one per 3D line), got {a.shape[0]}")
    return np.ascontiguousarray(a, dtype=np.float64)


def check_line_normals(line_normals: ArrayLike, m: int) -> np.ndarray:
    """(m, 3): normals of the planes through the camera centre and each image line."""
    a = rows(line_normals, "line_normals", 3)
    if a.shape[0] != m:
        raise ValueError(f"line_normals: expected {m} rows (one per 3D line), got {a.shape[0]}")
    return a


def check_line_weights(line_weights: ArrayLike | None, m: int) -> np.ndarray | None:
    """None, or (m,) weights of the lines (values: finite and >= 0, checked in C++)."""
    if line_weights is None:
        return None
    return as_vector(line_weights, "line_weights", m)


def check_pnpl_observations(
    points2d: ArrayLike | None,
    lines2d: ArrayLike | None,
    K: ArrayLike | None,
    camera: Any,
    bearings: ArrayLike | None,
    line_normals: ArrayLike | None,
    n: int,
    m: int,
) -> tuple:
    """The observations of solve_pnpl, exactly one of: points2d and lines2d with K or camera,
    or bearings and line_normals -> (observations, line observations, CameraNative or None)."""
    if bearings is not None or line_normals is not None:
        if points2d is not None or lines2d is not None or K is not None or camera is not None:
            raise ValueError(
                "bearings: give bearings and line_normals alone, or points2d and "
                "lines2d with K or camera, not both"
            )
        if bearings is None or line_normals is None:
            name = "bearings" if bearings is None else "line_normals"
            raise ValueError(f"{name}: bearings and line_normals go together")
        return (
            check_observations(bearings, "bearings", 3, n),
            check_line_normals(line_normals, m),
            None,
        )
    if points2d is None or lines2d is None:
        name = "points2d" if points2d is None else "lines2d"
        raise ValueError(
            f"{name}: give points2d and lines2d with K or camera, or bearings and "
            "line_normals ((n, 2) and (m, 2, 2) arrays; n or m may be 0)"
        )
    if camera is not None:
        if K is not None:
            raise ValueError("camera: give camera or K, not both")
        cam = check_camera(camera)
    elif K is not None:
        cam = _camera_class().from_K(as_camera_matrix(K, "K"))
    else:
        raise ValueError("K: a 3x3 camera matrix (or camera=) is required with points2d")
    dim = cam.observation_dim
    return (
        check_observations(points2d, "points2d", dim, n),
        check_lines2d(lines2d, dim, m),
        cam._native,
    )


# ---- points and lines of a rig (solve_generalized_pnpl, Rig.solve_pnpl) ----------------------


def check_line_rows(a: ArrayLike, name: str, m: int) -> np.ndarray:
    """(m, 3) rows, one per line (``line_origins``, ``line_axes``; values checked in C++)."""
    r = rows(a, name, 3)
    if r.shape[0] != m:
        raise ValueError(f"{name}: expected {m} rows (one per 3D line), got {r.shape[0]}")
    return r


def check_line_axes(line_axes: ArrayLike | None, m: int) -> np.ndarray:
    """None (every line seen along z) -> (0, 3), or (m, 3) optical axes (rig frame)."""
    if line_axes is None:
        return np.zeros((0, 3))
    return check_line_rows(line_axes, "line_axes", m)


def check_rig_pnpl_call(
    rig: Any, K: Any, camera: Any, bearings: Any, line_normals: Any, refine: Any = None
) -> None:
    """solve_pnpl with ``rig``: pixels through the rig's cameras, so no K, camera, bearings or
    line_normals; no refine (the LM of points and lines is for one camera)."""
    if refine is not None:
        raise ValueError("refine: not with rig= (the points-and-lines LM is for one camera)")
    for name, v in (("K", K), ("camera", camera), ("bearings", bearings)):
        if v is not None:
            raise ValueError(f"{name}: not with rig= (pixels go through the rig's cameras)")
    if line_normals is not None:
        raise ValueError("line_normals: not with rig= (pixels go through the rig's cameras)")
    if not hasattr(rig, "_native") or not hasattr(rig, "cam_from_rig"):
        raise TypeError(f"rig: expected a sospnp.Rig, got {type(rig).__name__}")
