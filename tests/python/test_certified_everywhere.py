"""Certified on every input (issue 14): where Algorithm 1 is not tight, the wedge branch and bound
(src/sos/wedges.h) proves the global minimum of Eq. (1); where Eq. (1)'s global minimum puts the
points behind the camera, the in-front bound (src/sos/depth_bound.h) proves the minimum over the
poses with every depth >= 0. ``PnPResult.certificate`` says which proof closed.

Oracles: the non-tight fixtures' heavy many-start minimum (``data/nontight.json``), a fresh
many-start search (``oracles.global_min_oracle``) whose local minima with all depths > 0 give
the in-front minimum from above (a certified bound above it is wrong), and RANSAC's ground truth.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import oracles as O
import pytest
from helpers import depth_forms


def _lowest(res):  # solutions[0] is the pose returned; the lowest minimum by cost
    return min(res.solutions, key=lambda s: s.cost)

sospnp = pytest.importorskip("sospnp")

DATA = Path(__file__).resolve().parent / "data"
REL = 1e-9


def _depths(R, t, X, U):
    return np.einsum("ij,ij->i", U / np.linalg.norm(U, axis=1, keepdims=True), X @ R.T + t)


def _tiny(scale):
    return 1e-12 * scale


def _fixtures():
    doc = json.loads((DATA / "nontight.json").read_text())
    out = []
    for d in doc["instances"]:
        d = dict(d)
        for k in ("points3d", "bearings", "true_q", "true_t"):
            d[k] = np.asarray(d[k], dtype=float)
        R = O.quat_to_rotmat(d["true_q"])
        dep = _depths(R, d["true_t"], d["points3d"], d["bearings"])
        d["front"] = 2 * int((dep > 0).sum()) > d["n"]
        out.append(d)
    return out


FIXTURES = _fixtures()


@pytest.mark.parametrize("d", [d for d in FIXTURES if d["front"]],
                         ids=lambda d: f"seed{d['seed']}-n{d['n']}")
def test_nontight_fixture_certified_by_wedges(d):
    """Algorithm 1 is not tight here (test_nontight_fixtures.py); auto proves the minimum."""
    X, U, tm = d["points3d"], d["bearings"], d["true_min"]
    P, _ = O.cost_matrix(X, U)
    scale = O.cost_scale(P)
    res = sospnp.solve_pnp(X, bearings=U)
    where = (f"seed {d['seed']}: {res.status} {res.certificate} cost {res.cost!r} "
             f"lb {res.lower_bound!r}")
    assert res.status == "certified" and res.certified, where
    assert res.certificate == "wedges", where
    assert abs(res.cost - tm) <= REL * tm, where  # the heavy many-start minimum
    assert abs(abs(float(np.dot(res.q, d["true_q"]))) - 1) < 1e-8, where
    assert res.lower_bound <= tm + _tiny(scale), where  # never above the minimum
    assert res.gap <= 1e-9 * scale + 1e-6 * res.cost, where
    assert 1 < res.n_sdps <= 1 + 64, where
    # Algorithm 1 alone stays uncertified: the paper's method is unchanged
    rel = sospnp.solve_pnp(X, bearings=U, method="relaxation")
    assert not rel.certified and rel.certificate == "none" and rel.n_sdps == 1




def _front_oracle(X, U, seed=0, starts=40):
    """Many-start SLSQP on S^3 with every depth >= 0: (lowest value of Eq. (1) found, q), and
    the largest least depth found (a pose in front exists if it is > 0)."""
    from scipy.optimize import minimize

    P, _ = O.cost_matrix(X, U)
    Ms = depth_forms(X, U)
    rng = np.random.default_rng(seed)
    cons = [{"type": "ineq", "fun": (lambda q, M=M: (q @ M @ q) / (q @ q))} for M in Ms]
    cons.append({"type": "eq", "fun": lambda q: q @ q - 1})
    best, best_q, most = np.inf, None, -np.inf
    for _ in range(starts):
        q0 = rng.normal(size=4)
        q0 /= np.linalg.norm(q0)
        r = minimize(lambda q: O.p4_values(P, (q / np.linalg.norm(q))[None])[0], q0,
                     constraints=cons, method="SLSQP", options=dict(maxiter=500, ftol=1e-15))
        q = r.x / np.linalg.norm(r.x)
        least = min(q @ M @ q for M in Ms)
        most = max(most, least)
        v = O.p4_values(P, q[None])[0]
        if r.success and least >= -1e-9 and v < best:
            best, best_q = v, q
        m = minimize(lambda q: -min((q @ M @ q) / (q @ q) for M in Ms), q0, method="Nelder-Mead",
                     options=dict(maxiter=2000, xatol=1e-10, fatol=1e-12))
        most = max(most, -m.fun)
    return best, best_q, most


@pytest.mark.parametrize("d", [d for d in FIXTURES if not d["front"]],
                         ids=lambda d: f"seed{d['seed']}-n{d['n']}")
def test_nontight_fixture_behind_proven(d):
    """The fixtures whose global minimum has most points behind the camera (outlier-like data,
    Algorithm 1 not tight): where some pose puts every point in front, auto proves the lowest
    such pose (``in_front``, at the many-start constrained minimum); where none does, auto proves
    that (``no_pose_in_front``, status ``behind_camera``) and proves the global minimum of
    Eq. (1), ``solutions[0]``, at the heavy many-start minimum."""
    X, U, tm = d["points3d"], d["bearings"], d["true_min"]
    P, _ = O.cost_matrix(X, U)
    scale = O.cost_scale(P)
    res = sospnp.solve_pnp(X, bearings=U)
    front, front_q, most = _front_oracle(X, U, seed=d["seed"])
    where = (f"seed {d['seed']}: {res.status} {res.certificate} cost {res.cost!r} "
             f"lb {res.lower_bound!r} front oracle {front!r} (least depth {most:.3g})")
    assert res.n_sdps <= 1 + 7 + 64 + 64, where
    if res.certificate == "in_front":
        assert res.status == "certified" and res.certified, where
        assert np.isfinite(front), where  # the oracle finds a pose in front too
        assert np.all(_depths(res.R, res.t, X, U) >= -1e-9), where
        assert res.lower_bound <= front + _tiny(scale), where  # never above the oracle
        assert abs(res.cost - front) <= 1e-6 * front + _tiny(scale), where
        assert res.cost >= tm - _tiny(scale), where  # not below the unconstrained minimum
    else:
        assert res.status == "behind_camera" and not res.certified, where
        assert res.certificate == "no_pose_in_front", where
        assert most < 0 and not np.isfinite(front), where  # the oracle finds none either
        s0 = _lowest(res)
        assert abs(s0.cost - tm) <= REL * tm, where  # the heavy many-start minimum
        assert res.lower_bound <= tm + _tiny(scale), where
        assert s0.cost - res.lower_bound <= 1e-9 * scale + 1e-6 * s0.cost, where  # proven


def test_nontight_behind_fixtures_exercise_both_proofs():
    kinds = {sospnp.solve_pnp(f["points3d"], bearings=f["bearings"]).certificate
             for f in FIXTURES if not f["front"]}
    assert kinds == {"in_front", "no_pose_in_front"}, kinds


def test_relaxation_certificate_field():
    inst = O.make_instance(np.random.default_rng(1), "ordinary", 10, 1.0)
    res = sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"])
    assert res.status == "certified" and res.certificate == "relaxation" and res.n_sdps == 1


def _front_min_oracle(X, U, seed):
    """(lowest local minimum of Eq. (1) with every depth > 0, or None; the oracle's global min)."""
    o = O.global_min_oracle(X, U, seed=seed, n_samples=20000, n_starts=40)
    best = None
    for m in o["minima"]:
        R = O.quat_to_rotmat(m["q"])
        t = O.optimal_t(R, X, U)
        if np.all(_depths(R, t, X, U) > 0) and (best is None or m["cost"] < best):
            best = m["cost"]
    return best, o["cost"]


def _sweep_cases():
    cases = []
    for seed in range(1200):
        rng = np.random.default_rng(seed)
        kind = ("quasi_singular", "planar")[seed % 2]
        n = 4 + seed % 5
        noise = (2.0, 5.0, 10.0)[seed % 3]
        cases.append((seed, O.make_instance(rng, kind, n, noise)))
    return cases


def test_behind_camera_sweep_certified():
    """1200 hard scenes (quasi-singular and planar, n = 4-8, 2-10 px): auto certifies every
    one, the returned pose has every point in front, and where the proof is not Algorithm 1's
    the bound is never above the many-start minimum (in front) by more than rounding."""
    fails, checked, proofs = [], 0, {}
    for seed, inst in _sweep_cases():
        X, U = inst["points3d"], inst["bearings"]
        res = sospnp.solve_pnp(X, inst["points2d"], inst["K"])
        proofs[res.certificate] = proofs.get(res.certificate, 0) + 1
        if res.status not in ("certified", "multiple_minima"):
            fails.append((seed, res.status))
            continue
        d = _depths(res.R, res.t, X, U)
        if res.certificate == "in_front":
            assert np.all(d >= -1e-9 * np.abs(d).max()), seed
        if res.certificate != "relaxation":
            front, glob = _front_min_oracle(X, U, seed)
            P, _ = O.cost_matrix(X, U)
            tiny = 1e-12 * O.cost_scale(P) + 1e-9 * abs(res.cost)
            ref = front if res.certificate == "in_front" else glob
            if ref is not None:
                checked += 1
                assert res.lower_bound <= ref + tiny, (seed, res.certificate, res.lower_bound, ref)
                assert res.cost <= ref + tiny + 1e-6 * ref, (seed, res.cost, ref)
    print(f"\nsweep: {proofs}, oracle-checked {checked}, not certified {len(fails)}: {fails[:10]}")
    assert not fails, f"{len(fails)} of 1200 not certified: {fails[:20]}"
    assert proofs.get("in_front", 0) >= 10  # the sweep does exercise the in-front proof


def test_planar_twin_tie_no_behind_search():
    """A planar scene whose behind twin sorts first while the in-front twin ties: no slices,
    no 600-cell search (issue 18, cause 1)."""
    hit = 0
    for seed in range(200):
        inst = O.make_instance(np.random.default_rng(seed), "planar", 8, 1.0)
        res = sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"])
        if res.status != "certified" or len(res.solutions) < 2:
            continue
        s0 = _lowest(res)
        if 2 * s0.n_positive_depth <= 8 and res.n_positive_depth == 8:
            hit += 1
            assert res.n_slices == 0, seed
    assert hit >= 1


def _distant_scene():
    """SQPnP's robust example (real matches, shipped in the package): a distant scene."""
    from importlib import resources

    data = resources.files("sospnp") / "data"
    with resources.as_file(data / "sqpnp_32D.txt") as f, \
            resources.as_file(data / "sqpnp_K.txt") as k:
        a = np.loadtxt(f)
        K = np.loadtxt(k).reshape(3, 3)
    return a[:, :3], a[:, 3:5], K


def test_ransac_never_returns_points_behind():
    """RANSAC on 38 real points of a distant scene with 30% outliers (seed 0): whatever the
    method, the returned pose has its inliers in front and a certified status means its pose."""
    X, x, K = _distant_scene()
    rng = np.random.default_rng(0)
    idx = rng.choice(len(X), 38, replace=False)
    X, x = X[idx].copy(), x[idx].copy()
    out = rng.choice(38, int(0.3 * 38), replace=False)
    x[out] = rng.uniform([0, 0], [1200, 900], (len(out), 2))
    for method in ("relaxation", "auto"):
        res = sospnp.estimate_pose_ransac(X, x, K, seed=0, method=method)
        assert res.success
        inl = np.asarray(res.inliers, dtype=bool)
        z = (X[inl] @ res.R.T + res.t)[:, 2]
        assert np.all(z > 0), (method, int((z <= 0).sum()))
        cert = res.certificate
        if cert.certified:
            assert np.allclose(cert.R, res.R, atol=1e-6) or res.refined
            assert 2 * cert.n_positive_depth > cert.n_points
