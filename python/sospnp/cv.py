"""OpenCV drop-in: ``cv2.solvePnP``, ``cv2.solvePnPGeneric``, ``cv2.solvePnPRansac``,
``cv2.solveP3P``, ``cv2.solvePnPRefineLM`` and ``cv2.solvePnPRefineVVS`` with OpenCV's signatures,
shapes, dtypes and return values, solved by sospnp's certified solver (docs/opencv.md).

``import sospnp.cv as cv2`` works for these functions: every ``SOLVEPNP_*`` constant (OpenCV 4.x
values: ITERATIVE 0, EPNP 1, P3P 2, DLS 3, UPNP 4, AP3P 5, IPPE 6, IPPE_SQUARE 7, SQPNP 8,
MAX_COUNT 9), the ``USAC_*``, ``SAMPLING_*``, ``SCORE_METHOD_*``, ``LOCAL_OPTIM_*``, ``NEIGH_*``
and ``TERM_CRITERIA_*`` constants and :class:`UsacParams` exist with OpenCV's values. Inputs:
object points (N, 3), (N, 1, 3) or (1, N, 3); image points (N, 2), (N, 1, 2) or (1, N, 2);
float32 or float64; a 3x3 camera matrix; ``distCoeffs`` None/empty or 4, 5, 8, 12 or 14
coefficients in OpenCV's order, every one of them used (rational, thin-prism, tilted sensor).

Which optimum is returned (``flags``):

* ``SOLVEPNP_ITERATIVE`` (0, OpenCV's default): the certified global optimum of the object-space
  error (Eq. 1, through the undistorted bearings) refined by Levenberg-Marquardt on the
  reprojection error in pixels, through the full distortion model: the optimum OpenCV's
  ITERATIVE aims at, started from a certified pose rather than from DLT/EPnP/homography. The
  certificate belongs to the start (the object-space optimum), not to the refined pose. With
  ``useExtrinsicGuess=True`` LM also runs from the given ``rvec``/``tvec``; the guess's pose is
  returned unless the certified start reaches a lower reprojection error (ties go to the guess).
* any other flag (EPNP, P3P, AP3P, IPPE, IPPE_SQUARE, SQPNP, DLS, UPNP: values 1..8 of OpenCV
  4.x or 5.x) or ``SOLVEPNP_CERTIFIED``: the certified global optimum of the object-space error
  itself (what SQPnP also minimises), no refinement; ``useExtrinsicGuess`` is ignored.

``retval`` (solvePnP) is True only for a pose that is finite, whose solve did not end
``degenerate``, ``invalid_input``, ``numerical_error`` or ``depth_near_zero``, and with every
point in front of the camera at a depth above 1e-6 x the RMS distance of the points to the
camera centre.

Output buffers: an ``rvec``/``tvec`` given as a (3, 1) float32 or float64 array is written in
place and returned (as cv2 does); another float array of 3 values gives a new (3, 1) array of
its dtype; otherwise (3, 1) float64. ``solvePnPGeneric``'s reprojection errors are float32 when
the object and image points both are (as cv2), else float64.

The certificate (a :class:`sospnp.PnPResult`, or a :class:`sospnp.RefinedResult` for ITERATIVE)
of the last call in this thread is :func:`last_result`; ``return_result=True`` appends it to the
returned tuple instead.

Differences from OpenCV: n >= 3 points suffice for every flag (OpenCV's P3P wants 4, IPPE a
plane); bad input is a ValueError/TypeError naming the argument (OpenCV: cv2.error), collinear
object points included; ``solvePnPGeneric`` returns, for flags other than ITERATIVE, the
returned pose first, then the other local minima found in front of the camera (for a planar
target the mirror, "flip", pose as IPPE does), distinct, by reprojection error.
"""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING, Any, Optional, Sequence, Tuple

import numpy as np

from . import _core
from .camera import Camera
from .options import DEFAULT as _DEFAULT_OPTIONS
from .robust import RefinedResult

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

    Vec = NDArray[Any]

# OpenCV 4.x's SolvePnPMethod values (OpenCV 5 renumbered AP3P..SQPNP to 3..6 and dropped DLS,
# UPNP: sospnp.cv accepts 0..8 either way, and every flag but ITERATIVE means the same here).
SOLVEPNP_ITERATIVE = 0
SOLVEPNP_EPNP = 1
SOLVEPNP_P3P = 2
SOLVEPNP_DLS = 3
SOLVEPNP_UPNP = 4
SOLVEPNP_AP3P = 5
SOLVEPNP_IPPE = 6
SOLVEPNP_IPPE_SQUARE = 7
SOLVEPNP_SQPNP = 8
SOLVEPNP_MAX_COUNT = 9
SOLVEPNP_CERTIFIED = 100  # sospnp's own: the certified object-space optimum
_OPENCV_FLAGS = range(0, 9)  # every OpenCV 4.x / 5.x SOLVEPNP_* value

