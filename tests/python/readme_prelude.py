"""The names README.md's examples take as given, for tests/python/test_readme.py.

The README's ```python blocks run one after another in one namespace that starts as
``from readme_prelude import *``, in a temporary folder holding ``matches/*.parquet`` (see
:func:`write_matches`); mypy checks them with the same prelude. A README example that needs
another given name (an image, a COLMAP model, ...) adds it here, typed, with seeded data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import sospnp

# One synthetic scene: 20 points in front of a pinhole camera, 0.5 px noise.
K: np.ndarray = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
_rng = np.random.default_rng(2026)
_a = 0.3
R_true: np.ndarray = np.array([[np.cos(_a), 0.0, np.sin(_a)], [0.0, 1.0, 0.0],
                               [-np.sin(_a), 0.0, np.cos(_a)]])
t_true: np.ndarray = np.array([0.1, -0.2, 0.4])


def scene(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points3d (n, 3), pixels (n, 2), unit bearings (n, 3)) at the pose (R_true, t_true)."""
    Xc = np.c_[rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(4.0, 8.0, n)]
    X = (Xc - t_true) @ R_true  # x_cam = R X + t
    px = Xc[:, :2] / Xc[:, 2:] * K[0, 0] + K[:2, 2] + rng.normal(0.0, 0.5, (n, 2))
    h = np.c_[(px - K[:2, 2]) / K[0, 0], np.ones(n)]
    return X, px, h / np.linalg.norm(h, axis=1, keepdims=True)


points3d, points2d, U = scene(20, _rng)
w: np.ndarray = np.ones(len(points3d))  # per-point weights
offsets: np.ndarray = np.array([0, len(points3d)])  # one problem in a batch
# OpenCV distortion coefficients (small barrel distortion) for the camera examples
k1, k2, p1, p2, k3 = -0.05, 0.01, 0.0, 0.0, 0.0

MATCHES_PROBLEMS = 24


def write_matches(folder: str | Path = "matches", m: int = MATCHES_PROBLEMS, seed: int = 7):
    """``folder/part-{0,1}.parquet``: m problems of 8-30 correspondences, one row each, columns
    problem, X, Y, Z, u, v (pixels for K). Returns the problems as (points3d, pixels)."""
    import pandas as pd

    rng = np.random.default_rng(seed)
    problems, frames = [], []
    for i in range(m):
        X, px, _ = scene(int(rng.integers(8, 31)), rng)
        problems.append((X, px))
        frames.append(pd.DataFrame({"problem": i, "X": X[:, 0], "Y": X[:, 1], "Z": X[:, 2],
                                    "u": px[:, 0], "v": px[:, 1]}))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    half = m // 2
    pd.concat(frames[:half], ignore_index=True).to_parquet(folder / "part-0.parquet")
    pd.concat(frames[half:], ignore_index=True).to_parquet(folder / "part-1.parquet")
    return problems


__all__ = ["K", "R_true", "t_true", "points3d", "points2d", "U", "w", "offsets", "k1", "k2",
           "p1", "p2", "k3", "np", "sospnp"]
