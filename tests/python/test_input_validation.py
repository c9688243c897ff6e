"""Argument checking of sospnp.solve_pnp and acceptance of equivalent layouts."""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest

sospnp = pytest.importorskip("sospnp")

N = 8


@pytest.fixture(scope="module")
def inst():
    return O.make_instance(np.random.default_rng(2024), "ordinary", N, 1.0)


def _raises(names, fn, *args, types=(ValueError, TypeError), **kw):
    """fn(*args, **kw) raises one of `types` whose message names one of `names`."""
    if isinstance(names, str):
        names = (names,)
    with pytest.raises(types) as exc:
        fn(*args, **kw)
    msg = str(exc.value)
    assert any(nm in msg for nm in names), f"message {msg!r} names none of {names}"
    return exc.value


# --------------------------------------------------------------------------- points3d


def test_points3d_bad_shapes(inst):
    x, K = inst["points2d"], inst["K"]
    X = inst["points3d"]
    _raises("points3d", sospnp.solve_pnp, X[:, :2], x, K)
    _raises("points3d", sospnp.solve_pnp, np.hstack([X, X[:, :1]]), x, K)
    _raises("points3d", sospnp.solve_pnp, X.reshape(-1), x, K)
    _raises("points3d", sospnp.solve_pnp, X[None], x, K)


def test_too_few_points(inst):
    X, x, K, U = inst["points3d"], inst["points2d"], inst["K"], inst["bearings"]
    for m in (0, 1, 2):
        _raises(("points3d", "points2d"), sospnp.solve_pnp, X[:m], x[:m], K)
        _raises(("points3d", "bearings"), sospnp.solve_pnp, X[:m], bearings=U[:m])
    # exactly three is allowed
    res = sospnp.solve_pnp(X[:3], x[:3], K)
    assert np.isfinite(res.cost)


def test_length_mismatch(inst):
    X, x, K, U = inst["points3d"], inst["points2d"], inst["K"], inst["bearings"]
    _raises(("points2d", "points3d"), sospnp.solve_pnp, X, x[:-1], K)
    _raises(("points2d", "points3d"), sospnp.solve_pnp, X[:-1], x, K)
    _raises(("bearings", "points3d"), sospnp.solve_pnp, X, bearings=U[:-1])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values(inst, bad):
    X, x, K, U = inst["points3d"], inst["points2d"], inst["K"], inst["bearings"]
    X2 = X.copy()
    X2[3, 1] = bad
    _raises("points3d", sospnp.solve_pnp, X2, x, K)
    x2 = x.copy()
    x2[5, 0] = bad
    _raises("points2d", sospnp.solve_pnp, X, x2, K)
    U2 = U.copy()
    U2[2, 2] = bad
    _raises("bearings", sospnp.solve_pnp, X, bearings=U2)
    K2 = K.copy()
    K2[0, 2] = bad
    _raises("K", sospnp.solve_pnp, X, x, K2)
    w = np.ones(N)
    w[4] = bad
    _raises("weights", sospnp.solve_pnp, X, bearings=U, weights=w)


def test_points2d_bad_shape(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    _raises("points2d", sospnp.solve_pnp, X, np.hstack([x, x]), K)
    _raises("points2d", sospnp.solve_pnp, X, x[:, :1], K)
    _raises("points2d", sospnp.solve_pnp, X, x.reshape(-1), K)


def test_K_checks(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    _raises("K", sospnp.solve_pnp, X, x)  # K required with points2d
    _raises("K", sospnp.solve_pnp, X, x, None)
    _raises("K", sospnp.solve_pnp, X, x, K[:2])  # 2x3
    _raises("K", sospnp.solve_pnp, X, x, np.eye(4))
    _raises("K", sospnp.solve_pnp, X, x, K.reshape(-1))
    singular = K.copy()
    singular[2] = 0.0
    _raises("K", sospnp.solve_pnp, X, x, singular)
    _raises("K", sospnp.solve_pnp, X, x, np.zeros((3, 3)))


def test_bearings_checks(inst):
    X, U = inst["points3d"], inst["bearings"]
    U0 = U.copy()
    U0[1] = 0.0
    _raises("bearings", sospnp.solve_pnp, X, bearings=U0)
    _raises("bearings", sospnp.solve_pnp, X, bearings=U[:, :2])
    _raises("bearings", sospnp.solve_pnp, X, bearings=U.reshape(-1))


def test_exactly_one_of_points2d_and_bearings(inst):
    X, x, K, U = inst["points3d"], inst["points2d"], inst["K"], inst["bearings"]
    _raises(("points2d", "bearings"), sospnp.solve_pnp, X, x, K, bearings=U)
    _raises(("points2d", "bearings"), sospnp.solve_pnp, X)
    _raises(("points2d", "bearings"), sospnp.solve_pnp, X, None, K)


def test_weights_checks(inst):
    X, U = inst["points3d"], inst["bearings"]
    w = np.ones(N)
    w[0] = -1.0
    _raises("weights", sospnp.solve_pnp, X, bearings=U, weights=w)
    _raises("weights", sospnp.solve_pnp, X, bearings=U, weights=np.ones(N - 1))
    _raises("weights", sospnp.solve_pnp, X, bearings=U, weights=np.ones(N + 1))
    _raises("weights", sospnp.solve_pnp, X, bearings=U, weights=np.ones((N, 2)))
    _raises("weights", sospnp.solve_pnp, X, bearings=U, weights=np.ones(N, dtype=complex))
    # zero weights are allowed (non-negative)
    w0 = np.ones(N)
    w0[2] = 0.0
    res = sospnp.solve_pnp(X, bearings=U, weights=w0)
    assert np.isfinite(res.cost)


@pytest.mark.parametrize("which", ["points3d", "points2d", "K", "bearings"])
@pytest.mark.parametrize("kind", ["complex", "object", "string"])
def test_wrong_dtype_is_type_error(inst, which, kind):
    X, x, K, U = inst["points3d"], inst["points2d"], inst["K"], inst["bearings"]
    args = {"points3d": X, "points2d": x, "K": K, "bearings": U}
    a = args[which]
    if kind == "complex":
        bad = a.astype(complex)
    elif kind == "object":
        bad = a.astype(object)
    else:
        bad = a.astype(str)
    args[which] = bad
    if which == "bearings":
        def call():
            return sospnp.solve_pnp(args["points3d"], bearings=args["bearings"])
    else:
        def call():
            return sospnp.solve_pnp(args["points3d"], args["points2d"], args["K"])
    _raises(which, call, types=(TypeError,))


def test_unknown_method(inst):
    with pytest.raises((ValueError, TypeError)):
        sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method="no-such-method")


def test_default_method_is_relaxation(inst):
    a = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"])
    b = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method="relaxation")
    assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t)