# cv::UsacParams' enums (same values in OpenCV 4.x and 5.x)
USAC_DEFAULT, USAC_PARALLEL, USAC_FM_8PTS, USAC_FAST, USAC_ACCURATE, USAC_PROSAC, USAC_MAGSAC = (
    32,
    33,
    34,
    35,
    36,
    37,
    38,
)
SAMPLING_UNIFORM, SAMPLING_PROGRESSIVE_NAPSAC, SAMPLING_NAPSAC, SAMPLING_PROSAC = 0, 1, 2, 3
SCORE_METHOD_RANSAC, SCORE_METHOD_MSAC, SCORE_METHOD_MAGSAC, SCORE_METHOD_LMEDS = 0, 1, 2, 3
(
    LOCAL_OPTIM_NULL,
    LOCAL_OPTIM_INNER_LO,
    LOCAL_OPTIM_INNER_AND_ITER_LO,
    LOCAL_OPTIM_GC,
    LOCAL_OPTIM_SIGMA,
) = 0, 1, 2, 3, 4
NEIGH_FLANN_KNN, NEIGH_GRID, NEIGH_FLANN_RADIUS = 0, 1, 2
NONE_POLISHER, LSQ_POLISHER, MAGSAC, COV_POLISHER = 0, 1, 2, 3
TERM_CRITERIA_COUNT = TERM_CRITERIA_MAX_ITER = 1
TERM_CRITERIA_EPS = 2

__all__ = [
    "solvePnP",
    "solvePnPGeneric",
    "solvePnPRansac",
    "solveP3P",
    "solvePnPRefineLM",
    "solvePnPRefineVVS",
    "UsacParams",
    "last_result",
    "rodrigues",
    "SOLVEPNP_ITERATIVE",
    "SOLVEPNP_EPNP",
    "SOLVEPNP_P3P",
    "SOLVEPNP_DLS",
    "SOLVEPNP_UPNP",
    "SOLVEPNP_AP3P",
    "SOLVEPNP_IPPE",
    "SOLVEPNP_IPPE_SQUARE",
    "SOLVEPNP_SQPNP",
    "SOLVEPNP_MAX_COUNT",
    "SOLVEPNP_CERTIFIED",
]

_local = threading.local()
_FAILED = frozenset({"degenerate", "invalid_input", "numerical_error", "depth_near_zero"})
_DEPTH_REL = 1e-6  # a depth below this x the RMS distance to the camera centre is "near zero"


class UsacParams:
    """``cv2.UsacParams`` (OpenCV's fields and defaults). sospnp's LO-RANSAC uses
    ``threshold`` (pixels), ``confidence``, ``maxIterations`` and ``randomGeneratorState``
    (the seed); the others (sampler, score, local optimisation, polisher, neighbourhood,
    parallelism) are OpenCV's USAC internals, accepted and not used (docs/opencv.md)."""

    def __init__(self) -> None:
        self.confidence: float = 0.99
        self.isParallel: bool = False
        self.loIterations: int = 5
        self.loMethod: int = LOCAL_OPTIM_INNER_LO
        self.loSampleSize: int = 14
        self.maxIterations: int = 5000
        self.neighborsSearch: int = NEIGH_GRID
        self.randomGeneratorState: int = 0
        self.sampler: int = SAMPLING_UNIFORM
        self.score: int = SCORE_METHOD_MSAC
        self.threshold: float = 1.5
        self.final_polisher: int = COV_POLISHER
        self.final_polisher_iterations: int = 3

    def __repr__(self) -> str:
        return (
            f"UsacParams(threshold={self.threshold}, confidence={self.confidence}, "
            f"maxIterations={self.maxIterations})"
        )


def last_result() -> Any:
    """The sospnp result behind the last ``sospnp.cv`` call in this thread (None before any):
    ``certified``, ``lower_bound``, ``gap``, ``status``, ``cost``, ``solutions``, ... (a
    :class:`sospnp.PnPResult`; :class:`sospnp.RefinedResult` for ITERATIVE;
    :class:`sospnp.RansacResult` for solvePnPRansac)."""
    return getattr(_local, "result", None)


# -- conversions ----------------------------------------------------------------------------


