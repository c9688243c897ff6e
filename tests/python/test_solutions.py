"""PnPResult.solutions (include/sospnp/types.h): the pose returned first, then the other minima
found by increasing cost, no two the same minimum (issue 24 item 5: exact duplicates were listed).

Independent checks: pairwise rotation angles and costs of the listed minima (recomputed here from
R, not from the solver's q or cost); the minima of a many-start Riemannian Newton search of
Eq. (1) (tests/python/oracles.py) that three noise-free points put in front of the camera, which
P3P makes the solver list, are all in `solutions`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import oracles as O
import pytest
from reliability_checks import check_solutions, rotation_angle

sospnp = pytest.importorskip("sospnp")

DATA = Path(__file__).resolve().parent / "data"


def _cases():
    rng = np.random.default_rng(20261224)
    for kind in ("ordinary", "planar", "quasi_singular"):
        for n in (3, 4, 6, 12):
            for noise in (0.0, 1.0):
                for _ in range(3):
                    yield f"{kind}.{n}.{noise}", O.make_instance(rng, kind, n, noise)


@pytest.mark.parametrize("method", ["auto", "relaxation", "slices"])
def test_solutions_distinct_sorted_pose_first(method):
    planar_ties = 0
    for where, inst in _cases():
        res = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method=method)
        check_solutions(res)
        sols = res.solutions
        # the pose's fields are solutions[0]'s bit for bit; each cost is Eq. (1) at its pose
        for s in sols:
            c = O.eq1_cost(s.R, s.t, inst["points3d"], inst["bearings"])
            assert abs(s.cost - c) <= 1e-9 * max(c, 1e-12 * res.cost_scale), where
        planar_ties += any(s.cost < sols[0].cost for s in sols[1:])
    # the rule matters: on noise-free planar scenes the mirror twin (points behind) can cost a
    # rounding error less than the pose returned, and is then listed after it
    if method != "slices":
        assert planar_ties >= 1


def test_behind_camera_fixture_no_duplicate():
    # The fixture of issue 24 item 5: the pose in front was listed twice.
    d = json.loads((DATA / "behind_camera_quasi_n4.json").read_text())
    res = sospnp.solve_pnp(np.array(d["points3d"]), bearings=np.array(d["bearings"]))
    check_solutions(res)
    assert len(res.solutions) >= 2
    qs = np.array([s.q for s in res.solutions])
    dots = np.abs(qs @ qs.T)[np.triu_indices(len(qs), 1)]
    assert (dots < 1 - 1e-15).all()  # no two quaternions equal up to sign


def test_rig_solutions_distinct():
    rng = np.random.default_rng(11)
    for n in (3, 4, 8, 20):
        for noise in (0.0, 0.01):
            for _ in range(4):
                R, t = O.quat_to_rotmat(O.uniform_quaternions(rng, 1)[0]), rng.uniform(-1, 1, 3)
                C = rng.uniform(-0.5, 0.5, (n, 3))  # ray origins (rig frame)
                Xr = C + rng.uniform(-2, 2, (n, 3)) + [0, 0, 6]
                U = Xr - C + noise * rng.standard_normal((n, 3))
                X = (Xr - t) @ R  # world points: x_rig = R X + t
                res = sospnp.solve_generalized_pnp(X, U, C)
                check_solutions(res)
                for s in res.solutions:  # Eq. (1) with origins at each listed pose
                    u = U / np.linalg.norm(U, axis=1, keepdims=True)
                    d = X @ s.R.T + s.t - C
                    r = d - u * (u * d).sum(1, keepdims=True)
                    c = float((r * r).sum())
                    assert abs(s.cost - c) <= 1e-9 * c + 1e-12 * res.cost_scale


def test_many_start_minima_in_solutions():
    """Three noise-free points: every minimum of Eq. (1) with the three points in front (cost 0,
    the P3P poses) found by 300 Newton starts over S^3 is listed, to 1e-6 rad."""
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(8):
        inst = O.make_instance(rng, "ordinary", 3, 0.0)
        X, U = inst["points3d"], inst["bearings"]
        P, _ = O.cost_matrix(X, U)
        scale = np.trace(P)
        res = sospnp.solve_pnp(X, bearings=U)
        check_solutions(res)
        found = []
        for q0 in O.uniform_quaternions(rng, 300):
            q, f, g, _ = O.riemannian_newton(P, q0)
            if not (f <= 1e-14 * scale and g <= 1e-9 * scale):
                continue
            R = O.quat_to_rotmat(q)
            t = O.optimal_t(R, X, U)
            if O.n_positive_depth(R, t, X, U) != 3:
                continue
            if all(rotation_angle(R, F) > 1e-6 for F in found):
                found.append(R)
        assert found
        for R in found:
            near = min(rotation_angle(R, s.R) for s in res.solutions)
            assert near < 1e-6, f"a minimum in front at {near:.2e} rad from every solution"
            checked += 1
    assert checked >= 8
