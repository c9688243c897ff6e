"""Certified on every input (issue 14): where Algorithm 1 is not tight, the wedge branch and bound
(src/sos/wedges.h) proves the global minimum of Eq. (1); where Eq. (1)'s global minimum puts the
points behind the camera, the in-front bound (src/sos/depth_bound.h) proves the minimum over the
poses (R, t), the translation free, with every depth >= 0 (docs/in_front.md).
``PnPResult.certificate`` says which proof closed.

Oracles: the non-tight fixtures' heavy many-start minimum (``data/nontight.json``), a fresh
many-start search (``oracles.global_min_oracle``), the (q, t) constrained search of
in_front_oracle.py (a certified in-front bound above a pose it finds is wrong), and RANSAC's
ground truth.
"""

from __future__ import annotations

import json
from pathlib import Path

import in_front_oracle as F
import numpy as np
import oracles as O
import pytest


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


@pytest.mark.parametrize(
    "d", [d for d in FIXTURES if d["front"]], ids=lambda d: f"seed{d['seed']}-n{d['n']}"
)
def test_nontight_fixture_certified_by_wedges(d):
    """Algorithm 1 is not tight here (test_nontight_fixtures.py); auto proves the minimum."""
    X, U, tm = d["points3d"], d["bearings"], d["true_min"]
    P, _ = O.cost_matrix(X, U)
    scale = O.cost_scale(P)
    res = sospnp.solve_pnp(X, bearings=U)
    where = (
        f"seed {d['seed']}: {res.status} {res.certificate} cost {res.cost!r} lb {res.lower_bound!r}"
    )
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


@pytest.mark.parametrize(
    "d", [d for d in FIXTURES if not d["front"]], ids=lambda d: f"seed{d['seed']}-n{d['n']}"
)
def test_nontight_fixture_behind_proven(d):
    """The fixtures whose global minimum has most points behind the camera (outlier-like data,
    Algorithm 1 not tight). Where auto certifies ``in_front``, the claim holds against the
    (q, t) oracle (in_front_oracle.py: SLSQP over rotation AND translation with every depth
    >= 0; docs/in_front.md): no pose in front below the bound. Otherwise the status is
    ``behind_camera`` or ``depth_near_zero``, uncertified, with the global minimum
    (``solutions[0]``) at the heavy many-start minimum and the bound below it."""
    X, U, tm = d["points3d"], d["bearings"], d["true_min"]
    P, _ = O.cost_matrix(X, U)
    scale = O.cost_scale(P)
    res = sospnp.solve_pnp(X, bearings=U)
    v, _, _, dm = F.constrained_min(X, U, poses=[(res.R, res.t)], n_random=20, seed=d["seed"])
    where = (
        f"seed {d['seed']}: {res.status} {res.certificate} cost {res.cost!r} "
        f"lb {res.lower_bound!r} (q, t) oracle {v!r} (least depth / rms {dm:.3g})"
    )
    assert res.n_sdps <= 1 + 7 + 64 + 64, where
    assert res.certificate != "no_pose_in_front", where
    if res.certificate == "in_front":
        assert res.status == "certified" and res.certified, where
        assert np.all(_depths(res.R, res.t, X, U) >= 0), where
        assert res.lower_bound <= v + 1e-9 * abs(v) + _tiny(scale), where  # never above the oracle
        assert res.cost - res.lower_bound <= 1e-9 * res.cost_scale + 1e-6 * res.cost, where
        assert res.cost >= tm - _tiny(scale), where  # not below the unconstrained minimum
    else:
        assert res.status in ("behind_camera", "depth_near_zero") and not res.certified, where
        assert res.certificate == "none", where
        s0 = _lowest(res)
        assert abs(s0.cost - tm) <= REL * tm, where  # the heavy many-start minimum
        assert 2 * s0.n_positive_depth <= d["n"], where  # behind the camera
        assert res.lower_bound <= tm + _tiny(scale), where
        assert np.isfinite(v), where  # a pose in front exists (bearings in a half space)


def test_nontight_behind_fixtures_certificates():
    """No emptiness certificate remains (it could never hold for bearings in a half space);
    the behind fixtures carry ``in_front`` or nothing."""
    kinds = {
        sospnp.solve_pnp(f["points3d"], bearings=f["bearings"]).certificate
        for f in FIXTURES
        if not f["front"]
    }
    assert kinds <= {"in_front", "none"}, kinds


def test_relaxation_certificate_field():
    inst = O.make_instance(np.random.default_rng(1), "ordinary", 10, 1.0)
    res = sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"])
    assert res.status == "certified" and res.certificate == "relaxation" and res.n_sdps == 1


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
    scene whose global minimum is in front; where it is behind, auto either certifies
    ``in_front`` (checked against the (q, t) oracle: no pose with every depth >= 0 below the
    bound) or says ``behind_camera`` / ``depth_near_zero`` with the global minimum behind.
    Where the proof is the wedges', the bound is not above the many-start minimum."""
    fails, checked, proofs = [], 0, {}
    for seed, inst in _sweep_cases():
        X, U = inst["points3d"], inst["bearings"]
        res = sospnp.solve_pnp(X, inst["points2d"], inst["K"])
        key = res.certificate if res.certified else res.status
        proofs[key] = proofs.get(key, 0) + 1
        P, _ = O.cost_matrix(X, U)
        tiny = 1e-12 * O.cost_scale(P) + 1e-9 * abs(res.cost)
        if res.status in ("behind_camera", "depth_near_zero"):
            assert not res.certified and res.certificate == "none", seed
            if 2 * _lowest(res).n_positive_depth > len(X):
                fails.append((seed, res.status))
            continue
        if res.status not in ("certified", "multiple_minima"):
            fails.append((seed, res.status))
            continue
        if res.certificate == "in_front":
            assert np.all(_depths(res.R, res.t, X, U) >= 0), seed
            v, *_ = F.constrained_min(X, U, poses=[(res.R, res.t)], n_random=6, seed=seed)
            checked += 1
            assert res.lower_bound <= v + tiny, (seed, res.lower_bound, v)
        elif res.certificate == "wedges":
            o = O.global_min_oracle(X, U, seed=seed, n_samples=20000, n_starts=40)
            checked += 1
            assert res.lower_bound <= o["cost"] + tiny, (seed, res.lower_bound, o["cost"])
            assert res.cost <= o["cost"] + tiny + 1e-6 * o["cost"], (seed, res.cost, o["cost"])
    print(f"\nsweep: {proofs}, oracle-checked {checked}, failures {len(fails)}: {fails[:10]}")
    assert not fails, f"{len(fails)} of 1200: {fails[:20]}"
    assert proofs.get("in_front", 0) >= 5  # the sweep does exercise the in-front proof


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
    with (
        resources.as_file(data / "sqpnp_32D.txt") as f,
        resources.as_file(data / "sqpnp_K.txt") as k,
    ):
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
