"""The wedge branch and bound closes where it used to stop at best_found (docs/wedges.md).

``data/wedges_closure.json``: wide-FOV (120 deg) non-tight instances, n = 20-40, from
``bench/bench_wedges.py`` (data fitted to a rotated Choi-Lam form plus beta |q|^4 plus a small
sum of squares: several local minima within ~1e-6 relative of the global one, with different
counts of points in front). Before the box branch and bound and its tie target they all ended
``best_found`` with a relative gap of 1.1e-6 .. 1.9e-6 (just above the 1e-6 tolerance): the pose
returned was a tie within tolerance of the minimum with more points in front, and the wedges'
bound stopped at the minimum less the tolerance.

Oracles, none of them sospnp's: (1) the minimum of Eq. (1) over rotations with t eliminated, by
many-start BFGS (scipy) on the rotation vector with Eq. (1) evaluated directly from the points
and bearings, together with oracles.global_min_oracle (many-start Riemannian Newton on the
quartic); (2) cvxpy's 10x10 bound (Algorithm 1): below that minimum by more than 1e-4 relative,
so the certificate cannot be Algorithm 1's.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import oracles as O
import pytest
import sospnp
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

DATA_FILE = Path(__file__).resolve().parent / "data" / "wedges_closure.json"
INSTANCES = json.loads(DATA_FILE.read_text())["instances"]
IDS = [f"{d['group'].replace(' ', '')}-seed{d['seed']}" for d in INSTANCES]


def eq1_min_rotations(X, U, starts=24, seed=0):
    """Many-start minimum of Eq. (1) over R (t = its optimum for R, in closed form)."""

    def f(r):
        R = Rotation.from_rotvec(r).as_matrix()
        return O.eq1_cost(R, O.optimal_t(R, X, U), X, U)

    rng = np.random.default_rng(seed)
    runs = [
        minimize(f, r0, method="BFGS", options={"gtol": 1e-10, "maxiter": 500})
        for r0 in Rotation.random(starts, random_state=rng).as_rotvec()
    ]
    best = min(runs, key=lambda res: res.fun)
    polished = minimize(
        f, best.x, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-16, "maxiter": 4000}
    )
    return float(min(best.fun, polished.fun))


@pytest.fixture(scope="module")
def oracle_minima():
    out = {}
    for d, name in zip(INSTANCES, IDS):
        X, U = np.asarray(d["points3d"]), np.asarray(d["bearings"])
        newton = O.global_min_oracle(X, U, seed=0)["cost"]
        out[name] = min(newton, eq1_min_rotations(X, U))
    return out


def test_fixture_shape():
    assert len(INSTANCES) >= 5
    for d in INSTANCES:
        assert d["status_before"] == "best_found"
        assert 1e-6 < d["rel_gap_before"] < 1e-5
        assert len(d["points3d"]) == d["n"] >= 20
        U = np.asarray(d["bearings"])
        # inside the 120 x 120 degree field of view
        assert np.all(U[:, 2] > 0)
        assert np.max(np.abs(U[:, :2] / U[:, 2:])) <= np.tan(np.radians(60)) + 1e-12


@pytest.mark.parametrize("k", range(len(INSTANCES)), ids=IDS)
def test_now_certified_at_the_oracle_minimum(k, oracle_minima):
    d = INSTANCES[k]
    X, U = np.asarray(d["points3d"]), np.asarray(d["bearings"])
    fmin = oracle_minima[IDS[k]]
    r = sospnp.solve_pnp(X, bearings=U)
    tol = 1e-9 * r.cost_scale + 1e-6 * r.cost  # the default certificate tolerance
    assert r.status in ("certified", "multiple_minima"), (r.status, r.rel_gap)
    assert r.n_sdps <= 1 + 64  # Algorithm 1 and the default budget (SolveOptions::max_wedges)
    if r.status == "certified":
        assert r.certified and r.certificate == "wedges"
    # the rigorous bound is never above the oracle's minimum ...
    assert r.lower_bound <= fmin + 1e-10 * fmin
    # ... and the pose returned attains it to the tolerance (it may be a tie with more points
    # in front, never below the minimum beyond rounding)
    assert fmin - 1e-10 * fmin <= r.cost <= fmin + tol
    assert r.cost - r.lower_bound <= tol
    # Eq. (1) at the pose returned, evaluated here
    assert abs(O.eq1_cost(r.R, r.t, X, U) - r.cost) <= 1e-9 * r.cost


@pytest.mark.parametrize("k", range(len(INSTANCES)), ids=IDS)
def test_algorithm1_not_tight(k, oracle_minima):
    d = INSTANCES[k]
    X, U = np.asarray(d["points3d"]), np.asarray(d["bearings"])
    fmin = oracle_minima[IDS[k]]
    gamma = O.sdp_bound_cvxpy(X, U)
    assert (fmin - gamma) / fmin > 1e-4
    r = sospnp.solve_pnp(X, bearings=U, method="relaxation")
    assert not r.certified
    assert r.lower_bound <= fmin


def test_deterministic_across_threads():
    d = INSTANCES[0]
    X, U = np.asarray(d["points3d"]), np.asarray(d["bearings"])
    a = sospnp.solve_pnp(X, bearings=U, num_threads=1)
    b = sospnp.solve_pnp(X, bearings=U, num_threads=4)
    assert a.status == b.status and a.n_sdps == b.n_sdps
    assert a.lower_bound == b.lower_bound and a.cost == b.cost
    np.testing.assert_array_equal(a.R, b.R)
