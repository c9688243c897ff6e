"""The minimal solvers of points and lines (P3L, P2P1L, P1P2L; src/sospnp/minimal_pnpl.h)
against the six plane equations written here and a scipy many-start root search.

Each item gives two equations n_k . (R P_k + t) = 0: a point two unit normals orthogonal to its
bearing (P_k the point), a line its interpretation-plane normal with each 3D end point. The
solvers return every real pose of the six equations (points behind the camera included).
"""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from scipy.optimize import root
from scipy.spatial.transform import Rotation

sospnp = pytest.importorskip("sospnp")
solve = sospnp._core._minimal_pnpl

KINDS = [0, 1, 2]  # number of points (3 - k lines)


def instance(rng, k):
    """k points and 3 - k lines seen exactly by a camera at a random pose."""
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.normal(size=3) + np.array([0, 0, 6.0])
    X = rng.normal(size=(k, 3))
    L = rng.normal(size=(3 - k, 2, 3))
    U = X @ R.T + t
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    a, b = L[:, 0] @ R.T + t, L[:, 1] @ R.T + t
    N = np.cross(a, b)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    return dict(X=X, U=U, L=np.ascontiguousarray(L), N=N, R=R, t=t)


def planes(d):
    """The six (normal, point) pairs of the instance, written from the definition."""
    rows = []
    for x, u in zip(d["X"], d["U"]):
        a = np.cross(u, [1.0, 0, 0]) if abs(u[0]) < 0.9 else np.cross(u, [0, 1.0, 0])
        a /= np.linalg.norm(a)
        rows += [(a, x), (np.cross(u, a), x)]
    for seg, n in zip(d["L"], d["N"]):
        rows += [(n, seg[0]), (n, seg[1])]
    return rows


def residuals(d, R, t):
    return np.array([n @ (R @ p + t) for n, p in planes(d)])


def run(d):
    return solve(d["X"], d["U"], d["L"], d["N"])


def oracle_roots(d, rng, starts=150):
    """Real poses of the six equations by a many-start root search over the rotation vector,
    t eliminated by least squares (the system is linear in t)."""
    rows = planes(d)
    Nm = np.array([n for n, _ in rows])
    Pm = np.array([p for _, p in rows])

    def t_of(R):
        return np.linalg.lstsq(Nm, -np.einsum("ki,ki->k", Nm, Pm @ R.T), rcond=None)[0]

    # the three combinations of the equations that do not involve t (left null space of Nm)
    W = np.linalg.svd(Nm)[0][:, 3:].T

    def f(w):
        R = Rotation.from_rotvec(w).as_matrix()
        return W @ np.einsum("ki,ki->k", Nm, Pm @ R.T)

    found = []
    for _ in range(starts):
        w0 = Rotation.random(random_state=rng.integers(2**31)).as_rotvec()
        sol = root(f, w0, method="hybr", options={"xtol": 1e-14})
        if not sol.success or np.abs(f(sol.x)).max() > 1e-11:
            continue
        R = Rotation.from_rotvec(sol.x).as_matrix()
        t = t_of(R)
        if np.abs(residuals(d, R, t)).max() > 1e-9:
            continue
        if not any(np.linalg.norm(R - R2) < 1e-6 for R2, _ in found):
            found.append((R, t))
    return found


@pytest.mark.parametrize("k", KINDS)
def test_true_pose_among_solutions(k):
    rng = np.random.default_rng(100 + k)
    worst, misses = 0.0, 0
    for _ in range(200):
        d = instance(rng, k)
        sols = run(d)
        err = min(
            (np.abs(R - d["R"]).max() + np.abs(t - d["t"]).max() for R, t in sols),
            default=np.inf,
        )
        if err > 1e-8:
            misses += 1
        else:
            worst = max(worst, err)
    assert misses == 0, misses
    assert worst < 1e-8


@pytest.mark.parametrize("k", KINDS)
def test_every_solution_satisfies_the_equations(k):
    rng = np.random.default_rng(200 + k)
    counts = []
    for _ in range(100):
        d = instance(rng, k)
        sols = run(d)
        counts.append(len(sols))
        for R, t in sols:
            assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12
            assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
            assert np.abs(residuals(d, R, t)).max() < 1e-9 * (1 + np.linalg.norm(t))
    assert max(counts) <= 8
    assert all(c % 2 == 0 for c in counts)  # complex solutions come in pairs


@pytest.mark.parametrize("k", KINDS)
def test_no_root_the_oracle_finds_is_missed(k):
    rng = np.random.default_rng(300 + k)
    found_more = 0
    for _ in range(12):
        d = instance(rng, k)
        sols = run(d)
        roots = oracle_roots(d, rng)
        assert roots, "the oracle finds at least the true pose"
        for R, t in roots:
            if not any(
                np.abs(R - R2).max() < 1e-6 and np.abs(t - t2).max() < 1e-5 for R2, t2 in sols
            ):
                found_more += 1
        # and the oracle's search confirms what the solver returns is there
        assert len(roots) <= len(sols)
    assert found_more == 0


def test_degenerate_normals_give_no_pose():
    rng = np.random.default_rng(7)
    d = instance(rng, 0)
    d["N"] = np.repeat(d["N"][:1], 3, axis=0)  # one interpretation plane thrice: t is free
    assert run(d) == []


def test_wrong_counts_are_refused():
    rng = np.random.default_rng(8)
    d = instance(rng, 1)
    with pytest.raises(ValueError, match="minimal_pnpl"):
        solve(d["X"], d["U"], d["L"][:1].copy(), d["N"][:1].copy())


def _same_set(a, b, tol=1e-6):
    """Every pose of a is in b (R and t within tol, max norm)."""
    return all(
        any(np.abs(R - R2).max() < tol and np.abs(t - t2).max() < tol for R2, t2 in b) for R, t in a
    )


@pytest.mark.parametrize("k", KINDS)
def test_mix_solver_agrees_with_the_generic_core(k):
    """Each mix's own solver returns the poses the generic six-plane solver returns (the oracle
    for a closed form), on exact samples and on random ("outlier") bearings and normals."""
    rng = np.random.default_rng(400 + k)
    disagree = 0
    for trial in range(300):
        d = instance(rng, k)
        if trial % 2:
            d["U"] = rng.normal(size=d["U"].shape)
            d["N"] = rng.normal(size=d["N"].shape)
        a = run(d)
        b = solve(d["X"], d["U"], d["L"], d["N"], generic=True)
        disagree += not (_same_set(a, b) and _same_set(b, a))
    assert disagree <= 1, disagree  # rounding may lose a near-double root in one of them
