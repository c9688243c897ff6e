"""The closed-form P1P2L (src/geometry/p1p2l.cc: one point, two lines, a binary quartic) against
exact data, the six plane equations written here, and the generic six-plane solver on the same
samples (_minimal_pnpl(generic=True), the oracle).

Equations: the point X on the ray of u (two normals orthogonal to u), each line's two 3D points
in its interpretation plane (normal n_j). Every real pose of them is returned, the point behind
the camera included.
"""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest

sospnp = pytest.importorskip("sospnp")
solve = sospnp._core._minimal_pnpl


def observe(d):
    """Exact bearing and plane normals of the world items under the instance's pose."""
    R, t = d["R"], d["t"]
    x = d["X"] @ R.T + t
    d["U"] = x / np.linalg.norm(x, axis=1, keepdims=True)
    a, b = d["L"][:, 0] @ R.T + t, d["L"][:, 1] @ R.T + t
    n = np.cross(a, b)
    d["N"] = n / np.linalg.norm(n, axis=1, keepdims=True)
    return d


def instance(rng):
    """One point and two lines seen exactly by a camera at a random pose."""
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.normal(size=3) + np.array([0, 0, 6.0])
    return observe(dict(X=rng.normal(size=(1, 3)), L=rng.normal(size=(2, 2, 3)), R=R, t=t))


def residuals(d, R, t):
    """The six plane equations, from the definition."""
    u = d["U"][0]
    a = np.cross(u, [1.0, 0, 0]) if abs(u[0]) < 0.9 else np.cross(u, [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(u / np.linalg.norm(u), a)
    x = R @ d["X"][0] + t
    out = [a @ x, b @ x]
    for seg, n in zip(d["L"], d["N"]):
        out += [n @ (R @ p + t) / np.linalg.norm(n) for p in seg]
    return np.array(out)


def run(d, generic=False):
    L = np.ascontiguousarray(d["L"])
    return solve(d["X"], d["U"], L, d["N"], generic=generic)


def valid(d, R, t):
    return (
        np.abs(R @ R.T - np.eye(3)).max() < 1e-12
        and abs(np.linalg.det(R) - 1) < 1e-12
        and np.abs(residuals(d, R, t)).max() < 1e-9 * (1 + np.linalg.norm(t))
    )


def contains(a, b, tol=1e-6):
    """Every pose of a is in b (R and t within tol, max norm)."""
    return all(
        any(np.abs(R - R2).max() < tol and np.abs(t - t2).max() < tol for R2, t2 in b) for R, t in a
    )


def test_true_pose_found_and_every_pose_solves_the_equations():
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(500):
        d = instance(rng)
        sols = run(d)
        assert all(valid(d, R, t) for R, t in sols)
        err = min(np.abs(R - d["R"]).max() + np.abs(t - d["t"]).max() for R, t in sols)
        worst = max(worst, err)
    assert worst < 1e-8


@pytest.mark.parametrize("exact", [True, False])
def test_same_poses_as_the_generic_solver(exact):
    """On exact samples and on random ("outlier") bearings and normals. The generic solver can
    lose a near-double root to rounding (44 samples in 100000 exact ones), the closed form keeps
    it: every generic pose is here, and at most one sample has a pose more."""
    rng = np.random.default_rng(12 + exact)
    more, total = 0, 0
    for _ in range(400):
        d = instance(rng)
        if not exact:
            d["U"] = rng.normal(size=(1, 3))
            d["N"] = rng.normal(size=(2, 3))
        a, b = run(d), run(d, generic=True)
        total += len(a)
        assert contains(b, a)
        more += not contains(a, b)
    assert more <= 1
    assert total > 400  # the samples have poses to compare


def test_poses_pair_by_the_half_turn_about_the_planes_common_line():
    """The half-turn H about n_1 x n_2 maps each interpretation plane onto itself: with (R, t)
    the pose (H R, t') solves the equations too, with the point's depth of the other sign. So
    the count is even, at most 8, at most 4 with the point in front, and 8 occurs."""
    rng = np.random.default_rng(13)
    counts = []
    for _ in range(300):
        d = instance(rng)
        sols = run(d)
        counts.append(len(sols))
        a = np.cross(d["N"][0], d["N"][1])
        a /= np.linalg.norm(a)
        H = 2 * np.outer(a, a) - np.eye(3)
        depth = [(R @ d["X"][0] + t) @ d["U"][0] for R, t in sols]
        assert sum(z > 0 for z in depth) <= 4
        for (R, _t), z in zip(sols, depth):
            partners = [z2 for (R2, t2), z2 in zip(sols, depth) if np.abs(H @ R - R2).max() < 1e-9]
            assert len(partners) == 1 and partners[0] == pytest.approx(-z, rel=1e-6, abs=1e-9)
    assert max(counts) == 8 and all(c % 2 == 0 for c in counts)


def _parallel(d, rng):
    d["L"][1, 1] = d["L"][1, 0] + d["L"][0, 1] - d["L"][0, 0]


def _point_on_line(d, rng):
    d["X"][0] = 0.3 * d["L"][1, 0] + 0.7 * d["L"][1, 1]


def _point_near_line(d, rng):
    d["X"][0] = 0.3 * d["L"][1, 0] + 0.7 * d["L"][1, 1] + 1e-6 * rng.normal(size=3)


def _camera_to_world(d, x):
    return (x - d["t"]) @ d["R"]


def _same_plane(d, rng):
    """Line 2 in line 1's interpretation plane."""
    c0, c1 = d["L"][0] @ d["R"].T + d["t"]
    d["L"][1] = _camera_to_world(d, np.array([0.5 * c0 + 0.3 * c1, 1.1 * c1 - 0.4 * c0]))


def _ray_in_plane(d, rng):
    """The point's camera position in line 1's plane (not on the line): well posed."""
    c0, c1 = d["L"][0] @ d["R"].T + d["t"]
    d["X"][0] = _camera_to_world(d, 1.1 * (0.5 * c0 + 0.8 * c1))


def _ray_in_both_planes(d, rng):
    x = d["X"][0] @ d["R"].T + d["t"]
    d["L"][:, 1] = _camera_to_world(d, np.array([1.7 * x, 0.6 * x]))


@pytest.mark.parametrize(
    "make, well_posed",
    [
        (_parallel, True),
        (_ray_in_plane, True),
        (_point_on_line, False),
        (_point_near_line, False),
        (_same_plane, False),
        (_ray_in_both_planes, False),
    ],
)
def test_degenerate_samples_give_no_wrong_pose(make, well_posed):
    rng = np.random.default_rng(14)
    found = 0
    for _ in range(100):
        d = instance(rng)
        make(d, rng)
        sols = run(observe(d))
        assert all(valid(d, R, t) for R, t in sols)
        found += any(np.abs(R - d["R"]).max() < 1e-8 for R, _ in sols)
    if well_posed:
        assert found == 100


def test_bearing_and_normal_lengths_and_signs_do_not_matter():
    rng = np.random.default_rng(15)
    for _ in range(100):
        d = instance(rng)
        a = run(d)
        d["U"] = d["U"] * 3.7
        d["N"] = d["N"] * np.array([[-0.2], [5.0]])
        b = run(d)
        assert len(a) == len(b) and contains(a, b, 1e-9)
