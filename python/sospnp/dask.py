"""Scale-out with Dask (optional extra: ``pip install "sospnp[dask]"``).

Each partition is solved by one native :func:`sospnp.solve_pnp_batch` call (all cores of the
worker, GIL released), so the per-problem Python overhead is zero.

* :func:`solve_dataframe`: a Dask DataFrame with one row per correspondence and a problem id
  column -> a Dask DataFrame with one row per problem (pose, certificate, status), indexed by
  the problem id, in problem order.
* :func:`solve_bag`: a Dask Bag of problems (dicts with ``points3d`` and ``points2d`` + ``K``,
  or ``bearings``) -> a Dask Bag of result dicts, in the same order.

Run on a real cluster by connecting a ``dask.distributed.Client`` to its scheduler before calling
these (``Client("tcp://scheduler:8786")``); every worker needs sospnp installed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

try:
    import dask  # noqa: F401
    import pandas as pd
except ImportError as exc:  # the optional extra is not installed
    raise ModuleNotFoundError(
        f'sospnp.dask needs Dask and pandas ({exc}); install them with: pip install "sospnp[dask]"',
        name=exc.name,
    ) from exc

import numpy as np

from .batch import RESULT_COLUMNS, STATUS_NAMES, solve_pnp_batch

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def _problem_keys(df: pd.DataFrame, problem_col: str) -> np.ndarray:
    """The problem id of every row: the column, or the index of that name (after set_index)."""
    if problem_col in df.columns:
        return df[problem_col].to_numpy()
    if df.index.name == problem_col:
        return df.index.to_numpy()
    raise ValueError(
        f"problem_col: no column or index named {problem_col!r} (columns: {list(df.columns)})"
    )


def solve_partition(
    df: pd.DataFrame,
    *, K: ArrayLike | None = None, problem_col: str = "problem",
    point_cols: Sequence[str] = ("X", "Y", "Z"), image_cols: Sequence[str] = ("u", "v"),
    bearing_cols: Sequence[str] | None = None, method: str = "auto",
    num_threads: int | None = None,
) -> pd.DataFrame:  # fmt: skip
    """Solve every problem of one pandas partition (rows of a problem need not be contiguous):
    one row per problem, indexed by the problem id (index name ``problem_col``), in id order."""
    if len(df) == 0:
        return _empty_result(problem_col)
    keys = _problem_keys(df, problem_col)
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    df = df.iloc[order]
    ids, starts = np.unique(keys, return_index=True)
    offsets = np.append(starts, len(df)).astype(np.int64)
    X = df[list(point_cols)].to_numpy(dtype=np.float64)
    if bearing_cols is not None:
        res = solve_pnp_batch(
            X,
            offsets=offsets,
            bearings=df[list(bearing_cols)].to_numpy(np.float64),
            method=method,
            num_threads=num_threads,
        )
    else:
        res = solve_pnp_batch(
            X,
            df[list(image_cols)].to_numpy(np.float64),
            offsets,
            K,
            method=method,
            num_threads=num_threads,
        )
    frame = _typed(res.to_frame(ids)).set_index("problem")
    frame.index.name = problem_col
    return frame


def _column_dtype(c: str):
    # status: the names as pandas' own string dtype ("str" in pandas 3, object before), the
    # dtype pandas gives the names in every partition: Parquet gets a string column (an object
    # column in the meta made dask.to_parquet fail on its placeholder values).
    return (
        bool
        if c == "certified"
        else str
        if c == "status"
        else "int32"
        if c == "iterations"
        else "float64"
    )


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    """The result frame with the dtypes of the meta (every partition the same)."""
    return frame.astype({c: _column_dtype(c) for c in RESULT_COLUMNS})


def _empty_result(problem_col: str = "problem", id_dtype="int64") -> pd.DataFrame:
    meta = {c: pd.Series(dtype=_column_dtype(c)) for c in RESULT_COLUMNS}
    return pd.DataFrame(meta, index=pd.Index([], dtype=id_dtype, name=problem_col))


def solve_dataframe(
    ddf: Any,
    *, K: ArrayLike | None = None, problem_col: str = "problem",
    point_cols: Sequence[str] = ("X", "Y", "Z"), image_cols: Sequence[str] = ("u", "v"),
    bearing_cols: Sequence[str] | None = None, method: str = "auto",
    num_threads: int | None = None, shuffle: bool = True,
) -> Any:  # fmt: skip
    """One row per problem from a Dask DataFrame of correspondences, indexed by the problem id.

    The result's index is the problem id (named ``problem_col``; ``poses.loc[17]`` is problem
    17), the columns R00..R22, t0..t2, qw..qz, cost, lower_bound, gap, certified, status,
    iterations. ``to_parquet`` writes the id as the column ``problem_col`` (no extra index
    column) and ``pd.read_parquet`` gives it back as the index. ``shuffle=True`` sorts the rows
    by problem first (``set_index``: every problem in one partition, partitions in id order, so
    the result is in problem order with known divisions). ``shuffle=False`` skips that when the
    data is already partitioned by problem: each partition's rows are then in id order, the
    partitions in their own order. K: one 3x3 camera matrix shared by all problems.
    """
    if problem_col not in ddf.columns:
        raise ValueError(
            f"problem_col: no column {problem_col!r} in the DataFrame (columns: "
            f"{list(ddf.columns)})"
        )
    meta = _empty_result(problem_col, ddf[problem_col].dtype)
    kw = dict(
        K=K,
        problem_col=problem_col,
        point_cols=point_cols,
        image_cols=image_cols,
        bearing_cols=bearing_cols,
        method=method,
        num_threads=num_threads,
        meta=meta,
    )
    if shuffle:
        # Sorted by problem: each output partition has the ids of its input partition, so the
        # input's divisions hold for the output too.
        return ddf.set_index(problem_col).map_partitions(solve_partition, **kw)
    return ddf.map_partitions(solve_partition, clear_divisions=True, **kw)


def _problem_arrays(p, i: int):
    """(points3d, observations, K or None) of one problem dict, or a ValueError naming the key."""
    if not hasattr(p, "keys"):
        raise TypeError(
            f"solve_bag: problem {i} of its partition is a {type(p).__name__}, "
            "expected a dict with 'points3d' and 'points2d' + 'K', or 'bearings'"
        )
    keys = sorted(map(str, p.keys()))
    if "points3d" not in p:
        raise ValueError(
            f"solve_bag: problem {i} of its partition has no 'points3d' (keys: {keys})"
        )
    if "bearings" in p:
        return (
            np.asarray(p["points3d"], dtype=np.float64),
            np.asarray(p["bearings"], dtype=np.float64),
            None,
        )
    missing = [k for k in ("points2d", "K") if k not in p]
    if missing:
        raise ValueError(
            f"solve_bag: problem {i} of its partition has no {missing} (keys: "
            f"{keys}): give 'points2d' with 'K' (the 3x3 camera matrix), or "
            "'bearings'"
        )
    return (
        np.asarray(p["points3d"], dtype=np.float64),
        np.asarray(p["points2d"], dtype=np.float64),
        np.asarray(p["K"], dtype=np.float64),
    )


def _solve_bag_partition(problems, method, num_threads):
    problems = [_problem_arrays(p, i) for i, p in enumerate(problems)]
    out: list[Any] = [None] * len(problems)
    for bearings in (True, False):  # one native call per kind; results back in bag order
        idx = [i for i, p in enumerate(problems) if (p[2] is None) == bearings]
        if not idx:
            continue
        X = np.concatenate([problems[i][0] for i in idx])
        obs = np.concatenate([problems[i][1] for i in idx])
        offsets = np.cumsum([0] + [len(problems[i][0]) for i in idx]).astype(np.int64)
        if bearings:
            res = solve_pnp_batch(
                X, offsets=offsets, bearings=obs, method=method, num_threads=num_threads
            )
        else:
            K = np.stack([problems[i][2] for i in idx])
            res = solve_pnp_batch(X, obs, offsets, K, method=method, num_threads=num_threads)
        for j, i in enumerate(idx):
            out[i] = {
                "R": res.R[j],
                "t": res.t[j],
                "q": res.q[j],
                "cost": float(res.cost[j]),
                "lower_bound": float(res.lower_bound[j]),
                "gap": float(res.gap[j]),
                "certified": bool(res.certified[j]),
                "status": STATUS_NAMES[res.status[j]],
            }
    return out


def solve_bag(bag: Any, *, method: str = "auto", num_threads: int | None = None) -> Any:
    """A Dask Bag of problem dicts -> a Dask Bag of result dicts (same order). A problem is
    ``{"points3d", "points2d", "K"}`` (pixels) or ``{"points3d", "bearings"}``; both kinds may
    be mixed. A dict without them raises ValueError naming the missing keys."""
    return bag.map_partitions(_solve_bag_partition, method, num_threads)
