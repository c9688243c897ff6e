"""Many PnP problems in one call: ragged CSR-style input, a native thread pool, plain arrays out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core
from ._validation import as_rows, check_batch_K, check_num_threads
from ._validation import check_offsets as _offsets
from .options import SolveOptions, native_options

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: Status names indexed by the integer codes in :attr:`BatchResult.status`.
STATUS_NAMES: tuple[str, ...] = tuple(_core.status_names())

#: Columns of :meth:`BatchResult.to_frame` after ``problem``.
RESULT_COLUMNS = [f"R{a}{b}" for a in range(3) for b in range(3)] + [
    "t0",
    "t1",
    "t2",
    "qw",
    "qx",
    "qy",
    "qz",
    "cost",
    "lower_bound",
    "gap",
    "certified",
    "status",
    "iterations",
]


@dataclass(repr=False)
class BatchResult:
    """Results of :func:`solve_pnp_batch`, one row per problem (plain numpy arrays: they pickle
    and cross process boundaries). ``status`` holds integer codes; see :data:`STATUS_NAMES`."""

    R: np.ndarray  # (m, 3, 3)
    t: np.ndarray  # (m, 3)
    q: np.ndarray  # (m, 4), (w, x, y, z)
    cost: np.ndarray  # (m,)
    lower_bound: np.ndarray  # (m,)
    gap: np.ndarray  # (m,)
    certified: np.ndarray  # (m,) bool
    status: np.ndarray  # (m,) int8
    iterations: np.ndarray  # (m,) int32

    def __len__(self) -> int:
        return len(self.cost)

    def __repr__(self) -> str:
        """Shapes and a status summary, not the arrays (a repr of 50 problems was 20,000
        characters): ``BatchResult(3 problems: certified 2, degenerate 1; R (3, 3, 3), ...)``."""
        counts = ", ".join(f"{name} {k}" for name, k in sorted(self.status_counts().items()))
        shapes = ", ".join(
            f"{f} {tuple(np.shape(getattr(self, f)))}" for f in self.__dataclass_fields__
        )
        m = len(self)
        return (
            f"BatchResult({m} problem{'s' if m != 1 else ''}"
            f"{': ' + counts if counts else ''}; {shapes})"
        )

    @property
    def status_names(self) -> list[str]:
        return [STATUS_NAMES[s] for s in self.status]

    def status_counts(self) -> dict[str, int]:
        codes, counts = np.unique(self.status, return_counts=True)
        return {STATUS_NAMES[c]: int(k) for c, k in zip(codes, counts)}

    def to_frame(self, problem_ids: ArrayLike | None = None) -> Any:
        """A pandas DataFrame, one row per problem (needs pandas)."""
        import pandas as pd

        m = len(self)
        cols = {"problem": np.arange(m) if problem_ids is None else np.asarray(problem_ids)}
        R = self.R.reshape(m, 9)
        for k, name in enumerate(RESULT_COLUMNS[:9]):
            cols[name] = R[:, k]
        for k in range(3):
            cols[f"t{k}"] = self.t[:, k]
        for k, name in enumerate(("qw", "qx", "qy", "qz")):
            cols[name] = self.q[:, k]
        cols.update(
            cost=self.cost,
            lower_bound=self.lower_bound,
            gap=self.gap,
            certified=self.certified,
            status=np.array(STATUS_NAMES, dtype=object)[self.status],
            iterations=self.iterations,
        )
        return pd.DataFrame(cols)

    @classmethod
    def concatenate(cls, parts: list[BatchResult]) -> BatchResult:
        return cls(
            **{f: np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__}
        )


def solve_pnp_batch(
    points3d: ArrayLike,
    points2d: ArrayLike | None = None,
    offsets: ArrayLike | None = None,
    K: ArrayLike | None = None,
    *,
    bearings: ArrayLike | None = None,
    options: SolveOptions | None = None,
    method: str = "auto",
    num_threads: int | None = None,
) -> BatchResult:
    """Solve m PnP problems given as flat arrays: problem i is rows ``offsets[i]:offsets[i+1]``.

    ``points3d`` (N, 3) and either ``points2d`` (N, 2) with ``K`` (one (3, 3) matrix or one per
    problem, (m, 3, 3); each a pinhole camera matrix, checked as in :func:`solve_pnp`, before
    any solve: a bad K raises ValueError naming it), or ``bearings`` (N, 3). ``method`` or
    ``options`` (a :class:`SolveOptions`, as in :func:`solve_pnp`); ``num_threads``: threads
    over problems (None: ``options.num_threads``, or all cores); each problem runs on one. The
    GIL is released for the whole batch. A problem that fails (fewer than 3 points, NaN, ...)
    gets its status code (``invalid_input``, ``degenerate``, ...) and NaN pose; the others are
    unaffected.
    """
    opts = native_options(options, method)
    if options is not None and num_threads is None:
        num_threads = options.num_threads
    threads = check_num_threads(num_threads)
    X = as_rows(points3d, "points3d", 3)
    if offsets is None:
        raise ValueError("offsets: required (m + 1 row offsets, CSR style)")
    o = _offsets(offsets, X.shape[0])
    m = o.shape[0] - 1
    if bearings is not None:
        if points2d is not None or K is not None:
            raise ValueError("bearings: give either bearings or points2d with K, not both")
        obs = as_rows(bearings, "bearings", 3)
        Ks = None
    else:
        if points2d is None:
            raise ValueError("points2d: give points2d with K, or bearings")
        obs = as_rows(points2d, "points2d", 2)
        Ks = check_batch_K(K, m)
    if obs.shape[0] != X.shape[0]:
        name = "bearings" if bearings is not None else "points2d"
        raise ValueError(
            f"{name}: expected {X.shape[0]} rows (one per 3D point), got {obs.shape[0]}"
        )
    d = _core.solve_batch(X, obs, o, Ks, opts, threads)
    d["certified"] = d["certified"].astype(bool)
    return BatchResult(**d)
