"""Scale-out with Dask (optional extra: ``pip install "sospnp[dask]"``).

Each partition is solved by one native :func:`sospnp.solve_pnp_batch` call (all cores of the
worker, GIL released), so the per-problem Python overhead is zero.

* :func:`solve_dataframe`: a Dask DataFrame with one row per correspondence and a problem id
  column -> a Dask DataFrame with one row per problem (pose, certificate, status).
* :func:`solve_bag`: a Dask Bag of problems (dicts with ``points3d`` and ``points2d`` + ``K``,
  or ``bearings``) -> a Dask Bag of result dicts, in the same order.

Run on a real cluster by connecting a ``dask.distributed.Client`` to its scheduler before calling
these (``Client("tcp://scheduler:8786")``); every worker needs sospnp installed.
"""

from __future__ import annotations

try:
    import dask  # noqa: F401
    import pandas as pd
except ImportError as exc:  # the optional extra is not installed
    raise ModuleNotFoundError(
        f"sospnp.dask needs Dask and pandas ({exc}); install them with: "
        'pip install "sospnp[dask]"', name=exc.name) from exc

import numpy as np

from .batch import RESULT_COLUMNS, STATUS_NAMES, solve_pnp_batch


def solve_partition(df: pd.DataFrame, *, K=None, problem_col="problem", point_cols=("X", "Y", "Z"),
                    image_cols=("u", "v"), bearing_cols=None, method="auto",
                    num_threads=None) -> pd.DataFrame:
    """Solve every problem of one pandas partition (rows of a problem need not be contiguous)."""
    if len(df) == 0:
        return _empty_result()
    df = df.sort_values(problem_col, kind="stable")
    ids, starts = np.unique(df[problem_col].to_numpy(), return_index=True)
    offsets = np.append(starts, len(df)).astype(np.int64)
    X = df[list(point_cols)].to_numpy(dtype=np.float64)
    if bearing_cols is not None:
        res = solve_pnp_batch(X, offsets=offsets,
                              bearings=df[list(bearing_cols)].to_numpy(np.float64),
                              method=method, num_threads=num_threads)
    else:
        res = solve_pnp_batch(X, df[list(image_cols)].to_numpy(np.float64), offsets, K,
                              method=method, num_threads=num_threads)
    return _typed(res.to_frame(ids))


def _column_dtype(c: str):
    # status: the names as pandas' own string dtype ("str" in pandas 3, object before), the
    # dtype pandas gives the names in every partition: Parquet gets a string column (an object
    # column in the meta made dask.to_parquet fail on its placeholder values).
    return (bool if c == "certified" else str if c == "status"
            else "int32" if c == "iterations" else "float64")


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    """The result frame with the dtypes of the meta (every partition the same)."""
    return frame.astype({c: _column_dtype(c) for c in RESULT_COLUMNS})


def _empty_result() -> pd.DataFrame:
    meta = {"problem": pd.Series(dtype="int64")}
    for c in RESULT_COLUMNS:
        meta[c] = pd.Series(dtype=_column_dtype(c))
    return pd.DataFrame(meta)


def solve_dataframe(ddf, *, K=None, problem_col="problem", point_cols=("X", "Y", "Z"),
                    image_cols=("u", "v"), bearing_cols=None, method="auto", num_threads=None,
                    shuffle=True):
    """One row per problem from a Dask DataFrame of correspondences.

    ``shuffle=True`` first moves all rows of each problem into one partition (skip it when the
    data is already partitioned by problem). K: one 3x3 camera matrix shared by all problems.
    """
    if shuffle:
        ddf = ddf.shuffle(on=problem_col)
    meta = _empty_result()
    meta["problem"] = meta["problem"].astype(ddf[problem_col].dtype)
    return ddf.map_partitions(solve_partition, K=K, problem_col=problem_col, point_cols=point_cols,
                              image_cols=image_cols, bearing_cols=bearing_cols, method=method,
                              num_threads=num_threads, meta=meta)


def _solve_bag_partition(problems, method, num_threads):
    problems = list(problems)
    if not problems:
        return []
    X = np.concatenate([np.asarray(p["points3d"], dtype=np.float64) for p in problems])
    offsets = np.cumsum([0] + [len(p["points3d"]) for p in problems]).astype(np.int64)
    if all("bearings" in p for p in problems):
        U = np.concatenate([np.asarray(p["bearings"], dtype=np.float64) for p in problems])
        res = solve_pnp_batch(X, offsets=offsets, bearings=U, method=method,
                              num_threads=num_threads)
    else:
        x = np.concatenate([np.asarray(p["points2d"], dtype=np.float64) for p in problems])
        K = np.stack([np.asarray(p["K"], dtype=np.float64) for p in problems])
        res = solve_pnp_batch(X, x, offsets, K, method=method, num_threads=num_threads)
    return [
        {"R": res.R[i], "t": res.t[i], "q": res.q[i], "cost": float(res.cost[i]),
         "lower_bound": float(res.lower_bound[i]), "gap": float(res.gap[i]),
         "certified": bool(res.certified[i]), "status": STATUS_NAMES[res.status[i]]}
        for i in range(len(problems))
    ]


def solve_bag(bag, *, method="auto", num_threads=None):
    """A Dask Bag of problem dicts -> a Dask Bag of result dicts (same order)."""
    return bag.map_partitions(_solve_bag_partition, method, num_threads)
