"""Concurrency and determinism: results are bit-identical however the work is scheduled.

* 8 Python threads (the solve releases the GIL) solving different problems at once give the
  same bits as serial solves;
* the same input solved twice gives the same bits;
* solve_pnp_batch with 1, 2 and 4 native threads gives the same bits;
* method="slices" with num_threads 1, 2 and 3 gives the same bits, also from concurrent
  Python threads (which share the persistent native thread pool, src/parallel/thread_pool.h)
  and in a child process forked after the pool's workers started.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import oracles as O
import pytest

sospnp = pytest.importorskip("sospnp")

FIELDS = (
    "R",
    "t",
    "q",
    "cost",
    "lower_bound",
    "gap",
    "gamma",
    "certified",
    "status",
    "iterations",
    "slice_iterations",
    "n_slices",
    "n_positive_depth",
)


def _bits(res):
    """Every field of a PnPResult as exact bytes (NaN-safe), solutions included."""
    out = []
    for f in FIELDS:
        v = getattr(res, f)
        out.append(np.asarray(v).tobytes() if not isinstance(v, str) else v)
    for s in res.solutions:
        out += [
            np.asarray(s.R).tobytes(),
            np.asarray(s.t).tobytes(),
            np.asarray(s.q).tobytes(),
            np.float64(s.cost).tobytes(),
            s.n_positive_depth,
        ]
    return tuple(out)


def _problems(k=24):
    rng = np.random.default_rng(20240601)
    probs = []
    for i in range(k):
        kind = ("ordinary", "planar", "quasi_singular")[i % 3]
        inst = O.make_instance(rng, kind, int(rng.integers(4, 40)), noise_px=(0.0, 1.0, 5.0)[i % 3])
        probs.append((inst["points3d"], inst["bearings"], ("auto", "relaxation", "slices")[i % 3]))
    return probs


PROBLEMS = _problems()


def _solve(p):
    X, U, method = p
    return sospnp.solve_pnp(X, bearings=U, method=method, n_slices=30, num_threads=1)


def test_threads_match_serial():
    serial = [_bits(_solve(p)) for p in PROBLEMS]
    with ThreadPoolExecutor(max_workers=8) as ex:
        for _ in range(3):
            par = list(ex.map(lambda p: _bits(_solve(p)), PROBLEMS * 2))
            assert par == serial * 2


def test_same_input_same_bits():
    for p in PROBLEMS:
        assert _bits(_solve(p)) == _bits(_solve(p))
    X, U, _ = PROBLEMS[0]
    Xf, Uf = np.asfortranarray(X), U.astype(np.float64)[::1]  # other layouts, same values
    assert _bits(sospnp.solve_pnp(Xf, bearings=Uf)) == _bits(sospnp.solve_pnp(X, bearings=U))


@pytest.mark.parametrize("method", ["auto", "relaxation", "slices"])
def test_batch_thread_counts_identical(method):
    rng = np.random.default_rng(7)
    Xs, Us, offsets = [], [], [0]
    for i in range(100):  # > 2 chunks of 32 so that 2 and 4 threads really share the work
        inst = O.make_instance(rng, ("ordinary", "planar")[i % 2], int(rng.integers(3, 12)), 1.0)
        Xs.append(inst["points3d"])
        Us.append(inst["bearings"])
        offsets.append(offsets[-1] + len(inst["points3d"]))
    X, U = np.vstack(Xs), np.vstack(Us)
    # a few broken problems in the middle
    X[offsets[10]] = np.nan
    U[offsets[20] : offsets[21]] = [0.0, 0.0, 1.0]
    res = [
        sospnp.solve_pnp_batch(X, bearings=U, offsets=offsets, method=method, num_threads=k)
        for k in (1, 2, 4)
    ]
    for r in res[1:]:
        for f in r.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(r, f), getattr(res[0], f), err_msg=f)
            assert getattr(r, f).tobytes() == getattr(res[0], f).tobytes(), f
    assert res[0].status_names[10] == "invalid_input"
    assert res[0].status_names[20] == "degenerate"
    # and each row equals the single-problem solve
    for i in (0, 1, 33, 99):
        s = sospnp.solve_pnp(
            X[offsets[i] : offsets[i + 1]],
            bearings=U[offsets[i] : offsets[i + 1]],
            method=method,
            num_threads=1,
        )
        assert res[0].R[i].tobytes() == np.asarray(s.R).tobytes()
        assert res[0].cost[i] == s.cost


@pytest.mark.parametrize("kind", ["ordinary", "planar", "quasi_singular"])
def test_slices_thread_counts_identical(kind):
    inst = O.make_instance(np.random.default_rng(5), kind, 15, noise_px=2.0)
    out = [
        _bits(
            sospnp.solve_pnp(
                inst["points3d"],
                bearings=inst["bearings"],
                method="slices",
                n_slices=60,
                num_threads=k,
            )
        )
        for k in (1, 2, 3)
    ]
    assert out[0] == out[1] == out[2]


def test_slices_threads_inside_python_threads():
    # native slice threads inside concurrent Python threads
    probs = [(X, U, "slices") for X, U, _ in PROBLEMS[:8]]
    ref = [
        _bits(sospnp.solve_pnp(X, bearings=U, method="slices", n_slices=30, num_threads=1))
        for X, U, _ in probs
    ]
    with ThreadPoolExecutor(max_workers=8) as ex:
        got = list(
            ex.map(
                lambda p: _bits(
                    sospnp.solve_pnp(
                        p[0], bearings=p[1], method="slices", n_slices=30, num_threads=3
                    )
                ),
                probs,
            )
        )
    assert got == ref


def _slices_bits_in_child(X, U, conn):
    conn.send(_bits(sospnp.solve_pnp(X, bearings=U, method="slices", n_slices=60, num_threads=2)))
    conn.close()


@pytest.mark.skipif(sys.platform != "linux", reason="fork start method")
def test_slices_threads_after_fork():
    # The parent's pool workers do not exist in a forked child: slices there must neither hang
    # nor change (the child replaces the inherited pool, src/parallel/thread_pool.cc).
    inst = O.make_instance(np.random.default_rng(11), "ordinary", 12, noise_px=1.0)
    X, U = inst["points3d"], inst["bearings"]
    ref = _bits(sospnp.solve_pnp(X, bearings=U, method="slices", n_slices=60, num_threads=2))
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_slices_bits_in_child, args=(X, U, child))
    proc.start()
    got = parent.recv() if parent.poll(60) else None
    proc.join(10)
    if proc.is_alive():
        proc.kill()
    assert got == ref, "the forked child deadlocked or gave different bits"
