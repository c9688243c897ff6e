"""P3L (src/geometry/p3l.cc: Chen's octic in tan(beta / 2)) on exact, special and degenerate
line triples: against the six plane equations written here, the generic six-plane core
(_minimal_pnpl(..., generic=True)) and a scipy many-start root search (test_minimal_pnpl)."""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from test_minimal_pnpl import oracle_roots

sospnp = pytest.importorskip("sospnp")
Z = np.zeros((0, 3))


def seen(rng, L):
    """The lines L (3, 2, 3) seen exactly by a camera at a random pose in front of them."""
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.normal(size=3) + np.array([0, 0, 6.0])
    a, b = L[:, 0] @ R.T + t, L[:, 1] @ R.T + t
    N = np.cross(a, b)
    return dict(
        X=Z,
        U=Z,
        L=np.ascontiguousarray(L),
        N=N / np.linalg.norm(N, axis=1, keepdims=True),
        R=R,
        t=t,
    )


def p3l(d, generic=False):
    return sospnp._core._minimal_pnpl(Z, Z, d["L"], np.ascontiguousarray(d["N"]), generic=generic)


def residual(d, R, t):
    return max(abs(n @ (R @ p + t)) for seg, n in zip(d["L"], d["N"]) for p in seg)


def assert_poses(d, sols):
    for R, t in sols:
        assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        assert residual(d, R, t) < 1e-9 * (1 + np.linalg.norm(t))


def pose_error(d, sols):
    return min(
        (np.abs(R - d["R"]).max() + np.abs(t - d["t"]).max() for R, t in sols), default=np.inf
    )


def same_poses(a, b, tol=1e-7):
    def has(sols, R, t):
        return any(np.abs(R - R2).max() + np.abs(t - t2).max() < tol for R2, t2 in sols)

    return all(has(b, R, t) for R, t in a) and all(has(a, R, t) for R, t in b)


def general(rng):
    return rng.normal(size=(3, 2, 3))


def coplanar(rng):
    """Three lines in one random plane."""
    B = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    c = rng.normal(size=3)
    return c + rng.normal(size=(3, 2, 2)) @ B[:, :2].T


def two_parallel(rng):
    L = rng.normal(size=(3, 2, 3))
    L[2, 1] = L[2, 0] + rng.uniform(0.5, 2) * (L[1, 1] - L[1, 0])
    return L


def orthogonal(rng):
    """Three mutually orthogonal lines (a Manhattan frame), not through one point."""
    B = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    c = rng.normal(size=(3, 3))
    return np.stack([[c[j], c[j] + B[:, j]] for j in range(3)])


@pytest.mark.parametrize("kind", [general, coplanar, two_parallel, orthogonal])
def test_true_pose_found_and_every_pose_satisfies_the_equations(kind):
    rng = np.random.default_rng(7)
    misses, counts = 0, []
    for _ in range(300):
        d = seen(rng, kind(rng))
        sols = p3l(d)
        assert_poses(d, sols)
        misses += pose_error(d, sols) > 1e-8
        counts.append(len(sols))
    assert misses == 0
    assert max(counts) <= 8


@pytest.mark.parametrize("kind", [general, coplanar, two_parallel, orthogonal])
def test_agrees_with_the_generic_core(kind):
    rng = np.random.default_rng(8)
    differ = 0
    for _ in range(300):
        d = seen(rng, kind(rng))
        differ += not same_poses(p3l(d), p3l(d, generic=True))
    assert differ <= 1  # a near-double root may be lost by one of them


@pytest.mark.parametrize("kind", [general, coplanar, two_parallel])
def test_every_root_of_the_many_start_search_is_returned(kind):
    rng = np.random.default_rng(9)
    for _ in range(6):
        d = seen(rng, kind(rng))
        sols = p3l(d)
        found = oracle_roots(d, rng, starts=120)
        assert found
        for R, _t in found:
            assert any(np.abs(R - R2).max() < 1e-6 for R2, _ in sols)


def test_random_normals_agree_with_the_generic_core():
    """Outlier-like samples: unrelated unit normals, often fewer real poses."""
    rng = np.random.default_rng(10)
    differ, total = 0, 0
    for _ in range(300):
        d = dict(X=Z, U=Z, L=np.ascontiguousarray(general(rng)), N=rng.normal(size=(3, 3)))
        sols = p3l(d)
        assert_poses(d, sols)
        total += len(sols)
        differ += not same_poses(sols, p3l(d, generic=True))
    assert differ <= 1
    assert total > 0


def test_scale_and_order_invariance():
    """Normals and directions of any non-zero length, line end points in either order."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        d = seen(rng, general(rng))
        e = dict(d, N=d["N"] * rng.uniform(0.1, 10, (3, 1)) * rng.choice([-1, 1], (3, 1)))
        e["L"] = np.ascontiguousarray(d["L"][:, ::-1])
        assert same_poses(p3l(d), p3l(e))


@pytest.mark.parametrize("kind", ["parallel", "concurrent"])
def test_undetermined_translation_gives_no_pose(kind):
    """Three parallel lines, or three lines through one point: the exact normals are coplanar
    (t is a continuum), so no pose, never a wrong one."""
    rng = np.random.default_rng(12)
    for _ in range(50):
        c = rng.normal(size=(3, 3))
        if kind == "parallel":
            u = rng.normal(size=3)
            L = np.stack([[c[j], c[j] + u * rng.uniform(0.5, 2)] for j in range(3)])
        else:
            p = rng.normal(size=3)
            L = np.stack([[p, p + c[j]] for j in range(3)])
        d = seen(rng, L)
        assert p3l(d) == []
        assert p3l(d, generic=True) == []


def test_bad_lines_give_no_pose():
    rng = np.random.default_rng(13)
    d = seen(rng, general(rng))
    L = d["L"].copy()
    L[1, 1] = L[1, 0]  # one line's two points coincide
    assert p3l(dict(d, L=np.ascontiguousarray(L))) == []
    N = d["N"].copy()
    N[2] = 0  # a zero normal
    assert p3l(dict(d, N=N)) == []
