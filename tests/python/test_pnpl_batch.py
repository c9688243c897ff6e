"""sospnp.solve_pnpl_batch: many PnPL problems in one call (CSR offsets of points and lines),
each result equal to sospnp.solve_pnpl's on that problem, bit for bit, in order, whatever the
number of threads; bad problems get their status, bad calls a ValueError naming the argument."""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from test_pnpl import K, bearings, make_scene, normals

sospnp = pytest.importorskip("sospnp")

FIELDS = ("R", "t", "q", "cost", "lower_bound", "gap", "certified", "status", "iterations")


def _problems():
    """20 scenes of mixed sizes (lines only, points only, both), noise 0-2 px, one with a NaN
    pixel and one degenerate (two lines)."""
    rng = np.random.default_rng(O.stable_seed("pnpl-batch"))
    mixes = [(0, 4), (3, 3), (10, 10), (6, 0), (2, 2), (0, 9), (50, 50), (1, 3), (0, 2), (4, 4)]
    out = [make_scene(rng, n, m, noise) for n, m in mixes for noise in (0.0, 2.0)]
    out[3]["px"] = out[3]["px"].copy()
    out[3]["px"][0, 0] = np.nan
    return out


PROBLEMS = _problems()


def _stack(problems, key, shape):
    parts = [p[key] for p in problems]
    return np.concatenate(parts) if parts else np.zeros(shape)


def _offsets(problems, key):
    return np.concatenate([[0], np.cumsum([len(p[key]) for p in problems], dtype=np.int64)]).astype(
        np.int64
    )


def _flat(problems):
    return dict(
        points3d=_stack(problems, "X", (0, 3)),
        points2d=_stack(problems, "px", (0, 2)),
        offsets=_offsets(problems, "X"),
        lines3d=_stack(problems, "L", (0, 2, 3)),
        lines2d=_stack(problems, "l2", (0, 2, 2)),
        line_offsets=_offsets(problems, "L"),
    )


def _row(res):
    """A single call's result as a batch row (NaN pose where it raised)."""
    return dict(
        R=res.R, t=res.t, q=res.q, cost=res.cost, lower_bound=res.lower_bound, gap=res.gap,
        certified=res.certified, status=sospnp.STATUS_NAMES.index(res.status),
        iterations=res.iterations,
    )  # fmt: skip


def _same(a, b):
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def test_batch_equals_single_calls_in_order():
    """Every row equals solve_pnpl on its problem bit for bit (the NaN pixel: invalid_input),
    with 1 and 2 threads alike."""
    flat = _flat(PROBLEMS)
    rows = []
    for p in PROBLEMS:
        try:
            rows.append(_row(sospnp.solve_pnpl(p["X"], p["px"], p["L"], p["l2"], K)))
        except ValueError:
            rows.append(None)
    for threads in (1, 2):
        b = sospnp.solve_pnpl_batch(**flat, K=K, num_threads=threads)
        assert len(b) == len(PROBLEMS)
        for i, row in enumerate(rows):
            if row is None:
                assert b.status_names[i] == "invalid_input" and np.isnan(b.R[i]).all()
                continue
            for f in FIELDS:
                assert _same(getattr(b, f)[i], row[f]), (threads, i, f)
    assert b.status_names[16] == "degenerate"  # (0, 2): two lines
    assert b.certified.sum() >= 15


def test_per_problem_K_and_bearings():
    """One K per problem (each problem's pixels through its own K) and bearings with normals in
    place of pixels: the same rows as the single calls."""
    probs = [p for i, p in enumerate(PROBLEMS) if i != 3]
    flat = _flat(probs)
    Ks = np.array([K * [[1.0 + 0.01 * i], [1.0], [1.0]] for i in range(len(probs))])
    Ks[:, 2] = [0, 0, 1]
    b = sospnp.solve_pnpl_batch(**flat, K=Ks)
    for i, p in enumerate(probs):
        r = sospnp.solve_pnpl(p["X"], p["px"], p["L"], p["l2"], Ks[i])
        assert _same(b.R[i], r.R) and _same(b.cost[i], r.cost), i
    U = np.concatenate([bearings(p["px"]) for p in probs])
    N = np.concatenate([normals(p["l2"]) for p in probs])
    flat.pop("points2d"), flat.pop("lines2d")
    b = sospnp.solve_pnpl_batch(**flat, bearings=U, line_normals=N)
    for i, p in enumerate(probs):
        r = sospnp.solve_pnpl(p["X"], lines3d=p["L"], bearings=bearings(p["px"]),
                              line_normals=normals(p["l2"]))  # fmt: skip
        assert _same(b.R[i], r.R) and _same(b.t[i], r.t) and _same(b.lower_bound[i], r.lower_bound)


