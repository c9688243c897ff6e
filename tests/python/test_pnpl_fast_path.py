"""sospnp.solve_pnpl's fast path (_core.solve_pnpl_as_is) against the path through the rules of
sospnp._validation: the same result, bit for bit in every field, on each form the fast path
takes, and the same error (type and message) on every bad input.

The reference path is forced by replacing sospnp._solve_pnpl_as_is with a function that hands
every call back (None), as the fast path does for an argument that is not as its rule returns.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_pnpl import K, bearings, make_scene, normals

sospnp = pytest.importorskip("sospnp")
from sospnp import _core  # noqa: E402

FIELDS = (
    "R",
    "t",
    "q",
    "cost",
    "gamma",
    "lower_bound",
    "upper_bound",
    "slice_bound",
    "slice_iterations",
    "n_slices",
    "gap",
    "rel_gap",
    "cost_scale",
    "certified",
    "status",
    "certificate",
    "n_sdps",
    "iterations",
    "n_points",
    "n_positive_depth",
)
SOLUTION_FIELDS = ("R", "t", "q", "cost", "n_positive_depth")


def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f":
        return a.shape == b.shape and a.tobytes() == b.tobytes()
    return a.shape == b.shape and bool(np.all(a == b))


def assert_identical(fast, slow):
    assert type(fast) is type(slow)
    for f in FIELDS:
        assert same_bits(getattr(fast, f), getattr(slow, f)), f
    assert len(fast.solutions) == len(slow.solutions)
    for s, r in zip(fast.solutions, slow.solutions):
        for f in SOLUTION_FIELDS:
            assert same_bits(getattr(s, f), getattr(r, f)), f"solutions.{f}"


def _slow(fn, module=sospnp, fast_path="_solve_pnpl_as_is"):
    """fn() with `module.fast_path` handing every call back (None): the rules' path."""
    mp = pytest.MonkeyPatch()
    mp.setattr(module, fast_path, lambda *a: None)
    try:
        return fn()
    finally:
        mp.undo()


def _scene(seed, n, m, noise=1.0):
    sc = make_scene(np.random.default_rng(seed), n, m, noise_px=noise, sub=(0.1, 0.8))
    sc["U"], sc["N"] = bearings(sc["px"]), normals(sc["l2"])
    return sc


MIXES = [(0, 3), (0, 4), (0, 12), (1, 2), (2, 2), (5, 5), (10, 0), (3, 0), (20, 7)]


def _calls(sc, rng):
    """(name, keyword arguments of solve_pnpl after the positional ones) on each form."""
    n, m = sc["X"].shape[0], sc["L"].shape[0]
    w, v = rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, m)
    opencv = sospnp.Camera.from_K(K, [0.01, -0.02, 0.001, 0.0005])
    ux = sospnp.Camera("bearing")
    return [
        ("bearings", dict(bearings=sc["U"], line_normals=sc["N"])),
        ("bearings_w", dict(bearings=sc["U"], line_normals=sc["N"], weights=w, line_weights=v)),
        ("K", dict(points2d=sc["px"], lines2d=sc["l2"], K=K)),
        ("K_w", dict(points2d=sc["px"], lines2d=sc["l2"], K=K, weights=w)),
        ("pinhole", dict(points2d=sc["px"], lines2d=sc["l2"], camera=sospnp.Camera.from_K(K))),
        ("opencv", dict(points2d=sc["px"], lines2d=sc["l2"], camera=opencv, line_weights=v)),
        (
            "bearing_camera",
            dict(
                points2d=sc["U"],
                lines2d=np.stack([bearings(sc["l2"][:, k]) for k in (0, 1)], 1),
                camera=ux,
            ),
        ),
        ("relaxation", dict(bearings=sc["U"], line_normals=sc["N"], method="relaxation")),
        ("slices", dict(bearings=sc["U"], line_normals=sc["N"], method="slices", n_slices=20)),
        (
            "options",
            dict(
                points2d=sc["px"],
                lines2d=sc["l2"],
                K=K,
                options=sospnp.SolveOptions(fast_certificate=False),
            ),
        ),
    ]


def _call(sc, kw):
    return sospnp.solve_pnpl(
        sc["X"],
        kw.get("points2d"),
        sc["L"],
        kw.get("lines2d"),
        kw.get("K"),
        **{k: x for k, x in kw.items() if k not in ("points2d", "lines2d", "K")},
    )