def rodrigues(R: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix -> (3, 1) Rodrigues vector (as cv2.Rodrigues), accurate near pi."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(R, dtype=np.float64).tolist()
    c = (r00 + r11 + r22 - 1.0) / 2.0
    wx, wy, wz = (r21 - r12) / 2.0, (r02 - r20) / 2.0, (r10 - r01) / 2.0
    s = math.sqrt(wx * wx + wy * wy + wz * wz)
    th = math.atan2(s, c)
    if s < 1e-7 and c > 0:
        k = 1.0 + th * th / 6.0
    elif c < -0.99:  # near pi: the axis from the symmetric part (R + R^T) / 2 - c I, in floats
        B = (
            (r00 - c, (r01 + r10) / 2.0, (r02 + r20) / 2.0),
            ((r10 + r01) / 2.0, r11 - c, (r12 + r21) / 2.0),
            ((r20 + r02) / 2.0, (r21 + r12) / 2.0, r22 - c),
        )
        d = (B[0][0], B[1][1], B[2][2])
        i = d.index(max(d))
        sq = math.sqrt(max(d[i], 1e-300))
        ax = [B[0][i] / sq, B[1][i] / sq, B[2][i] / sq]
        if ax[0] * wx + ax[1] * wy + ax[2] * wz < 0:
            ax = [-ax[0], -ax[1], -ax[2]]
        nrm = math.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        return np.array([[th * ax[0] / nrm], [th * ax[1] / nrm], [th * ax[2] / nrm]])
    else:
        k = th / s
    return np.array([[wx * k], [wy * k], [wz * k]])


def _vec3(v: Any, name: str) -> NDArray[np.float64]:
    """An rvec/tvec given by the caller: exactly 3 finite numbers."""
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected 3 numbers, got {type(v).__name__} ({exc})") from None
    if a.size != 3:
        raise ValueError(f"{name}: expected 3 values (a (3, 1) vector), got shape {a.shape}")
    a = a.reshape(3)
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return a


def _rotation(rvec: Any) -> NDArray[np.float64]:
    r = _vec3(rvec, "rvec")
    th = float(np.sqrt(r @ r))
    if th < 1e-12:
        Kx = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        R0: NDArray[np.float64] = np.eye(3) + Kx
        return R0
    k = r / th
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R1: NDArray[np.float64] = np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * (Kx @ Kx)
    return R1


def _points(a: Any, name: str, d: int) -> NDArray[np.float64]:
    """OpenCV's layouts: (N, d), (N, 1, d), (1, N, d) (and a flat (d,) for N = 1)."""
    if (
        type(a) is np.ndarray
        and a.dtype == np.float64
        and a.ndim == 2
        and a.shape[1] == d
        and a.flags.c_contiguous
    ):
        return a
    if not isinstance(a, np.ndarray):
        try:
            a = np.asarray(a)
        except Exception as exc:
            raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"{name}: expected float32 or float64 numbers, got dtype {a.dtype}")
    if a.ndim == 3 and a.shape[2] == d and (a.shape[1] == 1 or a.shape[0] == 1):
        a = a.reshape(-1, d)
    elif a.ndim == 1 and a.shape[0] == d:
        a = a.reshape(1, d)
    if a.ndim != 2 or a.shape[1] != d:
        raise ValueError(
            f"{name}: expected shape (N, {d}), (N, 1, {d}) or (1, N, {d}), got {a.shape}"
        )
    return np.ascontiguousarray(a, dtype=np.float64)


_camera_cache: dict[tuple[bytes, bytes], Camera] = {}


def _camera(cameraMatrix: Any, distCoeffs: Any) -> Camera:
    if (
        type(cameraMatrix) is np.ndarray
        and cameraMatrix.dtype == np.float64
        and cameraMatrix.shape == (3, 3)
        and (
            distCoeffs is None
            or (type(distCoeffs) is np.ndarray and distCoeffs.dtype == np.float64)
        )
    ):
        # the common call: one lookup by the bytes of K and of the coefficients
        hit = _camera_cache.get(
            (cameraMatrix.tobytes(), b"" if distCoeffs is None else distCoeffs.tobytes())
        )
        if hit is not None:
            return hit
    K = cameraMatrix if type(cameraMatrix) is np.ndarray else np.asarray(cameraMatrix)
    if K.dtype.kind not in "fiu" or K.dtype == np.bool_:
        raise TypeError(f"cameraMatrix: expected a 3x3 float array, got dtype {K.dtype}")
    if K.shape != (3, 3):
        raise ValueError(f"cameraMatrix: expected a 3x3 camera matrix, got shape {K.shape}")
    if distCoeffs is None:
        d = np.zeros(0)
    else:
        d = distCoeffs if type(distCoeffs) is np.ndarray else np.asarray(distCoeffs)
        if d.dtype.kind not in "fiu" or d.dtype == np.bool_:
            raise TypeError(f"distCoeffs: expected float numbers, got dtype {d.dtype}")
        d = d.astype(np.float64).ravel()
        if d.size not in (0, 4, 5, 8, 12, 14):
            raise ValueError(
                "distCoeffs: expected 4, 5, 8, 12 or 14 coefficients (OpenCV's k1, "
                "k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tauX, tauY]]]]), got "
                f"{d.size}"
            )
    K = K.astype(np.float64)
    # the same K and coefficients give the same (immutable) camera: made and checked once;
    # the key is the bytes of K and of the coefficients as given when float64 (the fast path
    # above), else as converted
    key = (K.tobytes(), b"" if distCoeffs is None else d.tobytes())
    cam = _camera_cache.get(key)
    if cam is None:
        cam = Camera.from_K(K, dist=d if d.size and d.any() else None)
        if len(_camera_cache) >= 64:
            _camera_cache.clear()
        _camera_cache[key] = cam
    return cam


