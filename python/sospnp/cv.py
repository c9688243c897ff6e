"""OpenCV drop-in: ``cv2.solvePnP``, ``cv2.solvePnPGeneric`` and ``cv2.solvePnPRansac`` with
OpenCV's signatures, shapes and return values, solved by sospnp's certified solver.

Replace ``cv2.solvePnP(...)`` by ``sospnp.cv.solvePnP(...)``: the same arguments (object points
(N, 3), (N, 1, 3) or (1, N, 3); image points (N, 2), (N, 1, 2) or (1, N, 2); float32 or float64;
a 3x3 camera matrix; ``distCoeffs`` None/empty or 4, 5, 8, 12 or 14 coefficients in OpenCV's
order, every one of them used: rational, thin-prism and tilted-sensor terms included) give the
same return values: ``(retval, rvec, tvec)`` with (3, 1) float64 Rodrigues vectors, the pose
``x_cam = R(rvec) X + tvec``.

Which optimum is returned (``flags``):

* ``SOLVEPNP_ITERATIVE`` (0, OpenCV's default): the certified global optimum of the object-space
  error (Eq. 1, through the undistorted bearings) refined by Levenberg-Marquardt on the
  reprojection error in pixels, through the full distortion model: the optimum OpenCV's
  ITERATIVE aims at, started from a certified pose rather than from DLT/EPnP/homography. The
  certificate belongs to the start (the object-space optimum), not to the refined pose. With
  ``useExtrinsicGuess=True`` LM also runs from the given ``rvec``/``tvec`` and the pose with the
  lower reprojection error is returned.
* any other OpenCV flag (EPNP, P3P, AP3P, IPPE, IPPE_SQUARE, SQPNP, DLS, UPNP: every OpenCV
  version's values 1..8) or ``SOLVEPNP_CERTIFIED``: the certified global optimum of the
  object-space error itself (what SQPnP also minimises), no refinement. ``useExtrinsicGuess``
  is not needed by a global solver and is ignored for these flags.

The certificate (a :class:`sospnp.PnPResult`, or a :class:`sospnp.RefinedResult` for ITERATIVE)
of the last call in this thread is :func:`last_result`; ``return_result=True`` appends it to the
returned tuple instead.

Differences from OpenCV: n >= 3 points suffice for every flag (OpenCV's P3P wants 4, IPPE a
plane); failure to solve is a ValueError/TypeError naming the argument (OpenCV: cv2.error);
``solvePnPGeneric`` returns the certified optimum first, then the other local minima found
(e.g. the mirror pose of a planar target, as IPPE does).
"""

from __future__ import annotations

import threading

import numpy as np

from .camera import Camera

SOLVEPNP_ITERATIVE = 0
SOLVEPNP_CERTIFIED = 100  # sospnp's own: the certified object-space optimum
_OPENCV_FLAGS = range(0, 9)  # every OpenCV 4.x / 5.x SOLVEPNP_* value

__all__ = ["solvePnP", "solvePnPGeneric", "solvePnPRansac", "last_result", "SOLVEPNP_ITERATIVE",
           "SOLVEPNP_CERTIFIED", "rodrigues"]

_local = threading.local()


def last_result():
    """The sospnp result behind the last ``sospnp.cv`` call in this thread (None before any):
    ``certified``, ``lower_bound``, ``gap``, ``status``, ``cost``, ``solutions``, ... (a
    :class:`sospnp.PnPResult`; :class:`sospnp.RefinedResult` for ITERATIVE;
    :class:`sospnp.RansacResult` for solvePnPRansac)."""
    return getattr(_local, "result", None)


# -- conversions ----------------------------------------------------------------------------


def rodrigues(R) -> np.ndarray:
    """Rotation matrix -> (3, 1) Rodrigues vector (as cv2.Rodrigues), accurate near pi."""
    R = np.asarray(R, dtype=np.float64)
    c = (np.trace(R) - 1.0) / 2.0
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    s = np.linalg.norm(w)
    th = np.arctan2(s, c)
    if s < 1e-7 and c > 0:
        return (w * (1.0 + th * th / 6.0)).reshape(3, 1)
    if c < -0.99:  # near pi: the axis from the symmetric part
        B = (R + R.T) / 2.0 - c * np.eye(3)
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / np.sqrt(max(B[k, k], 1e-300))
        if axis @ w < 0:
            axis = -axis
        return (th * axis / np.linalg.norm(axis)).reshape(3, 1)
    return (w * th / s).reshape(3, 1)


