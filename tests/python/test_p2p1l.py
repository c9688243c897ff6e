"""P2P1L's closed form (src/geometry/p2p1l.cc) against the generic six-plane solver on the same
sample (sospnp._core._minimal_pnpl(..., generic=True)) and the six plane equations written
here: the true pose on exact samples, the same poses on random ("outlier") samples, every pose
a real root (lambda of either sign), and near-degenerate samples, which the generic solver
takes, returning no pose that is not a root.

The harness behind docs/lines.md's miss counts ("P2P1L in closed form"):

    python tests/python/test_p2p1l.py 100000
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
solve = sospnp._core._minimal_pnpl

BOX = (np.array([-2.0, -1.5, 4.0]), np.array([2.0, 1.5, 8.0]))  # bench/bench_minimal.py's


def unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def rotation(rng):
    q = unit(rng.normal(size=4))
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def sample(rng, Xc=None, Lc=None):
    """Two points and a line in the camera-frame box, seen exactly from a random pose."""
    R, t = rotation(rng), rng.uniform(-1, 1, 3)
    Xc = rng.uniform(*BOX, (2, 3)) if Xc is None else Xc
    Lc = rng.uniform(*BOX, (1, 2, 3)) if Lc is None else Lc
    d = dict(U=unit(Xc), N=unit(np.cross(Lc[:, 0], Lc[:, 1])), R=R, t=t)
    d["X"] = (Xc - t) @ R  # world = R^T (camera - t)
    d["L"] = np.ascontiguousarray((Lc - t) @ R)
    return d


def run(d, generic=False):
    return solve(d["X"], d["U"], d["L"], d["N"], generic=generic)


def residual(d, R, t):
    """The six plane equations as distances: each point to its ray (a line through the centre),
    each line point to the interpretation plane; relative to 1 + |t|."""
    Xc = d["X"] @ R.T + t
    u = unit(d["U"])
    ray = np.linalg.norm(np.cross(u, Xc), axis=1)
    plane = (d["L"][0] @ R.T + t) @ unit(d["N"][0])
    return max(ray.max(), np.abs(plane).max()) / (1 + np.linalg.norm(t))


def has(sols, R, t, tol):
    return any(np.linalg.norm(R - R2) < tol and np.linalg.norm(t - t2) < tol for R2, t2 in sols)


def same_set(a, b, tol=1e-6):
    return all(has(b, R, t, tol) for R, t in a) and all(has(a, R, t, tol) for R, t in b)


def misses(count, seed, tol=1e-6):
    """Exact samples where the true pose (within tol, Frobenius / Euclidean, bench_minimal's
    rule) is not among the poses: (closed form, generic solver)."""
    rng = np.random.default_rng(seed)
    closed = generic = 0
    for _ in range(count):
        d = sample(rng)
        closed += not has(run(d), d["R"], d["t"], tol)
        generic += not has(run(d, generic=True), d["R"], d["t"], tol)
    return closed, generic


def test_true_pose_on_exact_samples_not_worse_than_generic():
    closed, generic = misses(3000, seed=1)
    assert closed <= generic, (closed, generic)
    assert closed == 0, closed


def test_poses_are_roots_in_sign_pairs():
    """Every pose solves the six equations; with (R, t) comes the pose whose lambda_i are all
    negated (the interpretation plane's normal turned over), so counts are 0, 2 or 4."""
    rng = np.random.default_rng(2)
    counts = set()
    for trial in range(400):
        d = sample(rng)
        if trial % 2:
            d["U"], d["N"] = rng.normal(size=(2, 3)), rng.normal(size=(1, 3))
        sols = run(d)
        counts.add(len(sols))
        lams = []
        for R, t in sols:
            assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12
            assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
            assert residual(d, R, t) < 1e-9
            lams.append(np.einsum("ij,ij->i", d["X"] @ R.T + t, unit(d["U"])))
        for lam in lams:
            assert any(np.abs(lam + other).max() < 1e-6 * (1 + np.abs(lam).max()) for other in lams)
    assert counts <= {0, 2, 4}, counts
    assert 4 in counts and 0 in counts


def test_agrees_with_the_generic_solver():
    """The same set of poses as the generic six-plane solver, on exact and random samples."""
    rng = np.random.default_rng(3)
    disagree = 0
    for trial in range(1000):
        d = sample(rng)
        if trial % 2:
            d["U"], d["N"] = rng.normal(size=(2, 3)), rng.normal(size=(1, 3))
        disagree += not same_set(run(d), run(d, generic=True))
    assert disagree <= 2, disagree  # rounding may lose a near-double root in either


def test_lengths_of_bearings_and_normal_do_not_matter():
    rng = np.random.default_rng(4)
    for _ in range(50):
        d = sample(rng)
        e = dict(d, U=d["U"] * np.array([[3.7], [0.02]]), N=-0.3 * d["N"])
        assert len(run(d)) == 4 and same_set(run(d), run(e), tol=1e-9)


def degenerate_samples(rng):
    """Exact samples on or near a case the closed form hands to the generic solver."""
    Xc = rng.uniform(*BOX, (2, 3))
    Lc = rng.uniform(*BOX, (1, 2, 3))
    on_line = 0.3 * Lc[0, 0] + 0.7 * Lc[0, 1]
    yield "ray in the plane", sample(rng, Xc=np.stack([on_line, Xc[1]]), Lc=Lc)
    near = Xc.copy()
    near[0] = on_line + 1e-6 * rng.normal(size=3)
    yield "ray nearly in the plane", sample(rng, Xc=near, Lc=Lc)
    nu = unit(np.cross(Lc[0, 0], Lc[0, 1]))
    yield "points across the plane", sample(rng, Xc=np.stack([Xc[0], Xc[0] + 0.8 * nu]), Lc=Lc)
    yield "one ray for both", sample(rng, Xc=np.stack([Xc[0], 1.3 * Xc[0]]), Lc=Lc)
    yield "coincident points", sample(rng, Xc=np.stack([Xc[0], Xc[0]]), Lc=Lc)
    d = sample(rng, Xc=Xc, Lc=Lc)
    d["L"][0, 1] = d["L"][0, 0]  # no plane: any normal through the point
    yield "line of one point", d


@pytest.mark.parametrize("seed", range(20))
def test_degenerate_samples_return_no_wrong_pose(seed):
    rng = np.random.default_rng(100 + seed)
    for name, d in degenerate_samples(rng):
        sols = run(d)
        for R, t in sols:
            assert residual(d, R, t) < 1e-8, name
        if name in ("ray nearly in the plane", "one ray for both"):  # finitely many poses
            assert has(sols, d["R"], d["t"], 1e-6), name
            if name == "one ray for both":
                assert same_set(sols, run(d, generic=True)), name


def main(argv):
    count = int(argv[1]) if len(argv) > 1 else 100000
    closed, generic = misses(count, seed=11)
    print(
        f"{count} exact samples (bench_minimal's box), true pose missed (1e-6): "
        f"closed form {closed}, generic solver {generic}"
    )


if __name__ == "__main__":
    main(sys.argv)
