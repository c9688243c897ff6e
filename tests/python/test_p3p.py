"""P3P minimal solver: all solutions, the ground truth among them to 1e-9, solutions valid."""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
import oracles as O  # noqa: E402
from sospnp import _core  # noqa: E402


def random_triple(rng, spread=1.0, depth=6.0):
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = np.array([0.0, 0.0, depth]) + rng.normal(scale=0.5, size=3)
    # points in front of the camera: sample camera-frame points, map back to the world
    Pc = rng.uniform([-1, -1, 0], [1, 1, 0], size=(3, 3)) * spread + [0, 0, depth]
    Pc[:, 2] += rng.uniform(-0.5, 0.5, 3) * spread
    X = (Pc - t) @ R  # R^T (Pc - t)
    return X, Pc, R, t


def test_p3p_ground_truth_among_solutions(rng):
    worst = 0.0
    n_near_double = 0
    counts = []
    for trial in range(2000):
        X, Pc, R, t = random_triple(rng, spread=rng.uniform(0.2, 3.0))
        U = Pc / np.linalg.norm(Pc, axis=1, keepdims=True)
        sols = _core.p3p(X, U)
        counts.append(len(sols))
        assert 1 <= len(sols) <= 4, f"trial {trial}: {len(sols)} solutions"
        errs = [
            max(np.abs(Rs - R).max(), np.abs(ts - t).max() / np.linalg.norm(t)) for Rs, ts in sols
        ]
        k = int(np.argmin(errs))
        # Near a double root (two solutions within 1e-3 of each other) the pose is determined
        # by the double-precision input only to ~sqrt(eps): allow 1e-6 there, 1e-9 elsewhere.
        near_double = any(
            np.abs(sols[j][0] - sols[k][0]).max() < 1e-3 for j in range(len(sols)) if j != k
        )
        n_near_double += near_double
        if not near_double:
            worst = max(worst, errs[k])
        assert errs[k] < (1e-6 if near_double else 1e-9), (
            f"trial {trial}: closest solution off by {errs[k]:.2e}"
        )
        for Rs, ts in sols:  # every solution is a rotation reproducing the three bearings
            assert np.abs(Rs @ Rs.T - np.eye(3)).max() < 1e-12 and np.linalg.det(Rs) > 0
            P = X @ Rs.T + ts
            assert np.all(P @ np.ones(3) * 0 + np.einsum("ij,ij->i", P, U) > 0)
            Pn = P / np.linalg.norm(P, axis=1, keepdims=True)
            assert np.abs(Pn - U).max() < 1e-8
    assert max(counts) >= 3  # multiple-solution configurations occur and are all found
    assert n_near_double < 20
    assert worst < 1e-9


def test_p3p_finds_all_solutions():
    # An independent count of the real solutions: for depth l1, the rigidity equations with
    # points 2 and 3 give l2, l3 in closed form (two branches each); the roots of the third
    # equation along a fine grid of l1 (sign changes, brentq) are all positive-depth solutions.
    rng = np.random.default_rng(7)
    missed = extra = 0
    n_multi = 0
    for _ in range(300):
        X, Pc, R, t = random_triple(rng, spread=rng.uniform(0.5, 4.0), depth=3.0)
        U = Pc / np.linalg.norm(Pc, axis=1, keepdims=True)
        ours = _core.p3p(X, U)
        ref = branch_depths(X, U)
        n_multi += len(ref) > 2
        for L in ref:
            P = L[:, None] * U
            found = any(np.abs(X @ Rs.T + ts - P).max() < 1e-7 * np.abs(P).max() for Rs, ts in ours)
            missed += not found
        extra += max(0, len(ours) - len(ref))
    assert missed == 0, f"{missed} solutions missed"
    assert extra == 0, f"{extra} solutions returned that the independent count does not have"
    assert n_multi > 0


def branch_depths(X, U):
    from scipy.optimize import brentq

    a12 = np.sum((X[0] - X[1]) ** 2)
    a13 = np.sum((X[0] - X[2]) ** 2)
    a23 = np.sum((X[1] - X[2]) ** 2)
    b12 = U[0] @ U[1]
    b13 = U[0] @ U[2]
    b23 = U[1] @ U[2]
    lmax = min(np.sqrt(a12 / (1 - b12**2)), np.sqrt(a13 / (1 - b13**2)))

    def depths(l1, s2, s3):
        d2 = l1 * l1 * (b12**2 - 1) + a12
        d3 = l1 * l1 * (b13**2 - 1) + a13
        l2 = l1 * b12 + s2 * np.sqrt(np.maximum(d2, 0))
        l3 = l1 * b13 + s3 * np.sqrt(np.maximum(d3, 0))
        return l2, l3

    def f(l1, s2, s3):
        l2, l3 = depths(l1, s2, s3)
        return l2 * l2 - 2 * b23 * l2 * l3 + l3 * l3 - a23

    grid = np.linspace(1e-9, lmax * (1 - 1e-12), 20001)
    out = []
    for s2 in (-1, 1):
        for s3 in (-1, 1):
            v = f(grid, s2, s3)
            for k in np.nonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)[0]:
                l1 = brentq(f, grid[k], grid[k + 1], args=(s2, s3), xtol=1e-15, rtol=1e-15)
                l2, l3 = depths(l1, s2, s3)
                if l2 > 0 and l3 > 0:
                    out.append(np.array([l1, l2, l3]))
    return out


def test_p3p_degenerate_inputs():
    X = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])  # collinear
    U = np.array([[0.0, 0, 1], [0.1, 0, 1], [0.2, 0, 1]])
    assert _core.p3p(X, U) == []
    X = np.array([[0.0, 0, 0], [0, 0, 0], [1, 1, 0]])  # coincident
    assert _core.p3p(X, U) == []