def _rotation(rvec) -> np.ndarray:
    r = np.asarray(rvec, dtype=np.float64).reshape(3)
    th = np.linalg.norm(r)
    if th < 1e-12:
        Kx = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        return np.eye(3) + Kx
    k = r / th
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * (Kx @ Kx)


def _points(a, name: str, d: int) -> np.ndarray:
    """OpenCV's layouts: (N, d), (N, 1, d), (1, N, d) (and a flat (d,) for N = 1)."""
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
        raise ValueError(f"{name}: expected shape (N, {d}), (N, 1, {d}) or (1, N, {d}), "
                         f"got {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


def _camera(cameraMatrix, distCoeffs) -> Camera:
    K = np.asarray(cameraMatrix)
    if K.dtype.kind not in "fiu" or K.dtype == np.bool_:
        raise TypeError(f"cameraMatrix: expected a 3x3 float array, got dtype {K.dtype}")
    if K.shape != (3, 3):
        raise ValueError(f"cameraMatrix: expected a 3x3 camera matrix, got shape {K.shape}")
    if distCoeffs is None:
        return Camera.from_K(K)
    d = np.asarray(distCoeffs)
    if d.dtype.kind not in "fiu" or d.dtype == np.bool_:
        raise TypeError(f"distCoeffs: expected float numbers, got dtype {d.dtype}")
    d = d.astype(np.float64).ravel()
    if d.size == 0:
        return Camera.from_K(K)
    if d.size not in (4, 5, 8, 12, 14):
        raise ValueError("distCoeffs: expected 4, 5, 8, 12 or 14 coefficients (OpenCV's k1, k2, "
                         f"p1, p2[, k3[, k4, k5, k6[, s1..s4[, tauX, tauY]]]]), got {d.size}")
    return Camera.from_K(K, dist=d)


def _flag(flags) -> bool:
    """True: refine on reprojection error (ITERATIVE); False: the certified object-space pose."""
    if isinstance(flags, bool) or not isinstance(flags, (int, np.integer)):
        raise TypeError(f"flags: expected an int (a SOLVEPNP_* value), got {type(flags).__name__}")
    f = int(flags)
    if f != SOLVEPNP_CERTIFIED and f not in _OPENCV_FLAGS:
        raise ValueError(f"flags: unknown SOLVEPNP_* value {f}")
    return f == SOLVEPNP_ITERATIVE


def _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs):
    X = _points(objectPoints, "objectPoints", 3)
    x = _points(imagePoints, "imagePoints", 2)
    if X.shape[0] != x.shape[0]:
        raise ValueError(f"imagePoints: expected {X.shape[0]} points (one per object point), "
                         f"got {x.shape[0]}")
    if X.shape[0] < 3:
        raise ValueError(f"objectPoints: need at least 3 points, got {X.shape[0]}")
    return X, x, _camera(cameraMatrix, distCoeffs)


def _out(value, buf):
    """A (3, 1) float64 result, written into ``buf`` when it is one (as cv2 does)."""
    v = np.asarray(value, dtype=np.float64).reshape(3, 1)
    if isinstance(buf, np.ndarray) and buf.dtype == np.float64 and buf.size == 3 \
            and buf.flags.writeable:
        buf.reshape(-1)[:] = v.ravel()
        if buf.shape == (3, 1):
            return buf
    return v.copy()


def _rms(X, x, cam, R, t) -> float:
    """OpenCV's reprojection error: ||projected - observed||_2 / sqrt(2 N)."""
    px = cam.project(X @ R.T + t)
    return float(np.linalg.norm(px - x) / np.sqrt(2 * len(x)))


def _solve(X, x, cam, refine, guess=None):
    from . import refine_pose, solve_pnp

    res = solve_pnp(X, x, camera=cam, refine="lm" if refine else None)
    R, t = np.asarray(res.R), np.asarray(res.t).reshape(3)
    if refine and guess is not None:
        g = refine_pose(X, x, cam, _rotation(guess[0]), np.asarray(guess[1], float).reshape(3))
        if g.rms < res.reprojection_rms:
            R, t = np.asarray(g.R), np.asarray(g.t).reshape(3)
    return res, R, t


# -- the drop-ins -----------------------------------------------------------------------------


