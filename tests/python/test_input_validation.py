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
    _raises("points3d", sospnp.solve_pnp, np.stack([X, X]), x, K)  # (2, n, 3): not rows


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


def test_opencv_point_layouts(inst):
    """OpenCV's (n, 1, d) and (1, n, d) point arrays are the same rows as (n, d)."""
    X, x, K, U = inst["points3d"], inst["points2d"], inst["K"], inst["bearings"]
    ref = sospnp.solve_pnp(X, x, K)
    _same_pose(sospnp.solve_pnp(X[:, None, :], x[:, None, :], K), ref)
    _same_pose(sospnp.solve_pnp(X[None], x[None], K), ref)
    _same_pose(sospnp.solve_pnp(X[:, None, :], bearings=U[None]), sospnp.solve_pnp(X, bearings=U))
    with pytest.raises(ValueError, match=r"points3d: expected shape \(n, 3\)"):
        sospnp.solve_pnp(X.reshape(-1, 2, 3), x, K)  # two points per row: not a layout of rows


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


# --------------------------------------------------------------------------- the camera matrix
# One check of K (C++ check_camera_matrix), the same wherever a K enters: a transposed K used to
# be accepted by solve_pnp and solve_pnp_batch and gave a wrong pose marked certified.


def _bad_Ks(K):
    lower = K.T.copy()  # transposed: (cx, cy) in the last row
    neg_f = K.copy()
    neg_f[1, 1] = -K[1, 1]
    last_row = K.copy()
    last_row[2, 0] = 1e-3
    below = K.copy()
    below[1, 0] = 0.5
    return {"transposed": lower, "negative_fy": neg_f, "last_row": last_row, "K10": below}


@pytest.mark.parametrize("which", ["transposed", "negative_fy", "last_row", "K10"])
def test_bad_camera_matrix_rejected_everywhere(inst, which):
    X, x = inst["points3d"], inst["points2d"]
    bad = _bad_Ks(inst["K"])[which]
    kw = dict(types=(ValueError,))
    _raises("K", sospnp.solve_pnp, X, x, bad, **kw)
    _raises("K", sospnp.solve_pnp, X, x, bad, refine="lm", **kw)
    _raises("K", sospnp.solve_pnp_batch, X, x, [0, N], bad, **kw)
    _raises("K", sospnp.Camera.from_K, bad, **kw)
    _raises(("K", "camera"), sospnp.estimate_pose_ransac, X, x, bad, **kw)
    _raises(("K", "camera"), sospnp.refine_pose, X, x, bad, np.eye(3), np.zeros(3), **kw)
    with pytest.raises(ValueError, match=r"^K: .*transposed" if which == "transposed" else "^K: "):
        sospnp.solve_pnp(X, x, bad)


def test_batch_names_the_bad_K_of_a_problem(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    Ks = np.stack([K, K.T, K])
    XX, xx = np.concatenate([X] * 3), np.concatenate([x] * 3)
    with pytest.raises(ValueError, match=r"^K\[1\]: "):
        sospnp.solve_pnp_batch(XX, xx, [0, N, 2 * N, 3 * N], Ks)


def test_camera_matrix_up_to_scale(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    ref = sospnp.solve_pnp(X, x, K)
    for s in (2.0, -1.0, 1e-3):
        _same_pose(sospnp.solve_pnp(X, x, s * K), ref, 1e-9)
    assert sospnp.Camera.from_K(-2.0 * K) == sospnp.Camera.from_K(K)


def test_K_is_the_pinhole_camera_bit_for_bit(inst):
    """One path from pixels to bearings: K, Camera.from_K(K) and Camera('pinhole', ...) give the
    same bits, and the C++ unprojection is normalize(K^-1 [u, v, 1])."""
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    a = sospnp.solve_pnp(X, x, K)
    cam = sospnp.Camera("pinhole", fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2])
    for b in (
        sospnp.solve_pnp(X, x, camera=sospnp.Camera.from_K(K)),
        sospnp.solve_pnp(X, x, camera=cam),
        sospnp.solve_pnp(X, bearings=cam.pixels_to_bearings(x)),
    ):
        assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t) and a.cost == b.cost
    h = np.column_stack([x, np.ones(N)]) @ np.linalg.inv(K).T
    U = cam.pixels_to_bearings(x)
    assert np.abs(U - h / np.linalg.norm(h, axis=1, keepdims=True)).max() < 1e-15


# --------------------------------------------------------------------------- options


def test_options_equal_keywords(inst):
    X, U = inst["points3d"], inst["bearings"]
    for kw in (
        dict(method="relaxation"),
        dict(method="slices", n_slices=20, num_threads=1),
        dict(fast_certificate=False),
    ):
        a = sospnp.solve_pnp(X, bearings=U, **kw)
        b = sospnp.solve_pnp(X, bearings=U, options=sospnp.SolveOptions(**kw))
        assert np.array_equal(a.R, b.R) and a.cost == b.cost and a.status == b.status
        assert (
            a.iterations == b.iterations
            and a.lower_bound == b.lower_bound
            or (np.isnan(a.lower_bound) and np.isnan(b.lower_bound))
        )
    m = sospnp.solve_pnp(
        X,
        bearings=U,
        options=sospnp.SolveOptions(
            method="relaxation", fast_certificate=False, formulation="moment"
        ),
    )
    i = sospnp.solve_pnp(X, bearings=U, method="relaxation", fast_certificate=False)
    assert m.certified and abs(m.cost - i.cost) <= 1e-9 * (1 + i.cost)