# --------------------------------------------------------------------------- equivalent layouts


def _same_pose(a, b, tol=1e-12):
    assert np.abs(np.asarray(a.R) - np.asarray(b.R)).max() <= tol
    assert np.abs(np.asarray(a.t) - np.asarray(b.t)).max() <= tol * (1 + np.abs(b.t).max())
    assert abs(a.cost - b.cost) <= tol * (1 + abs(b.cost))


def _noncontig(a):
    """The same values as a strided, non-contiguous view."""
    shape = (a.shape[0] * 2, a.shape[1] * 3) if a.ndim == 2 else (a.shape[0] * 2,)
    big = np.zeros(shape, dtype=a.dtype)
    if a.ndim == 2:
        big[::2, ::3] = a
        v = big[::2, ::3]
    else:
        big[::2] = a
        v = big[::2]
    assert not v.flags.c_contiguous
    return v


def test_equivalent_layouts_pixels(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    w = np.linspace(0.5, 2.0, N)
    ref = sospnp.solve_pnp(X, x, K, weights=w)
    _same_pose(
        sospnp.solve_pnp(
            np.asfortranarray(X), np.asfortranarray(x), np.asfortranarray(K), weights=w
        ),
        ref,
    )
    _same_pose(
        sospnp.solve_pnp(_noncontig(X), _noncontig(x), _noncontig(K), weights=_noncontig(w)), ref
    )
    _same_pose(sospnp.solve_pnp(X.tolist(), x.tolist(), K.tolist(), weights=w.tolist()), ref)
    _same_pose(sospnp.solve_pnp(X[::-1][::-1], x, K.T.T, weights=w), ref)


def test_equivalent_layouts_bearings(inst):
    X, U = inst["points3d"], inst["bearings"]
    ref = sospnp.solve_pnp(X, bearings=U)
    _same_pose(sospnp.solve_pnp(np.asfortranarray(X), bearings=np.asfortranarray(U)), ref)
    _same_pose(sospnp.solve_pnp(_noncontig(X), bearings=_noncontig(U)), ref)
    _same_pose(sospnp.solve_pnp(X.tolist(), bearings=U.tolist()), ref)
    # bearings need not be unit: they are directions
    _same_pose(sospnp.solve_pnp(X, bearings=U * np.linspace(0.5, 3.0, N)[:, None]), ref, 1e-10)


def test_float32_inputs(inst):
    X, x, K, U = inst["points3d"], inst["points2d"], inst["K"], inst["bearings"]
    X32, x32, K32, U32 = (a.astype(np.float32) for a in (X, x, K, U))
    w32 = np.linspace(0.5, 2.0, N).astype(np.float32)
    # float32 input == the same (rounded) values given as float64
    a = sospnp.solve_pnp(X32, x32, K32, weights=w32)
    b = sospnp.solve_pnp(
        X32.astype(np.float64),
        x32.astype(np.float64),
        K32.astype(np.float64),
        weights=w32.astype(np.float64),
    )
    _same_pose(a, b, 1e-10)
    c = sospnp.solve_pnp(X32, bearings=U32)
    d = sospnp.solve_pnp(X32.astype(np.float64), bearings=U32.astype(np.float64))
    _same_pose(c, d, 1e-10)
    # and close to the float64 solution of the unrounded data
    ref = sospnp.solve_pnp(X, x, K, weights=w32.astype(np.float64))
    assert np.abs(a.R - ref.R).max() < 1e-4
    # mixed precision and a float32 non-contiguous view
    _same_pose(
        sospnp.solve_pnp(_noncontig(X32), x32, K),
        sospnp.solve_pnp(X32.astype(np.float64), x32.astype(np.float64), K),
        1e-10,
    )


def test_inputs_not_modified(inst):
    X, x, K, U = (inst[k].copy() for k in ("points3d", "points2d", "K", "bearings"))
    w = np.linspace(0.5, 2.0, N)
    copies = [a.copy() for a in (X, x, K, U, w)]
    sospnp.solve_pnp(X, x, K, weights=w)
    sospnp.solve_pnp(X, bearings=U, weights=w)
    for a, b in zip((X, x, K, U, w), copies):
        assert np.array_equal(a, b)