def solvePnP(objectPoints, imagePoints, cameraMatrix, distCoeffs, rvec=None, tvec=None,
             useExtrinsicGuess=False, flags=SOLVEPNP_ITERATIVE, *, return_result=False):
    """``cv2.solvePnP`` -> ``(retval, rvec, tvec)`` (see the module docstring for ``flags``)."""
    refine = _flag(flags)
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    guess = None
    if useExtrinsicGuess:
        if rvec is None or tvec is None:
            raise ValueError("rvec: useExtrinsicGuess=True needs rvec and tvec")
        guess = (np.asarray(rvec, float).reshape(3), np.asarray(tvec, float).reshape(3))
    res, R, t = _solve(X, x, cam, refine, guess)
    _local.result = res
    out = (bool(np.isfinite(t).all()), _out(rodrigues(R), rvec), _out(t, tvec))
    return out + (res,) if return_result else out


def solvePnPGeneric(objectPoints, imagePoints, cameraMatrix, distCoeffs, rvecs=None, tvecs=None,
                    useExtrinsicGuess=False, flags=SOLVEPNP_ITERATIVE, rvec=None, tvec=None,
                    reprojectionError=None, *, return_result=False):
    """``cv2.solvePnPGeneric`` -> ``(n, rvecs, tvecs, reprojectionError)``: tuples of (3, 1)
    float64 vectors and an (n, 1) float64 array of OpenCV's RMS reprojection errors.

    ITERATIVE: one pose (as OpenCV). Other flags: the certified optimum first, then the other
    local minima of the object-space error found by the solver (sorted by that error)."""
    refine = _flag(flags)
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    guess = None
    if useExtrinsicGuess:
        if rvec is None or tvec is None:
            raise ValueError("rvec: useExtrinsicGuess=True needs rvec and tvec")
        guess = (np.asarray(rvec, float).reshape(3), np.asarray(tvec, float).reshape(3))
    res, R, t = _solve(X, x, cam, refine, guess)
    _local.result = res
    poses = [(R, t)]
    if not refine:
        for s in list(res.solutions)[1:]:
            poses.append((np.asarray(s.R), np.asarray(s.t).reshape(3)))
    rv = tuple(rodrigues(P[0]) for P in poses)
    tv = tuple(np.asarray(P[1], dtype=np.float64).reshape(3, 1).copy() for P in poses)
    err = np.array([[_rms(X, x, cam, P[0], P[1])] for P in poses], dtype=np.float64)
    out = (len(poses), rv, tv, err)
    return out + (res,) if return_result else out


def solvePnPRansac(objectPoints, imagePoints, cameraMatrix, distCoeffs, rvec=None, tvec=None,
                   useExtrinsicGuess=False, iterationsCount=100, reprojectionError=8.0,
                   confidence=0.99, inliers=None, flags=SOLVEPNP_ITERATIVE, *,
                   return_result=False, seed=0, min_inliers=None):
    """``cv2.solvePnPRansac`` -> ``(retval, rvec, tvec, inliers)``, inliers an (k, 1) int32 array
    of indices (None when no pose is found, as OpenCV).

    LO-RANSAC (:func:`sospnp.estimate_pose_ransac`): P3P hypotheses, inliers within
    ``reprojectionError`` pixels, each new best set re-solved by the certified solver, at most
    ``iterationsCount`` samples (adaptive stop at ``confidence``; ``seed``: deterministic). The
    final pose is the certified optimum on the inliers, refined by LM on reprojection error for
    ITERATIVE. ``useExtrinsicGuess`` is ignored (the hypotheses need no guess).

    ``retval`` is False, as OpenCV's on such data, when no pose has ``min_inliers`` inliers
    (default: 6, or all points when fewer, at least 4; OpenCV's own RANSAC needs its 5-point
    sample to be inliers) or all the inliers' 3D points but one lie on a line;
    ``return_result=True`` also returns the :class:`sospnp.RansacResult`, whose ``reason``
    says why (docs/ransac.md)."""
    from . import estimate_pose_ransac

    refine = _flag(flags)
    X, x, cam = _inputs(objectPoints, imagePoints, cameraMatrix, distCoeffs)
    if isinstance(iterationsCount, bool) or int(iterationsCount) < 1:
        raise ValueError(f"iterationsCount: expected an integer >= 1, got {iterationsCount!r}")
    res = estimate_pose_ransac(X, x, cam, threshold_px=float(reprojectionError),
                               confidence=float(confidence),
                               max_iterations=int(iterationsCount), seed=seed,
                               refine="lm" if refine else None, min_inliers=min_inliers)
    _local.result = res
    ok = bool(res.success)
    if not ok:
        out = (False, _out(np.zeros(3), rvec), _out(np.zeros(3), tvec), None)
    else:
        idx = np.flatnonzero(res.inliers).astype(np.int32).reshape(-1, 1)
        out = (True, _out(rodrigues(res.R), rvec), _out(np.asarray(res.t).reshape(3), tvec), idx)
    return out + (res,) if return_result else out
