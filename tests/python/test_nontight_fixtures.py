"""Fixtures on which Algorithm 1 (the 10x10 SOS relaxation) is NOT tight.

``data/nontight.json`` holds PnP instances (8 <= n <= 30 points, unit bearings, unit
weights) built by ``nontight.py`` (docs/certificates.md): the data are fitted so that the
reduced cost p4(q) = r(q)^T P r(q) is proportional to  Choi-Lam(O q)/||.|| + beta |q|^4 +
eps * (small random SOS quartic), a positive quartic that is not a sum of squares. On them the
SOS bound gamma lies strictly below the true minimum: (true_min - gamma)/true_min is about
3e-3 .. 8e-3 for every instance. Each instance has a unique global minimiser; the
other six or seven local minima (the perturbed Choi-Lam zeros) are only ~5e-5 .. 4e-4 relative
above it, so a solver that is not exact can easily return a wrong one.

Bearings all have u_z > 0 (inside a 90 x 90 degree field of view for n >= 12, wider for
n = 8, 10); at the optimum only some of the points are in front of the camera (the data are
outlier-like). Per instance the JSON records: points3d, bearings, true_min (heavy many-start
oracle), true_q / true_t (the minimiser, (w,x,y,z) Hamilton, x_cam = R X + t), gamma_cvxpy /
rel_gap_cvxpy (cvxpy + Clarabel), gamma_sospnp / rel_gap_sospnp / lower_bound_sospnp /
cost_sospnp / certified_sospnp (sospnp method="relaxation" at generation time), second_min_rel
and the construction parameters. Regenerate with ``python tests/python/nontight.py``.

This module checks (a) the oracle minimum is reproduced, (b) cvxpy's 10x10 bound is below it by
more than 1e-3 relative (the relaxation really is not tight), (c) sospnp's method="relaxation"
does not claim a certificate, its rigorous lower_bound stays below the true minimum and its cost
is not below it.

Left for later (another engineer): tests of method="auto" and method="slices" on these
fixtures -- those are expected to reach the true minimum (``true_min``, ``true_q``) and, unlike
method="relaxation", to certify it (or to report honestly that they cannot).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import oracles as O
import pytest
from helpers import depth_forms, tol_cost

DATA_FILE = Path(__file__).resolve().parent / "data" / "nontight.json"
MIN_REL_GAP = 1e-3


def _load():
    doc = json.loads(DATA_FILE.read_text())
    out = []
    for d in doc["instances"]:
        d = dict(d)
        d["points3d"] = np.asarray(d["points3d"], dtype=float)
        d["bearings"] = np.asarray(d["bearings"], dtype=float)
        d["true_q"] = np.asarray(d["true_q"], dtype=float)
        d["true_t"] = np.asarray(d["true_t"], dtype=float)
        out.append(d)
    return out


INSTANCES = _load()
IDS = [f"seed{d['seed']}-n{d['n']}" for d in INSTANCES]


def _scale(d):
    P, _ = O.cost_matrix(d["points3d"], d["bearings"])
    return O.cost_scale(P)


def test_fixture_file_shape():
    assert len(INSTANCES) >= 5
    for d in INSTANCES:
        X, U = d["points3d"], d["bearings"]
        n = len(X)
        assert 8 <= n <= 30 and d["n"] == n
        assert X.shape == (n, 3) and U.shape == (n, 3)
        assert np.all(np.isfinite(X)) and np.all(np.isfinite(U))
        assert np.abs(np.linalg.norm(U, axis=1) - 1.0).max() < 1e-14
        assert U[:, 2].min() > 0.0  # bearings in front of the camera
        assert d["true_min"] > 0
        assert d["rel_gap_cvxpy"] > MIN_REL_GAP and d["rel_gap_sospnp"] > MIN_REL_GAP
        assert d["certified_sospnp"] is False


@pytest.mark.parametrize("d", INSTANCES, ids=IDS)
def test_oracle_minimum_reproduced(d):
    X, U = d["points3d"], d["bearings"]
    tm = d["true_min"]
    scale = _scale(d)
    tol = tol_cost(tm, scale)
    # the stored minimiser attains the stored minimum (Eq. 1, optimal t)
    R = O.quat_to_rotmat(d["true_q"])
    t = O.optimal_t(R, X, U)
    assert np.abs(t - d["true_t"]).max() <= 1e-9 * (1.0 + np.abs(t).max())
    assert abs(O.eq1_cost(R, t, X, U) - tm) <= tol
    # an independent many-start run (another seed than the generator's) finds the same minimum
    o = O.global_min_oracle(X, U, seed=7, n_samples=100_000, n_starts=60)
    assert abs(o["cost"] - tm) <= tol, (
        f"oracle minimum {o['cost']!r} != stored true_min {tm!r} "
        f"(rel diff {(o['cost'] - tm) / tm:.3e})"
    )
    assert O.rotation_angle_between(o["R"], R) < 1e-6, "a different global minimiser"


@pytest.mark.parametrize("d", INSTANCES, ids=IDS)
def test_cvxpy_bound_strictly_below_minimum(d):
    X, U = d["points3d"], d["bearings"]
    tm = d["true_min"]
    g = O.sdp_bound_cvxpy(X, U, solver="CLARABEL")
    rel = (tm - g) / tm
    assert rel > MIN_REL_GAP, f"cvxpy gamma {g!r} vs true_min {tm!r}: rel gap {rel:.3e}"
    # and it is the bound recorded in the fixture (Clarabel's default accuracy)
    assert abs(g - d["gamma_cvxpy"]) <= 1e-6 * tm


@pytest.mark.parametrize("d", INSTANCES, ids=IDS)
def test_relaxation_not_certified(d):
    sospnp = pytest.importorskip("sospnp")
    X, U = d["points3d"], d["bearings"]
    tm = d["true_min"]
    res = sospnp.solve_pnp(X, bearings=U, method="relaxation")
    scale = _scale(d)
    tiny = tol_cost(tm, scale)
    # basic consistency of the result (helpers.check_result is not used here: its depth check
    # counts z > 0, sospnp documents n_positive_depth as u_i . (R X_i + t) > 0, and on these
    # outlier-like data the two differ at most poses)
    assert abs(res.cost - O.eq1_cost(res.R, res.t, X, U)) <= tol_cost(res.cost, scale)
    assert abs(res.gap - (res.cost - res.lower_bound)) <= 1e-12 * scale + 1e-9 * abs(res.gap)
    where = (
        f"seed {d['seed']} n={d['n']}: true_min {tm!r}, cost {res.cost!r}, gamma {res.gamma!r}, "
        f"lower_bound {res.lower_bound!r}, gap {res.gap!r}, status {res.status!r}"
    )
    assert not res.certified, f"{where}: certified on a non-tight instance"
    assert res.status != "certified", where
    assert res.lower_bound <= tm + tiny, f"{where}: lower_bound above the true minimum"
    assert res.cost >= tm - tiny, f"{where}: cost below the true minimum (oracle wrong?)"
    # sospnp's own SDP value agrees that the relaxation is not tight
    assert (tm - res.gamma) / tm > MIN_REL_GAP, f"{where}: gamma within 1e-3 of the minimum"
    assert res.gap >= res.cost - tm - tiny, where


# --------------------------------------------------------------------------------------------
# The localized block SDP (src/sos/localized.cc: 10x10 + K 4x4 blocks, solved block by block)
# against a generic solver (cvxpy + Clarabel) on the same problem.
# --------------------------------------------------------------------------------------------


def _wedge_form(t1, t2):
    a = np.array([-np.sin(t1), np.cos(t1)])
    b = np.array([np.sin(t2), -np.cos(t2)])
    G = np.zeros((4, 4))
    G[2:, 2:] = 0.5 * (np.outer(a, b) + np.outer(b, a))
    return G


def _product_map(M):
    """35 x 16 map: vec(S) -> coefficients of (q^T S q)(q^T M q)."""
    index = {m: i for i, m in enumerate(O.QUARTIC_MONOMIALS)}
    L = np.zeros((35, 16))
    for a in range(4):
        for b in range(4):
            for c in range(4):
                for e in range(4):
                    ex = [0] * 4
                    for k in (a, b, c, e):
                        ex[k] += 1
                    L[index[tuple(ex)], 4 * a + b] += M[c, e]
    return L


def _localized_cvxpy(coeffs, forms):
    """max gamma s.t. p4 - gamma |q|^4 = v^T B v + sum_j (q^T S_j q) c_j(q), B, S_j PSD."""
    import cvxpy as cp

    B = cp.Variable((10, 10), symmetric=True)
    g = cp.Variable()
    Ss = [cp.Variable((4, 4), symmetric=True) for _ in forms]
    expr = O.gram_map() @ cp.vec(B, order="C")
    for S, M in zip(Ss, forms):
        expr = expr + _product_map(M) @ cp.vec(S, order="C")
    cons = [B >> 0] + [S >> 0 for S in Ss] + [expr == coeffs - g * O.norm4_coefficients()]
    prob = cp.Problem(cp.Maximize(g), cons)
    prob.solve(solver="CLARABEL")
    assert prob.status == "optimal", prob.status
    return float(g.value)


@pytest.mark.parametrize("d", INSTANCES, ids=IDS)
def test_localized_bound_matches_cvxpy(d):
    """The block SDP's optimum equals Clarabel's on the same problem (the 3 most negative depths
    at the global minimiser, with and without a wedge holding it; Clarabel agrees to ~3e-9 and
    the same problems with one constraint's sign flipped differ by ~1e-3), its rigorous bound is
    below it, and a thin wedge about the minimiser lifts the bound above Algorithm 1's."""
    sospnp = pytest.importorskip("sospnp")
    X, U = d["points3d"], d["bearings"]
    P, _ = O.cost_matrix(X, U)
    s = O.cost_scale(P)
    coeffs = O.quartic_coefficients(P / s)
    forms = depth_forms(X, U)
    q = d["true_q"]
    worst = [int(i) for i in np.argsort([q @ M @ q for M in forms])[:3]]
    phi = np.arctan2(q[3], q[2]) % np.pi  # the wedge angle of the minimiser
    cases = [(worst, None), (worst[:1], (phi - 0.3, phi + 0.4)), ([], (phi - 0.5, phi + 0.2))]
    for pts, wedge in cases:
        gamma, lb, iters, status, units = sospnp._core._localized_bound(X, U, pts, wedge)
        ref_forms = [forms[i] for i in pts] + ([_wedge_form(*wedge)] if wedge else [])
        ref = _localized_cvxpy(coeffs, ref_forms)
        ours = gamma * units / s  # in the test's normalisation (P / cost_scale)
        where = f"seed {d['seed']} points {pts} wedge {wedge}: ours {ours!r} cvxpy {ref!r}"
        assert status == 0 and iters > 0, where
        assert abs(ours - ref) <= 1e-7 * max(1.0, abs(ref)), where
        assert lb * units / s <= ref + 1e-7, where  # rigorous: never above the optimum
        assert lb * units / s >= ref - 1e-7, where  # and tight at convergence
    # the tests above can fail: a wedge of width pi about the minimiser changes the value
    g_all, *_ = sospnp._core._localized_bound(X, U, [], (phi - 0.01, phi + 0.01))
    g_alg1 = sospnp.solve_pnp(X, bearings=U, method="relaxation").gamma
    assert g_all * units > g_alg1 + 1e-9 * s  # a thin wedge is a real constraint