def _native_args(sc, kw):
    cam = kw.get("camera")
    return (
        sc["X"],
        sc["L"],
        kw.get("points2d"),
        kw.get("lines2d"),
        kw.get("K"),
        None if cam is None else cam._native,
        kw.get("bearings"),
        kw.get("line_normals"),
        kw.get("weights"),
        kw.get("line_weights"),
    )


@pytest.mark.parametrize("n,m", MIXES)
def test_fast_path_is_the_rules_path_bit_for_bit(n, m):
    """Every form the fast path takes: it takes it (not None) and gives the rules' result."""
    sc = _scene(100 * n + m, n, m)
    rng = np.random.default_rng(7 + n + m)
    for name, kw in _calls(sc, rng):
        opts = sospnp.options.native_options(
            kw.get("options"), kw.get("method", "auto"), kw.get("n_slices", 100)
        )
        direct = _core.solve_pnpl_as_is(*_native_args(sc, kw), opts)
        assert direct is not None, name
        fast = _call(sc, kw)
        slow = _slow(lambda kw=kw: _call(sc, kw))
        assert_identical(fast, slow)
        assert_identical(direct, slow)
        assert fast.n_points == n + 2 * m, name


def test_arrays_not_as_is_are_handed_back_and_converted_to_the_same_result():
    """A list, a Fortran-order copy, float32-exact values, a read-only view: the fast path hands
    the call back (None) and the rules convert the argument; the result is the as-is one."""
    sc = _scene(5, 6, 6)
    opts = sospnp.options.native_options(None)
    base = sospnp.solve_pnpl(sc["X"], None, sc["L"], None, bearings=sc["U"], line_normals=sc["N"])
    X32 = sc["X"].astype(np.float32)
    variants = {
        "list": dict(X=sc["X"].tolist()),
        "fortran": dict(X=np.asfortranarray(sc["X"]), U=np.asfortranarray(sc["U"])),
        "lines_list": dict(L=sc["L"].tolist()),
        "strided": dict(N=np.repeat(sc["N"], 2, axis=0)[::2]),
        "int": dict(U=np.rint(1000 * sc["U"]).astype(np.int64)),
        "f32": dict(X=X32),
    }
    for name, repl in variants.items():
        a = {k: repl.get(k, sc[k]) for k in ("X", "U", "L", "N")}
        direct = _core.solve_pnpl_as_is(
            a["X"], a["L"], None, None, None, None, a["U"], a["N"], None, None, opts
        )
        assert direct is None, name
        res = sospnp.solve_pnpl(a["X"], None, a["L"], None, bearings=a["U"], line_normals=a["N"])
        ref = {k: np.ascontiguousarray(np.asarray(x, dtype=np.float64)) for k, x in a.items()}
        want = sospnp.solve_pnpl(
            ref["X"], None, ref["L"], None, bearings=ref["U"], line_normals=ref["N"]
        )
        assert_identical(res, want)
        if name in ("list", "fortran", "lines_list", "strided"):
            assert_identical(res, base)
    ro = sc["X"].copy()
    ro.flags.writeable = False  # read-only is still as its rule returns it: taken as it is
    assert (
        _core.solve_pnpl_as_is(
            ro, sc["L"], None, None, None, None, sc["U"], sc["N"], None, None, opts
        )
        is not None
    )