def _flag(flags: Any) -> bool:
    """True: refine on reprojection error (ITERATIVE); False: the certified object-space pose."""
    if isinstance(flags, bool) or not isinstance(flags, (int, np.integer)):
        raise TypeError(f"flags: expected an int (a SOLVEPNP_* value), got {type(flags).__name__}")
    f = int(flags)
    if f != SOLVEPNP_CERTIFIED and f not in _OPENCV_FLAGS:
        raise ValueError(f"flags: unknown SOLVEPNP_* value {f}")
    return f == SOLVEPNP_ITERATIVE


def _inputs(
    objectPoints: Any, imagePoints: Any, cameraMatrix: Any, distCoeffs: Any
) -> Tuple[NDArray[np.float64], NDArray[np.float64], Camera]:
    X = _points(objectPoints, "objectPoints", 3)
    x = _points(imagePoints, "imagePoints", 2)
    if X.shape[0] != x.shape[0]:
        raise ValueError(
            f"imagePoints: expected {X.shape[0]} points (one per object point), got {x.shape[0]}"
        )
    if X.shape[0] < 3:
        raise ValueError(f"objectPoints: need at least 3 points, got {X.shape[0]}")
    return X, x, _camera(cameraMatrix, distCoeffs)


_NAMES = (("points3d", "objectPoints"), ("points2d", "imagePoints"), ("bearings", "imagePoints"))


def _renamed(exc: ValueError) -> ValueError:
    """A core error message with the core's argument names replaced by OpenCV's."""
    msg = str(exc)
    for core_name, cv_name in _NAMES:
        if msg.startswith(core_name):
            return ValueError(cv_name + msg[len(core_name) :])
    return exc


def _bearings(X: NDArray[np.float64], x: NDArray[np.float64], cam: Camera) -> NDArray[np.float64]:
    """The unit bearings of the pixels; a pixel without one is an error naming imagePoints."""
    try:
        b = cam._native.to_bearings(x)  # finite pixels: checked in C++
    except ValueError as exc:
        raise _renamed(exc) from None
    n = len(b)
    ss = float(np.vdot(b, b))  # n for n unit rows; NaN or less with a NaN or zero row
    if not abs(ss - n) <= 1e-9 * n:
        bad = ~(np.abs(np.einsum("ij,ij->i", b, b) - 1.0) <= 1e-9)
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"imagePoints: point {i} {tuple(x[i].tolist())} has no ray through "
            "the camera (beyond the fold of the distortion model, or too far out "
            "of the image)"
        )
    return b


def _dtype_of(buf: Any) -> Any:
    if isinstance(buf, np.ndarray) and buf.dtype in (np.float32, np.float64) and buf.size == 3:
        return buf.dtype
    return None


def _out(value: Any, buf: Any) -> Any:
    """A (3, 1) result: written into ``buf`` when it is a writeable (3, 1) float32/float64
    array (as cv2 does), else a new (3, 1) array of ``buf``'s float dtype, else float64."""
    v = np.asarray(value, dtype=np.float64).reshape(3, 1)
    dt = _dtype_of(buf)
    if dt is None:
        return v.copy()
    if buf.shape == (3, 1) and buf.flags.writeable:
        buf[...] = v
        return buf
    return v.astype(dt)


def _rms(X: NDArray[np.float64], x: NDArray[np.float64], cam: Camera, R: Any, t: Any) -> float:
    """OpenCV's reprojection error (solvePnPGeneric's): ||projected - observed||_2 / sqrt(2 N)."""
    px = cam._native.project(X @ np.asarray(R).T + np.asarray(t).reshape(3))
    return float(np.linalg.norm(np.asarray(px) - x) / np.sqrt(2 * len(x)))