def test_empty_batch():
    b = sospnp.solve_pnpl_batch(**_flat([]), K=K)
    assert len(b) == 0


@pytest.mark.parametrize(
    "change,exc,pattern",
    [
        (
            {"line_offsets": [0, 3]},
            ValueError,
            r"^line_offsets: last entry must equal the number of lines",
        ),
        ({"line_offsets": None}, ValueError, r"^line_offsets: required"),
        ({"offsets": [0, 1]}, ValueError, r"^offsets: last entry must equal the number of points"),
        ({"line_offsets": [0.0, 4.0]}, TypeError, r"^line_offsets: expected integers"),
        ({"K": np.zeros((3, 3))}, ValueError, r"^K: "),
        ({"K": np.zeros((2, 3, 3))}, ValueError, r"^K: expected shape"),
        ({"K": None}, ValueError, r"^K: required"),
        ({"lines2d": np.zeros((3, 2, 2))}, ValueError, r"^lines2d: expected 4 segments"),
        ({"lines3d": np.zeros((4, 3))}, ValueError, r"^lines3d: expected shape \(m, 2, 3\)"),
        ({"num_threads": -1}, ValueError, r"^num_threads: expected an integer >= 0"),
        ({"bearings": np.zeros((3, 3))}, ValueError, r"^bearings: give bearings and line_normals"),
    ],
)
def test_bad_calls_name_the_argument(change, exc, pattern):
    p = PROBLEMS[4]
    kw = dict(
        points3d=p["X"][:3], points2d=p["px"][:3], offsets=[0, 3], lines3d=p["L"][:4],
        lines2d=p["l2"][:4], line_offsets=[0, 4], K=K,
    )  # fmt: skip
    kw.update(change)
    with pytest.raises(exc, match=pattern):
        sospnp.solve_pnpl_batch(**kw)


def test_line_offsets_length_must_match():
    p = PROBLEMS[4]
    with pytest.raises(ValueError, match=r"^line_offsets: expected 2 entries \(as offsets\)"):
        sospnp.solve_pnpl_batch(p["X"][:3], p["px"][:3], [0, 3], p["L"][:4], p["l2"][:4],
                                [0, 2, 4], K)  # fmt: skip


def test_rig_batch_equals_single_calls():
    """solve_generalized_pnpl_batch: every row equals solve_generalized_pnpl on its problem bit
    for bit (2-4 camera rigs, points only, lines only and both; a NaN origin: invalid_input),
    with 1 and 2 threads; line_axes None is every axis z."""
    from test_pnpl_rig import make_scene as rig_scene
    from test_pnpl_rig import rays

    rng = np.random.default_rng(O.stable_seed("rig-pnpl-batch"))
    probs = []
    for n, m in [(0, 5), (3, 3), (10, 10), (6, 0), (2, 2), (20, 20), (1, 3), (0, 4)]:
        sc = rig_scene(rng, n, m, n_cams=int(rng.integers(2, 5)), noise_px=1.0)
        U, C, N, D, A = rays(sc)
        probs.append(dict(X=sc["X"], U=U, C=C, L=sc["L"], N=N, D=D, A=A))
    probs[4]["C"] = probs[4]["C"].copy()
    probs[4]["C"][0, 1] = np.nan

    def stack(key, shape):
        return np.concatenate([p[key].reshape((-1,) + shape) for p in probs])

    args = (
        stack("X", (3,)), stack("U", (3,)), stack("C", (3,)), _offsets(probs, "X"),
        stack("L", (2, 3)), stack("N", (3,)), stack("D", (3,)), _offsets(probs, "L"),
    )  # fmt: skip
    for threads in (1, 2):
        b = sospnp.solve_generalized_pnpl_batch(
            *args, line_axes=stack("A", (3,)), num_threads=threads
        )
        for i, p in enumerate(probs):
            if i == 4:
                assert b.status_names[i] == "invalid_input"
                continue
            r = sospnp.solve_generalized_pnpl(p["X"], p["U"], p["C"], p["L"], p["N"], p["D"],
                                              line_axes=p["A"])  # fmt: skip
            row = _row(r)
            for f in FIELDS:
                assert _same(getattr(b, f)[i], row[f]), (threads, i, f)
    z = sospnp.solve_generalized_pnpl_batch(*args)
    r = sospnp.solve_generalized_pnpl(*(probs[0][k] for k in ("X", "U", "C", "L", "N", "D")))
    assert _same(z.R[0], r.R) and _same(z.cost[0], r.cost)
    with pytest.raises(ValueError, match=r"^line_origins: expected 47 rows"):
        sospnp.solve_generalized_pnpl_batch(*args[:6], args[6][:-1], args[7])