def _bad_inputs():
    """(name, positional (X, points2d, L, lines2d, K), keywords): inputs solve_pnpl refuses."""
    sc = _scene(11, 4, 4)
    X, px, L, l2, U, N = (sc[k] for k in ("X", "px", "L", "l2", "U", "N"))

    def nan_at(a, idx):
        b = a.copy()
        b[idx] = np.nan
        return b

    L_eq = L.copy()
    L_eq[1, 1] = L_eq[1, 0]
    l2_eq = l2.copy()
    l2_eq[2, 1] = l2_eq[2, 0]
    U0 = U.copy()
    U0[1] = 0.0
    bk = dict(bearings=U, line_normals=N)
    return [
        ("nan_points3d", (nan_at(X, (0, 1)), None, L, None, None), bk),
        ("nan_lines3d", (X, None, nan_at(L, (1, 0, 2)), None, None), bk),
        ("equal_line_points", (X, None, L_eq, None, None), bk),
        (
            "nan_bearings",
            (X, None, L, None, None),
            dict(bearings=nan_at(U, (2, 0)), line_normals=N),
        ),
        ("zero_bearing", (X, None, L, None, None), dict(bearings=U0, line_normals=N)),
        ("nan_normals", (X, None, L, None, None), dict(bearings=U, line_normals=nan_at(N, (0, 0)))),
        ("zero_normal", (X, None, L, None, None), dict(bearings=U, line_normals=0 * N)),
        ("negative_weight", (X, None, L, None, None), dict(bk, weights=np.array([1, -1, 1, 1.0]))),
        (
            "zero_weights",
            (X, None, L, None, None),
            dict(bk, weights=np.zeros(4), line_weights=np.zeros(4)),
        ),
        (
            "nan_line_weight",
            (X, None, L, None, None),
            dict(bk, line_weights=np.array([1, np.nan, 1, 1.0])),
        ),
        ("K_transposed", (X, px, L, l2, K.T.copy()), {}),
        ("K_negative_focal", (X, px, L, l2, np.diag([-800.0, 800.0, 1.0])), {}),
        ("K_nan", (X, px, L, l2, nan_at(K, (0, 2))), {}),
        ("K_and_nan_points", (nan_at(X, (0, 0)), px, L, l2, K.T.copy()), {}),
        ("nan_pixels", (X, nan_at(px, (3, 1)), L, l2, K), {}),
        ("nan_line_pixels", (X, px, L, nan_at(l2, (0, 1, 0)), K), {}),
        ("segment_one_pixel", (X, px, L, l2_eq, K), {}),
        (
            "camera_nan_pixels",
            (X, nan_at(px, (0, 0)), L, l2, None),
            dict(camera=sospnp.Camera.from_K(K)),
        ),
        ("wrong_rows", (X[:3], None, L, None, None), bk),
        ("wrong_lines", (X, None, L[:3], None, None), bk),
        ("wrong_weights", (X, None, L, None, None), dict(bk, weights=np.ones(5))),
        ("wrong_line_weights", (X, None, L, None, None), dict(bk, line_weights=np.ones(3))),
        ("bearings_and_K", (X, None, L, None, K), bk),
        ("bearings_and_pixels", (X, px, L, None, None), bk),
        ("bearings_alone", (X, None, L, None, None), dict(bearings=U)),
        ("normals_alone", (X, None, L, None, None), dict(line_normals=N)),
        ("no_camera", (X, px, L, l2, None), {}),
        ("camera_and_K", (X, px, L, l2, K), dict(camera=sospnp.Camera.from_K(K))),
        ("pixels_no_lines2d", (X, px, L, None, K), {}),
        ("lines3d_none", (X, None, None, None, None), bk),
        ("lines2d_3d", (X, px, L, np.zeros((4, 2, 3)), K), {}),
        ("bearing_camera_pixels", (X, px, L, l2, None), dict(camera=sospnp.Camera("bearing"))),
        ("points3d_2cols", (X[:, :2].copy(), None, L, None, None), bk),
        ("lines3d_flat", (X, None, L.reshape(4, 6), None, None), bk),
        ("K_2x2", (X, px, L, l2, np.eye(2)), {}),
        ("camera_native", (X, px, L, l2, None), dict(camera=sospnp.Camera.from_K(K)._native)),
    ]


def _error(fn):
    try:
        fn()
    except (ValueError, TypeError) as exc:
        return type(exc), str(exc)
    return None


@pytest.mark.parametrize("case", _bad_inputs(), ids=lambda c: c[0])
def test_bad_input_raises_the_same_error_on_both_paths(case):
    name, args, kw = case
    fast = _error(lambda: sospnp.solve_pnpl(*args, **kw))
    slow = _slow(lambda: _error(lambda: sospnp.solve_pnpl(*args, **kw)))
    assert fast is not None, f"{name}: no error"
    assert fast == slow, name


def test_which_path_runs(monkeypatch):
    """As-is arrays never reach _core.solve_pnpl (the rules' solve): the fast path solved them;
    with the fast path handed back (the reference of these tests) they do, once."""
    sc = _scene(3, 5, 5)
    calls = []
    solve = _core.solve_pnpl

    def counted(*a, **k):
        calls.append(1)
        return solve(*a, **k)

    monkeypatch.setattr(_core, "solve_pnpl", counted)
    args = (sc["X"], None, sc["L"], None)
    kw = dict(bearings=sc["U"], line_normals=sc["N"])
    fast = sospnp.solve_pnpl(*args, **kw)
    assert calls == []
    sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"], sc["l2"], K)
    assert calls == []
    sospnp.solve_pnpl(sc["X"].tolist(), None, sc["L"], None, **kw)  # a list: the rules' way
    assert calls == [1]
    slow = _slow(lambda: sospnp.solve_pnpl(*args, **kw))
    assert calls == [1, 1]
    assert_identical(fast, slow)