def _in_front(X: NDArray[np.float64], R: Any, t: Any) -> bool:
    """Finite, and every depth above _DEPTH_REL x the RMS distance to the camera centre."""
    R = np.asarray(R, dtype=np.float64)
    t0, t1, t2 = np.asarray(t, dtype=np.float64).reshape(3).tolist()
    tt = t0 * t0 + t1 * t1 + t2 * t2
    if not math.isfinite(sum(R.ravel().tolist()) + tt):
        return False
    zmin = float(np.dot(X, R[2]).min()) + t2
    if not zmin > 0:
        return False
    # rms(X - C) <= rms(X) + |C| with |C| = |t|: the exact RMS only when the bound is not enough
    n = len(X)
    bound = math.sqrt(float(np.vdot(X, X)) / n) + math.sqrt(tt)
    if zmin > _DEPTH_REL * bound:
        return True
    Xc = X @ R.T + (t0, t1, t2)
    return zmin > _DEPTH_REL * math.sqrt(float(np.vdot(Xc, Xc)) / n)


def _check_collinear(X: NDArray[np.float64]) -> None:
    C = X - X.mean(axis=0)
    s = np.linalg.svd(C, compute_uv=False)
    if s[0] == 0 or s[1] <= 1e-10 * s[0]:
        raise ValueError(
            "objectPoints: the points are collinear (or coincide): the rotation "
            "about their line is not determined"
        )


def _certified(X: NDArray[np.float64], b: NDArray[np.float64]) -> Any:
    try:
        res = _core.solve(X, b, None, None, _DEFAULT_OPTIONS._native)
    except ValueError as exc:
        raise _renamed(exc) from None
    if not math.isfinite(float(res.R.sum()) + float(res.t.sum())):
        _check_collinear(X)
    return res


def _lm(
    X: NDArray[np.float64], x: NDArray[np.float64], cam: Camera, R: Any, t: Any, iters: int = 100
) -> Any:
    return _core.refine_lm(
        X,
        x,
        cam._native,
        np.ascontiguousarray(R, float),
        np.ascontiguousarray(t, float).reshape(3),
        "none",
        1.0,
        iters,
    )


def _tie(a: float, b: float) -> bool:
    """Reprojection RMS values equal up to round-off (pixels)."""
    return abs(a - b) <= 1e-9 + 1e-6 * max(a, b)


def _solve(
    X: NDArray[np.float64],
    x: NDArray[np.float64],
    cam: Camera,
    refine: bool,
    guess: Optional[Tuple[NDArray[np.float64], NDArray[np.float64]]] = None,
) -> Tuple[Any, NDArray[np.float64], NDArray[np.float64]]:
    b = _bearings(X, x, cam)
    cert = _certified(X, b)
    if not refine:
        return cert, np.asarray(cert.R), np.asarray(cert.t).reshape(3)
    ref = _lm(X, x, cam, cert.R, cert.t)
    res = RefinedResult(cert, ref, X, x, cam)
    R, t = np.asarray(ref.R), np.asarray(ref.t).reshape(3)
    if guess is not None:
        g = _lm(X, x, cam, _rotation(guess[0]), guess[1])
        g_ok = np.isfinite(g.rms) and _in_front(X, g.R, g.t)
        if g_ok and (g.rms < ref.rms or _tie(g.rms, ref.rms) or not _in_front(X, R, t)):
            R, t = np.asarray(g.R), np.asarray(g.t).reshape(3)
    return res, R, t


def _ok(res: Any, X: NDArray[np.float64], R: Any, t: Any) -> bool:
    return res.status not in _FAILED and _in_front(X, R, t)


def _guess(
    useExtrinsicGuess: Any, rvec: Any, tvec: Any
) -> Optional[Tuple[NDArray[np.float64], NDArray[np.float64]]]:
    if not useExtrinsicGuess:
        return None
    if rvec is None or tvec is None:
        raise ValueError("rvec: useExtrinsicGuess=True needs rvec and tvec")
    return _vec3(rvec, "rvec"), _vec3(tvec, "tvec")


# -- the drop-ins -----------------------------------------------------------------------------


def solvePnP(
    objectPoints: ArrayLike, imagePoints: ArrayLike, cameraMatrix: ArrayLike,
    distCoeffs: Optional[ArrayLike], rvec: Optional[Vec] = None, tvec: Optional[Vec] = None,
    useExtrinsicGuess: bool = False, flags: int = SOLVEPNP_ITERATIVE,
    *, return_result: bool = False,
) -> Any:  # fmt: skip
    """``cv2.solvePnP`` -> ``(retval, rvec, tvec)`` (see the module docstring for ``flags``,
    ``retval`` and the output buffers)."""
    refine = _flag(flags)
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    guess = _guess(useExtrinsicGuess, rvec, tvec) if refine else None
    res, R, t = _solve(X, x, cam, refine, guess)
    _local.result = res
    out = (_ok(res, X, R, t), _out(rodrigues(R), rvec), _out(t, tvec))
    return out + (res,) if return_result else out


def _distinct(P: Tuple[Any, Any], poses: Sequence[Tuple[Any, Any]]) -> bool:
    for Q in poses:
        scale = 1.0 + float(np.linalg.norm(Q[1]))
        if np.abs(P[0] - Q[0]).max() < 1e-6 and np.abs(P[1] - Q[1]).max() < 1e-6 * scale:
            return False
    return True