def test_options_checked_by_name(inst):
    X, U = inst["points3d"], inst["bearings"]
    _raises(
        "options", sospnp.solve_pnp, X, bearings=U, options=sospnp.SolveOptions(), method="slices"
    )
    _raises("options", sospnp.solve_pnp, X, bearings=U, options={"method": "auto"})
    for kw, name in (
        (dict(method="nope"), "method"),
        (dict(n_slices=1), "n_slices"),
        (dict(n_slices=50.0), "n_slices"),
        (dict(n_slices=True), "n_slices"),
        (dict(num_threads=-1), "num_threads"),
        (dict(num_threads=1.0), "num_threads"),
        (dict(fast_certificate=1), "fast_certificate"),
        (dict(formulation="dual"), "formulation"),
    ):
        _raises(name, sospnp.SolveOptions, **kw)
        if name != "formulation":
            _raises(name, sospnp.solve_pnp, X, bearings=U, **kw)


def test_options_are_values():
    import dataclasses
    import pickle

    o = sospnp.SolveOptions(method="slices", n_slices=30)
    assert pickle.loads(pickle.dumps(o)) == o and hash(o) == hash(dataclasses.replace(o))
    assert dataclasses.replace(o, method="auto").method == "auto"
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.method = "auto"


# --------------------------------------------------------------------------- refine and loss


def test_loss_only_with_refine_lm(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    for kw in (
        dict(loss="huber"),
        dict(loss="cauchy", loss_scale=2.0),
        dict(loss_scale=3.0),
        dict(refine="none", loss="huber"),
    ):
        _raises("loss", sospnp.solve_pnp, X, x, K, types=(ValueError,), **kw)
        _raises("loss", sospnp.estimate_pose_ransac, X, x, K, types=(ValueError,), **kw)
    r = sospnp.solve_pnp(X, x, K, refine="lm", loss="huber", loss_scale=2.0)
    assert isinstance(r, sospnp.RefinedResult) and r.certified
    _raises("loss_scale", sospnp.solve_pnp, X, x, K, refine="lm", loss="huber", loss_scale=0.0)
    _raises("refine", sospnp.solve_pnp, X, x, K, refine="bundle")


# --------------------------------------------------------------------------- the other functions


def test_covariance_and_refine_check_their_arguments_by_name(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    res = sospnp.solve_pnp(X, x, K)
    cam = sospnp.Camera.from_K(K)
    for fn in (lambda *a: sospnp.pose_covariance(*a, 1.0), sospnp.refine_pose):
        for R, t, name in (
            (res.R[:2], res.t, "R"),
            (res.R.ravel(), res.t, "R"),
            (np.full((3, 3), np.nan), res.t, "R"),
            (res.R, res.t[:2], "t"),
            (res.R, np.full(3, np.inf), "t"),
            (res.R.astype(complex), res.t, "R"),
        ):
            with pytest.raises((ValueError, TypeError), match=rf"^{name}: "):
                fn(X, x, cam, R, t)
        with pytest.raises(TypeError, match=r"^camera: "):
            fn(X, x, (K, np.zeros(4)), res.R, res.t)
        with pytest.raises(ValueError, match=r"^points2d: "):
            fn(X, x[:-1], cam, res.R, res.t)
    # a column t and a K in place of a Camera are fine
    C = sospnp.pose_covariance(X, x, K, res.R, res.t.reshape(3, 1), 1.0)
    assert np.array_equal(C, sospnp.pose_covariance(X, x, cam, res.R, res.t, 1.0))
    for s in (0.0, -1.0, np.nan, "1"):
        with pytest.raises((ValueError, TypeError), match=r"^sigma_px: "):
            sospnp.pose_covariance(X, x, cam, res.R, res.t, s)
    with pytest.raises((ValueError, TypeError), match=r"^max_iterations: "):
        sospnp.refine_pose(X, x, cam, res.R, res.t, max_iterations=0)


def test_ransac_checks_its_arguments_by_name(inst):
    X, x, K = inst["points3d"], inst["points2d"], inst["K"]
    with pytest.raises(TypeError, match=r"^camera: .*from_K"):
        sospnp.estimate_pose_ransac(X, x, (K, np.zeros(5)))
    with pytest.raises(TypeError, match=r"^camera: "):
        sospnp.estimate_pose_ransac(X, x, "K.txt")
    for kw, name in (
        (dict(threshold_px="4"), "threshold_px"),
        (dict(threshold_px=0), "threshold_px"),
        (dict(threshold_rad=0.01), "threshold_rad"),
        (dict(confidence=1.5), "confidence"),
        (dict(max_iterations=0), "max_iterations"),
        (dict(max_iterations=2.5), "max_iterations"),
        (dict(min_iterations=-1), "min_iterations"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(method="p3p"), "method"),
        (dict(refine="bundle"), "refine"),
    ):
        with pytest.raises((ValueError, TypeError), match=rf"^{name}: "):
            sospnp.estimate_pose_ransac(X, x, K, **kw)
    # a K, a dict and a Camera are the same camera
    a = sospnp.estimate_pose_ransac(X, x, K)
    b = sospnp.estimate_pose_ransac(X, x, sospnp.Camera.from_K(K).to_dict())
    assert np.array_equal(a.R, b.R) and np.array_equal(a.inliers, b.inliers)
