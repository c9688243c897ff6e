"""solve_pnp_batch: equals the single call bit for bit, any thread count, failures isolated."""

import pickle

import numpy as np
import oracles as O
import pytest
import sospnp


def _problems(seed, m, kinds=("ordinary", "planar", "quasi_singular")):
    rng = np.random.default_rng(seed)
    insts = [
        O.make_instance(
            rng, kinds[i % len(kinds)], int(rng.integers(4, 40)), float(rng.uniform(0, 3))
        )
        for i in range(m)
    ]
    X = np.concatenate([d["points3d"] for d in insts])
    x = np.concatenate([d["points2d"] for d in insts])
    U = np.concatenate([d["bearings"] for d in insts])
    off = np.cumsum([0] + [len(d["points3d"]) for d in insts])
    return insts, X, x, U, off


def test_batch_equals_single_calls_and_oracle():
    insts, X, x, U, off = _problems(1, 60)
    K = insts[0]["K"]
    res = sospnp.solve_pnp_batch(X, x, off, K)
    assert len(res) == 60 and res.R.shape == (60, 3, 3)
    for i, d in enumerate(insts):
        single = sospnp.solve_pnp(d["points3d"], d["points2d"], K)
        assert np.array_equal(res.R[i], single.R) and np.array_equal(res.t[i], single.t)
        assert res.cost[i] == single.cost and res.certified[i] == single.certified
        ref = O.global_min_oracle(d["points3d"], d["bearings"])
        assert res.cost[i] <= ref["cost"] * (1 + 1e-9) + 1e-12 * np.trace(
            O.cost_matrix(d["points3d"], d["bearings"])[0]
        )
    assert res.certified.all()


@pytest.mark.parametrize("threads", [1, 2, 3, 7])
def test_bit_identical_across_thread_counts(threads):
    _, X, _, U, off = _problems(2, 100)
    ref = sospnp.solve_pnp_batch(X, offsets=off, bearings=U, num_threads=1)
    got = sospnp.solve_pnp_batch(X, offsets=off, bearings=U, num_threads=threads)
    for f in ("R", "t", "q", "cost", "lower_bound", "gap", "certified", "status", "iterations"):
        assert np.array_equal(getattr(ref, f), getattr(got, f), equal_nan=True), f


def test_per_problem_K_and_pickle():
    insts, X, x, _, off = _problems(3, 10)
    Ks = np.stack([d["K"] * (1 + 0.1 * i) for i, d in enumerate(insts)])
    Ks[:, 2, 2] = 1
    res = sospnp.solve_pnp_batch(X, x, off, Ks)
    for i, d in enumerate(insts):
        single = sospnp.solve_pnp(d["points3d"], d["points2d"], Ks[i])
        assert np.array_equal(res.R[i], single.R)
    back = pickle.loads(pickle.dumps(res))
    assert np.array_equal(back.R, res.R) and back.status_counts() == res.status_counts()


def test_failing_problem_does_not_stop_batch():
    insts, X, x, U, off = _problems(4, 5)
    X = X.copy()
    X[off[1]] = np.nan  # problem 1 holds a NaN
    # split the original problem 2 so that the new problem 2 has only 2 points (too few)
    off2 = np.concatenate([off[:3], [off[2] + 2], off[3:]])
    res = sospnp.solve_pnp_batch(X, offsets=off2, bearings=U)
    names = res.status_names
    assert names[1] == "invalid_input" and names[2] == "invalid_input"
    assert np.isnan(res.R[1]).all() and not res.certified[1]
    assert names[0] == "certified" and names[5] == "certified" and len(names) == 6
    # all bearings parallel: degenerate, not a crash
    Xd = np.random.default_rng(0).normal(size=(6, 3))
    Ud = np.tile([0.0, 0.0, 1.0], (6, 1))
    r = sospnp.solve_pnp_batch(Xd, offsets=[0, 6], bearings=Ud)
    assert r.status_names == ["degenerate"] and not r.certified[0]


def test_empty_batch():
    res = sospnp.solve_pnp_batch(np.zeros((0, 3)), offsets=[0], bearings=np.zeros((0, 3)))
    assert len(res) == 0


@pytest.mark.parametrize(
    "kwargs,exc,word",
    [
        (dict(offsets=[1, 4]), ValueError, "offsets"),
        (dict(offsets=[0, 3, 2, 4]), ValueError, "offsets"),
        (dict(offsets=[0, 3]), ValueError, "offsets"),
        (dict(offsets=[0.0, 4.0]), TypeError, "offsets"),
        (dict(offsets=[0, 4], num_threads=-1), ValueError, "num_threads"),
        (dict(offsets=[0, 4], method="nope"), ValueError, "method"),
    ],
)
def test_bad_batch_input(kwargs, exc, word):
    X = np.random.default_rng(0).normal(size=(4, 3))
    with pytest.raises(exc, match=word):
        sospnp.solve_pnp_batch(X, bearings=X + [0, 0, 5], **kwargs)


def test_bad_K_shape():
    X = np.random.default_rng(0).normal(size=(8, 3))
    with pytest.raises(ValueError, match="K"):
        sospnp.solve_pnp_batch(X, X[:, :2], [0, 4, 8], np.eye(3)[None].repeat(3, 0))


def test_repr_is_shapes_and_a_status_summary():
    """repr(BatchResult) printed every array (20,015 characters for 50 problems)."""
    insts, X, x, U, off = _problems(3, 50)
    X, U = X.copy(), U.copy()
    X[off[3] : off[4]] = X[off[3]]  # all points and bearings of problem 3 alike
    U[off[3] : off[4]] = U[off[3]]  # problem 3: one point repeated, degenerate
    res = sospnp.solve_pnp_batch(X, offsets=off, bearings=U)
    text = repr(res)
    assert len(text) < 400, len(text)
    counts = res.status_counts()
    assert counts.get("degenerate") == 1 and sum(counts.values()) == 50
    for name, k in counts.items():
        assert f"{name} {k}" in text
    assert text.startswith("BatchResult(50 problems") and "R (50, 3, 3)" in text
    assert repr(
        sospnp.solve_pnp_batch(np.zeros((0, 3)), offsets=[0], bearings=np.zeros((0, 3)))
    ).startswith("BatchResult(0 problems;")