def _flip(
    X: NDArray[np.float64], R: NDArray[np.float64], t: NDArray[np.float64]
) -> Optional[Tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """For a planar target: the pose whose plane normal is the mirror of this one's about the
    line of sight to the centroid (IPPE's second solution, before refinement); None otherwise."""
    m = X.mean(axis=0)
    _, s, Vt = np.linalg.svd(X - m, full_matrices=False)
    if s[0] == 0 or s[2] > 1e-9 * s[0]:
        return None
    c = R @ m + t
    v = c / np.linalg.norm(c)
    n = R @ Vt[2]
    if n @ v < 0:
        n = -n
    axis = np.cross(n, v)
    sn = float(np.linalg.norm(axis))
    if sn < 1e-12:
        return None  # fronto-parallel: the two poses coincide
    th = 2.0 * np.arctan2(sn, float(n @ v))
    k = axis / sn
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    Rf = (np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * (Kx @ Kx)) @ R
    return Rf, c - Rf @ m


def solvePnPGeneric(
    objectPoints: ArrayLike, imagePoints: ArrayLike, cameraMatrix: ArrayLike,
    distCoeffs: Optional[ArrayLike], rvecs: Any = None, tvecs: Any = None,
    useExtrinsicGuess: bool = False, flags: int = SOLVEPNP_ITERATIVE, rvec: Optional[Vec] = None,
    tvec: Optional[Vec] = None, reprojectionError: Optional[Vec] = None,
    *, return_result: bool = False,
) -> Any:  # fmt: skip
    """``cv2.solvePnPGeneric`` -> ``(n, rvecs, tvecs, reprojectionError)``: tuples of (3, 1)
    float64 vectors and an (n, 1) array of OpenCV's RMS reprojection errors (float32 when both
    point arrays are float32, as cv2).

    ITERATIVE: one pose (as OpenCV). Other flags: the returned pose (solvePnP's) first, then the
    other local minima of the object-space error the solver found and, for a planar target, the
    mirror pose refined by LM (IPPE's two solutions): only poses in front of the camera
    (retval's rule), distinct, the others by reprojection error. n = 0 when no pose qualifies."""
    refine = _flag(flags)
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    guess = _guess(useExtrinsicGuess, rvec, tvec) if refine else None
    res, R, t = _solve(X, x, cam, refine, guess)
    _local.result = res
    poses = [(R, t)] if _ok(res, X, R, t) else []
    if not refine and res.status not in _FAILED:
        others = [(np.asarray(s.R), np.asarray(s.t).reshape(3)) for s in list(res.solutions)]
        fl = _flip(X, R, t)
        if fl is not None:
            g = _lm(X, x, cam, fl[0], fl[1])
            others.append((np.asarray(g.R), np.asarray(g.t).reshape(3)))
        cand: list[tuple[float, Tuple[Any, Any]]] = []
        for P in others:
            if _in_front(X, P[0], P[1]) and _distinct(P, poses + [c[1] for c in cand]):
                cand.append((_rms(X, x, cam, P[0], P[1]), P))
        poses += [P for _, P in sorted(cand, key=lambda c: c[0])]
    rv = tuple(rodrigues(P[0]) for P in poses)
    tv = tuple(np.asarray(P[1], dtype=np.float64).reshape(3, 1).copy() for P in poses)
    f32 = (
        np.asarray(objectPoints).dtype == np.float32 and np.asarray(imagePoints).dtype == np.float32
    )
    dt = np.float32 if f32 else np.float64
    err = np.array([[_rms(X, x, cam, P[0], P[1])] for P in poses], dtype=dt).reshape(-1, 1)
    out = (len(poses), rv, tv, err)
    return out + (res,) if return_result else out


def _newton_p3p(
    X: NDArray[np.float64],
    x: NDArray[np.float64],
    cam: Camera,
    R: NDArray[np.float64],
    t: NDArray[np.float64],
) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Newton steps on (rvec, t) for the 6 pixel residuals of 3 points (an exact root): the
    P3P pose to the last bits of its Rodrigues vector, kept only where it lowers the error."""
    p = np.concatenate([rodrigues(R).ravel(), t])

    def res(q: NDArray[np.float64]) -> NDArray[np.float64]:
        Xc = X @ _rotation(q[:3]).T + q[3:]
        return (np.asarray(cam._native.project(Xc)) - x).ravel()

    r = res(p)
    best = float(np.abs(r).max())
    for _ in range(4):
        J = np.empty((6, 6))
        for k in range(6):
            h = 1e-7 * max(1.0, abs(p[k]))
            e = np.zeros(6)
            e[k] = h
            J[:, k] = (res(p + e) - res(p - e)) / (2 * h)
        try:
            q = p - np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            break
        rq = res(q)
        if not np.isfinite(rq).all() or np.abs(rq).max() >= best:
            break
        p, r, best = q, rq, float(np.abs(rq).max())
    return _rotation(p[:3]), p[3:].copy()


def solveP3P(
    objectPoints: ArrayLike, imagePoints: ArrayLike, cameraMatrix: ArrayLike,
    distCoeffs: Optional[ArrayLike], flags: int, rvecs: Any = None, tvecs: Any = None,
    *, return_result: bool = False,
) -> Any:  # fmt: skip
    """``cv2.solveP3P`` -> ``(n, rvecs, tvecs)``: every pose of exactly 3 correspondences
    (sospnp's P3P, polished on the bearings), in front of the camera (retval's rule of
    solvePnP), distinct, sorted by reprojection error. ``flags``: SOLVEPNP_P3P or
    SOLVEPNP_AP3P (both give the same, exact, poses)."""
    if isinstance(flags, bool) or not isinstance(flags, (int, np.integer)):
        raise TypeError(f"flags: expected SOLVEPNP_P3P or SOLVEPNP_AP3P, got {flags!r}")
    if int(flags) not in (SOLVEPNP_P3P, SOLVEPNP_AP3P, 3):  # 3: AP3P in OpenCV 5
        raise ValueError(f"flags: solveP3P takes SOLVEPNP_P3P or SOLVEPNP_AP3P, got {flags}")
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    if X.shape[0] != 3:
        raise ValueError(f"objectPoints: solveP3P takes exactly 3 points, got {X.shape[0]}")
    b = _bearings(X, x, cam)
    _check_collinear(X)
    sols = _core.p3p(X, b)
    poses: list[Tuple[Any, Any]] = []
    for R, t in sols:
        R, t = np.asarray(R), np.asarray(t).reshape(3)
        if not _in_front(X, R, t):
            continue
        R, t = _newton_p3p(X, x, cam, R, t)
        if _distinct((R, t), poses):
            poses.append((R, t))
    poses.sort(key=lambda P: _rms(X, x, cam, P[0], P[1]))
    _local.result = sols
    out = (
        len(poses),
        tuple(rodrigues(P[0]) for P in poses),
        tuple(np.asarray(P[1], dtype=np.float64).reshape(3, 1).copy() for P in poses),
    )
    return out + (sols,) if return_result else out


def _criteria(criteria: Any, default: int) -> int:
    if criteria is None:
        return default
    try:
        kind, count, _eps = criteria
    except (TypeError, ValueError):
        raise TypeError(
            "criteria: expected (type, maxCount, epsilon) as cv2.TermCriteria"
        ) from None
    if int(kind) & TERM_CRITERIA_COUNT:
        if int(count) < 1:
            raise ValueError(f"criteria: maxCount must be >= 1, got {count}")
        return int(count)
    return default


def solvePnPRefineLM(
    objectPoints: ArrayLike, imagePoints: ArrayLike, cameraMatrix: ArrayLike,
    distCoeffs: Optional[ArrayLike], rvec: Vec, tvec: Vec, criteria: Any = None,
) -> Tuple[Any, Any]:  # fmt: skip
    """``cv2.solvePnPRefineLM`` -> ``(rvec, tvec)``: Levenberg-Marquardt on the reprojection
    error from the given pose (``rvec``/``tvec`` (3, 1) float arrays are updated in place, as
    cv2). ``criteria``: (type, maxCount, epsilon); maxCount caps the iterations
    (default 100; LM stops when converged), epsilon is OpenCV's own stopping rule and not used."""
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    if rvec is None or tvec is None:
        raise ValueError("rvec: the refiners need the initial rvec and tvec")
    R0, t0 = _rotation(rvec), _vec3(tvec, "tvec")
    _bearings(X, x, cam)  # the same input checks as solvePnP
    g = _lm(X, x, cam, R0, t0, _criteria(criteria, 100))
    _local.result = g
    return _out(rodrigues(g.R), rvec), _out(g.t, tvec)


def solvePnPRefineVVS(
    objectPoints: ArrayLike, imagePoints: ArrayLike, cameraMatrix: ArrayLike,
    distCoeffs: Optional[ArrayLike], rvec: Vec, tvec: Vec, criteria: Any = None,
    VVSlambda: float = 1.0,
) -> Tuple[Any, Any]:  # fmt: skip
    """``cv2.solvePnPRefineVVS`` -> ``(rvec, tvec)``. Virtual visual servoing is a damped
    Gauss-Newton descent on the same reprojection error; sospnp runs its Levenberg-Marquardt
    (:func:`solvePnPRefineLM`), which reaches the same local minimum from the same start.
    ``VVSlambda`` (the VVS gain, > 0) is checked and not needed."""
    lam = float(VVSlambda)
    if not (np.isfinite(lam) and lam > 0):
        raise ValueError(f"VVSlambda: expected a positive gain, got {VVSlambda!r}")
    return solvePnPRefineLM(
        objectPoints, imagePoints, cameraMatrix, distCoeffs, rvec, tvec, criteria
    )


def _usac(
    objectPoints: Any, imagePoints: Any, cameraMatrix: Any, distCoeffs: Any, rvec: Any, tvec: Any,
    inliers: Any, params: Any,
) -> Any:  # fmt: skip
    """cv2's USAC overload: ``solvePnPRansac(obj, img, K, dist, rvec, tvec, inliers, params)``
    -> ``(retval, cameraMatrix, rvec, tvec, inliers)``."""
    try:  # a UsacParams, or any object with cv2.UsacParams' fields
        p = (
            float(params.threshold),
            float(params.confidence),
            int(params.maxIterations),
            int(params.randomGeneratorState),
        )
    except AttributeError:
        raise TypeError(
            "params: expected a sospnp.cv.UsacParams (or cv2.UsacParams), got "
            f"{type(params).__name__}"
        ) from None
    ok, rv, tv, idx = solvePnPRansac(
        objectPoints,
        imagePoints,
        cameraMatrix,
        distCoeffs,
        rvec,
        tvec,
        False,
        p[2],
        p[0],
        p[1],
        None,
        SOLVEPNP_ITERATIVE,
        seed=p[3],
    )
    K = np.asarray(cameraMatrix, dtype=np.float64).copy()
    return ok, K, rv, tv, idx


def solvePnPRansac(
    objectPoints: ArrayLike, imagePoints: ArrayLike, cameraMatrix: ArrayLike,
    distCoeffs: Optional[ArrayLike], rvec: Optional[Vec] = None, tvec: Optional[Vec] = None,
    useExtrinsicGuess: bool = False, iterationsCount: int = 100, reprojectionError: float = 8.0,
    confidence: float = 0.99, inliers: Any = None, flags: int = SOLVEPNP_ITERATIVE,
    *, return_result: bool = False, seed: int = 0, min_inliers: Optional[int] = None,
    params: Optional[UsacParams] = None,
) -> Any:  # fmt: skip
    """``cv2.solvePnPRansac`` -> ``(retval, rvec, tvec, inliers)``, inliers an (k, 1) int32 array
    of indices (None when no pose is found, as OpenCV).

    LO-RANSAC (:func:`sospnp.estimate_pose_ransac`): P3P hypotheses, inliers within
    ``reprojectionError`` pixels, each new best set re-solved by the certified solver, at most
    ``iterationsCount`` samples (adaptive stop at ``confidence``; ``seed``: deterministic). The
    final pose is the certified optimum on the inliers, refined by LM on reprojection error for
    ITERATIVE. ``useExtrinsicGuess`` is ignored (the hypotheses need no guess).

    ``retval`` is False, as OpenCV's on such data, when no pose has ``min_inliers`` inliers
    (default: 6; 5 of 6 points; all of 4 or 5; OpenCV's own RANSAC needs its 5-point
    sample to be inliers) or all the inliers' 3D points but one lie on a line;
    ``return_result=True`` also returns the :class:`sospnp.RansacResult`, whose ``reason``
    says why (docs/ransac.md).

    ``params=UsacParams()``: cv2's USAC overload, returning
    ``(retval, cameraMatrix, rvec, tvec, inliers)`` (threshold, confidence, maxIterations and
    randomGeneratorState used)."""
    if params is not None:  # cv2's USAC overload (sospnp.cv._usac)
        return _usac(
            objectPoints, imagePoints, cameraMatrix, distCoeffs, rvec, tvec, inliers, params
        )
    from . import estimate_pose_ransac

    refine = _flag(flags)
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    if isinstance(iterationsCount, bool) or int(iterationsCount) < 1:
        raise ValueError(f"iterationsCount: expected an integer >= 1, got {iterationsCount!r}")
    res = estimate_pose_ransac(
        X,
        x,
        cam,
        threshold_px=float(reprojectionError),
        confidence=float(confidence),
        max_iterations=int(iterationsCount),
        seed=seed,
        refine="lm" if refine else None,
        min_inliers=min_inliers,
    )
    _local.result = res
    ok = bool(res.success)
    out: tuple[Any, ...]
    if not ok:
        out = (False, _out(np.zeros(3), rvec), _out(np.zeros(3), tvec), None)
    else:
        idx = np.flatnonzero(res.inliers).astype(np.int32).reshape(-1, 1)
        out = (True, _out(rodrigues(res.R), rvec), _out(np.asarray(res.t).reshape(3), tvec), idx)
    return out + (res,) if return_result else out
