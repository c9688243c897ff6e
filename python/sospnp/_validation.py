"""Argument checks shared by the Python entry points: shapes, dtypes, clear messages."""

from __future__ import annotations

import numpy as np

METHODS = ("auto", "relaxation", "slices", "lasserre")


def as_rows(a, name: str, cols: int) -> np.ndarray:
    """Any array-like of real numbers with shape (n, cols) -> C-contiguous float64."""
    if not isinstance(a, np.ndarray):
        try:
            a = np.asarray(a)
        except Exception as exc:  # ragged lists and the like
            raise TypeError(f"{name}: cannot be converted to an array ({exc})") from None
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (n, {cols}), got {a.shape}")
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.float64)
    return a


def as_vector(a, name: str, n: int) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if a.ndim != 1 or a.shape[0] != n:
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if not np.isfinite(a).all() or (a < 0).any():
        raise ValueError(f"{name}: must be finite and non-negative")
    return a


def as_camera_matrix(K, check_finite: bool = True) -> np.ndarray:
    """check_finite=False where the C++ side checks it anyway (same message), to save the
    microsecond of a numpy reduction on the single-solve path."""
    K = np.asarray(K)
    if K.dtype.kind not in "fiu" or K.dtype == np.bool_:
        raise TypeError(f"K: expected real numbers, got dtype {K.dtype}")
    if K.shape != (3, 3):
        raise ValueError(f"K: expected a 3x3 camera matrix, got shape {K.shape}")
    if K.dtype != np.float64 or not K.flags.c_contiguous:
        K = np.ascontiguousarray(K, dtype=np.float64)
    if check_finite and not np.isfinite(K).all():
        raise ValueError("K: contains NaN or infinite values")
    return K


def check_method(method) -> None:
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")


def check_count(value, name: str, minimum: int, allow_none: bool = False) -> int:
    if value is None and allow_none:
        return 0
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)
