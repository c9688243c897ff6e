"""Argument checks shared by the Python entry points: shapes, dtypes, clear messages.

The single solve (``sospnp._core.solve``) takes arrays that are already C-contiguous float64 of
the right shape as they are and calls :func:`as_rows`, :func:`as_vector` and
:func:`as_camera_matrix` only for anything else, so these functions are the one place where an
argument is converted or rejected by name. Values (NaN, counts, the camera matrix) are checked
once, in C++ (``InvalidInput`` arrives as ``ValueError``).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

METHODS = ("auto", "relaxation", "slices", "lasserre")
FORMULATIONS = ("image", "moment")


def _real_array(a, name: str) -> np.ndarray:
    if not isinstance(a, np.ndarray):
        try:
            a = np.asarray(a)
        except Exception as exc:  # ragged lists and the like
            raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    return a


def as_rows(a, name: str, cols: int) -> np.ndarray:
    """Any array-like of real numbers with shape (n, cols) -> C-contiguous float64."""
    a = _real_array(a, name)
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (n, {cols}), got {a.shape}")
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.float64)
    return a


def as_vector(a, name: str, n: int) -> np.ndarray:
    """Array-like of n real numbers -> C-contiguous float64 (values are checked in C++)."""
    a = _real_array(a, name)
    if a.ndim != 1 or a.shape[0] != n:
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


def as_camera_matrix(K, name: str = "K") -> np.ndarray:
    """A 3x3 real array -> C-contiguous float64. What makes it a camera matrix (finite,
    upper-triangular, positive focal lengths) is checked in C++ (``check_camera_matrix``)."""
    K = _real_array(K, name)
    if K.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 camera matrix, got shape {K.shape}")
    if K.dtype != np.float64 or not K.flags.c_contiguous:
        K = np.ascontiguousarray(K, dtype=np.float64)
    return K


def as_rotation(R, name: str = "R") -> np.ndarray:
    """A 3x3 finite real array (a rotation matrix; orthogonality is the caller's) -> float64."""
    R = _real_array(R, name)
    if R.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 rotation matrix, got shape {R.shape}")
    R = np.ascontiguousarray(R, dtype=np.float64)
    if not np.isfinite(R).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return R


def as_translation(t, name: str = "t") -> np.ndarray:
    """A translation given as (3,), (3, 1) or (1, 3) -> (3,) finite float64."""
    a = _real_array(t, name)
    if a.size != 3 or a.ndim > 2 or (a.ndim == 2 and 1 not in a.shape):
        raise ValueError(f"{name}: expected a translation of shape (3,), got {a.shape}")
    a = np.ascontiguousarray(a, dtype=np.float64).reshape(3)
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return a


def check_method(method) -> str:
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    return method


def check_count(value, name: str, minimum: int, allow_none: bool = False) -> int:
    """An integer >= minimum (bools and floats refused); None -> 0 where allowed."""
    if value is None and allow_none:
        return 0
    if type(value) is not int and (isinstance(value, (bool, np.bool_))  # int: the fast path
                                   or not isinstance(value, numbers.Integral)):
        raise TypeError(f"{name}: expected an integer, got {value!r}")
    value = int(value)
    if value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if value > 2**31 - 1:
        raise ValueError(f"{name}: expected an integer < 2**31, got {value!r}")
    return value


def check_bool(value, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}: expected a bool, got {type(value).__name__}")
    return bool(value)


def check_real(value, name: str, *, positive: bool = False, lo: float | None = None,
               hi: float | None = None) -> float:
    """A finite real number (bools refused), optionally > 0 or in the open interval (lo, hi)."""
    t = type(value)  # float and int: the fast path (the ABC checks cost ~0.3 us)
    if t is not float and t is not int and (isinstance(value, (bool, np.bool_))
                                            or not isinstance(value, numbers.Real)):
        raise TypeError(f"{name}: expected a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    if positive and not v > 0:
        raise ValueError(f"{name}: must be positive, got {value!r}")
    if lo is not None and hi is not None and not lo < v < hi:
        raise ValueError(f"{name}: must be in ({lo:g}, {hi:g}), got {value!r}")
    return v


def check_seed(value, name: str = "seed") -> int:
    """A random seed: an integer in [0, 2**64) (bools, floats and strings refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {value!r}")
    if not 0 <= value < 2**64:
        raise ValueError(f"{name}: expected an integer in [0, 2**64), got {value!r}")
    return int(value)
