"""sospnp.estimate_pnpl_ransac's fast path (_core.ransac_pnpl_as_is) against the path through the
rules of sospnp._validation: the same result, bit for bit in every field, on each form the fast
path takes; every other form handed back (None) and converted by the rules to the same result; the
same error (type and message) on every bad input; and the result's fields, read lazily from the
native result, equal to the native fields.

The reference path is forced by replacing sospnp.pnpl._ransac_pnpl_as_is with a function that
hands every call back (None), as the fast path does for an argument that is not as its rule
returns or accepts.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_pnpl_fast_path import _error, same_bits
from test_pnpl_fast_path import _slow as rules_path
from test_pnpl_robust import K, scene, with_outliers

sospnp = pytest.importorskip("sospnp")
from sospnp import _core, pnpl  # noqa: E402

FIELDS = (
    "R",
    "t",
    "q",
    "inliers",
    "line_inliers",
    "n_inliers",
    "iterations",
    "n_local_optimisations",
    "reprojection_rms",
    "score",
    "refined",
    "success",
    "reason",
    "min_inliers",
    "best_support",
    "certified",
    "lower_bound",
    "gap",
    "rel_gap",
    "cost",
    "status",
)
CERTIFICATE_FIELDS = ("R", "t", "cost", "lower_bound", "gap", "certified", "status", "n_points")


def assert_identical(fast, slow):
    assert type(fast) is type(slow)
    for f in FIELDS:
        assert same_bits(getattr(fast, f), getattr(slow, f)), f
    for f in CERTIFICATE_FIELDS:
        assert same_bits(getattr(fast.certificate, f), getattr(slow.certificate, f)), f


def _slow(fn):
    return rules_path(fn, pnpl, "_ransac_pnpl_as_is")


def _data(seed, n, m, frac=0.3):
    rng = np.random.default_rng(seed)
    d, _, _ = with_outliers(rng, scene(rng, n, m, noise=1.0), frac)
    return d


def _run(d, **kw):
    return sospnp.estimate_pnpl_ransac(d["X"], d["px"], d["L"], d["l2"], kw.pop("K", K), **kw)


FORMS = [
    ("K", {}),
    ("K_lm", dict(refine="lm")),
    ("pinhole", dict(K=None, camera=sospnp.Camera.from_K(K))),
    ("opencv_lm", dict(K=None, camera=sospnp.Camera.from_K(K, [0.01, -0.02, 0, 0]), refine="lm")),
    ("int_threshold", dict(threshold_px=3, confidence=0.999, seed=7)),
    ("iterations", dict(min_iterations=50, max_iterations=400, min_inliers=8)),
    ("relaxation", dict(method="relaxation")),
    ("options", dict(options=sospnp.SolveOptions(fast_certificate=False))),
    ("big_seed", dict(seed=2**64 - 1)),
]


@pytest.mark.parametrize("n,m", [(0, 12), (6, 6), (20, 20), (12, 0)])
@pytest.mark.parametrize("form", FORMS, ids=lambda f: f[0])
def test_fast_path_is_the_rules_path_bit_for_bit(n, m, form):
    """Every form the fast path takes: it takes it (the rules' estimator never runs) and gives
    the rules' result."""
    name, kw = form
    d = _data(100 * n + m, n, m)
    seen = []
    mp = pytest.MonkeyPatch()
    mp.setattr(_core, "ransac_pnpl", lambda *a: seen.append(1))
    try:
        fast = _run(d, **dict(kw))
    finally:
        mp.undo()
    assert not seen, f"{name}: handed back"
    slow = _slow(lambda: _run(d, **dict(kw)))
    assert_identical(fast, slow)
    assert fast.inliers.shape == (n,) and fast.line_inliers.shape == (m,)


def test_forms_not_as_is_are_handed_back_and_converted_to_the_same_result():
    """Lists, Fortran order, float32, a numpy scalar threshold, a numpy seed, a dict camera, a
    threshold of 4 as a numpy float: the fast path hands the call back (None) and the rules
    convert it; the result is the one of the converted call."""
    d = _data(5, 8, 8)
    base = _run(d, threshold_px=4.0, seed=3)
    variants = {
        "points_list": (dict(X=d["X"].tolist()), {}),
        "fortran": (dict(px=np.asfortranarray(d["px"])), {}),
        "lines_list": (dict(L=d["L"].tolist()), {}),
        "f32_pixels": (dict(px=d["px"].astype(np.float32).astype(np.float64)[::1]), {}),
        "np_threshold": ({}, dict(threshold_px=np.float64(4.0))),
        "np_seed": ({}, dict(seed=np.int64(3))),
        "dict_camera": (
            {},
            dict(K=None, camera=dict(zip(("fx", "fy", "cx", "cy"), (800.0, 800.0, 320.0, 240.0)))),
        ),
        "K_list": ({}, dict(K=K.tolist())),
    }
    for name, (arrays, kw) in variants.items():
        a = dict(d, **arrays)
        call = dict(dict(threshold_px=4.0, seed=3), **kw)
        cam_native = call["camera"] if type(call.get("camera")) is sospnp.Camera else None
        opts = sospnp.options.native_options(None)
        direct = _core.ransac_pnpl_as_is(
            a["X"], a["px"], a["L"], a["l2"], call.get("K", K), cam_native, call["threshold_px"],
            None, 0.9999, 10000, 0, call["seed"], opts, None, "none", 1.0, None,
        )  # fmt: skip
        res = _run(a, **call)
        if name == "f32_pixels":  # a contiguous float64 array: taken as it is
            assert direct is not None
            continue
        assert direct is None, name
        want = base
        if name == "dict_camera":
            want = _run(d, K=None, camera=sospnp.Camera.from_K(K), threshold_px=4.0, seed=3)
        assert_identical(res, want)


def _bad_inputs():
    """(name, arrays replaced, keywords): calls estimate_pnpl_ransac refuses."""
    d = _data(11, 5, 5)
    X, px, L, l2 = (d[k] for k in ("X", "px", "L", "l2"))

    def nan_at(a, idx):
        b = a.copy()
        b[idx] = np.nan
        return b

    cam = sospnp.Camera.from_K(K)
    return [
        ("nan_points3d", dict(X=nan_at(X, (0, 1))), {}),
        ("nan_lines3d", dict(L=nan_at(L, (1, 0, 2))), {}),
        ("nan_pixels", dict(px=nan_at(px, (3, 1))), {}),
        ("nan_line_pixels", dict(l2=nan_at(l2, (0, 1, 0))), {}),
        ("too_few", dict(X=X[:1], px=px[:1], L=L[:1], l2=l2[:1]), {}),
        ("wrong_rows", dict(px=px[:3]), {}),
        ("wrong_lines", dict(l2=l2[:3]), {}),
        ("lines2d_3d", dict(l2=np.zeros((5, 2, 3))), {}),
        ("points3d_2cols", dict(X=X[:, :2].copy()), {}),
        ("K_transposed", {}, dict(K=K.T.copy())),
        ("K_nan", {}, dict(K=nan_at(K, (0, 2)))),
        ("K_2x2", {}, dict(K=np.eye(2))),
        ("no_camera", {}, dict(K=None)),
        ("camera_and_K", {}, dict(camera=cam)),
        ("camera_native", {}, dict(K=None, camera=cam._native)),
        ("bearing_camera", {}, dict(K=None, camera=sospnp.Camera("bearing"))),
        ("threshold_zero", {}, dict(threshold_px=0.0)),
        ("threshold_nan", {}, dict(threshold_px=float("nan"))),
        ("threshold_inf", {}, dict(threshold_px=float("inf"))),
        ("threshold_str", {}, dict(threshold_px="4")),
        ("threshold_bool", {}, dict(threshold_px=True)),
        ("threshold_rad", {}, dict(threshold_rad=0.01)),
        ("confidence_one", {}, dict(confidence=1.0)),
        ("confidence_zero", {}, dict(confidence=0)),
        ("max_iterations_zero", {}, dict(max_iterations=0)),
        ("max_iterations_float", {}, dict(max_iterations=100.0)),
        ("max_iterations_huge", {}, dict(max_iterations=2**31)),
        ("min_iterations_negative", {}, dict(min_iterations=-1)),
        ("seed_negative", {}, dict(seed=-1)),
        ("seed_huge", {}, dict(seed=2**64)),
        ("seed_bool", {}, dict(seed=True)),
        ("min_inliers_two", {}, dict(min_inliers=2)),
        ("min_inliers_float", {}, dict(min_inliers=5.0)),
        ("refine_bad", {}, dict(refine="gn")),
        ("loss_without_refine", {}, dict(loss="huber")),
        ("loss_bad", {}, dict(refine="lm", loss="l1")),
        ("loss_scale_without_refine", {}, dict(loss_scale=2.0)),
        ("method_bad", {}, dict(method="fast")),
        ("method_bad_and_no_camera", {}, dict(method="fast", K=None)),
    ]


@pytest.mark.parametrize("case", _bad_inputs(), ids=lambda c: c[0])
def test_bad_input_raises_the_same_error_on_both_paths(case):
    name, arrays, kw = case
    d = dict(_data(11, 5, 5), **arrays)
    fast = _error(lambda: _run(d, **dict(kw)))
    slow = _slow(lambda: _error(lambda: _run(d, **dict(kw))))
    assert fast is not None, f"{name}: no error"
    assert fast == slow, name


def test_lazy_fields_are_the_native_fields_and_stay():
    """Each field of the result is the native result's (or its certificate's), read once: a
    second read is the same object, and an assignment replaces it as on any attribute."""
    d = _data(21, 10, 10)
    r = _run(d, refine="lm")
    native = r._native
    for f in FIELDS:
        if f in ("inliers", "line_inliers"):
            continue
        of_certificate = f in ("certified", "lower_bound", "gap", "rel_gap", "cost", "status")
        src = r.certificate if of_certificate else native
        assert same_bits(getattr(r, f), getattr(src, f)), f
        assert getattr(r, f) is getattr(r, f), f
    both = np.asarray(native.inliers, dtype=bool)
    assert np.array_equal(np.concatenate([r.inliers, r.line_inliers]), both)
    assert r.n_inliers == both.sum() and r.success
    r.R = np.eye(3)
    assert np.array_equal(r.R, np.eye(3))
    # the covariance of a K call (the fast path keeps K, not a Camera) is the Camera call's
    c = _run(d, K=None, camera=sospnp.Camera.from_K(K), refine="lm")
    assert np.array_equal(_run(d, refine="lm").covariance(1.0), c.covariance(1.0))
