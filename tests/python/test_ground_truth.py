"""Noise-free instances: sospnp returns the ground-truth pose; the SQPnP example."""

from __future__ import annotations

import json

import numpy as np
import oracles as O
import pytest
from helpers import check_result, describe, solve, tol_cost

sospnp = pytest.importorskip("sospnp")

CASES = [
    (kind, n)
    for kind in ("ordinary", "planar", "quasi_singular")
    for n in (4, 5, 6, 8, 10, 20, 50, 100, 500)
]


@pytest.mark.parametrize("kind,n", CASES)
@pytest.mark.parametrize("use_pixels", [False, True], ids=["bearings", "pixels"])
def test_noise_free_recovers_ground_truth(kind, n, use_pixels):
    seed = O.stable_seed("gt", kind, n)
    inst = O.make_instance(np.random.default_rng(seed), kind, n, 0.0)
    where = describe(inst, seed)
    res = solve(sospnp, inst, use_pixels=use_pixels)
    _, scale = check_result(res, inst)
    assert res.certified, f"{where}: not certified ({res.status})"
    # 1e-9, unless the instance itself is ill-conditioned (error ~ eps * cond)
    o = O.global_min_oracle(inst["points3d"], inst["bearings"])
    _, _, _, hmin = O.riemannian_newton(o["P"], o["q"], max_iter=3)
    tol = max(1e-9, 1e3 * np.finfo(float).eps * scale / hmin)
    eR = np.abs(res.R - inst["R_gt"]).max()
    et = np.abs(res.t - inst["t_gt"]).max()
    assert eR <= tol, f"{where}: |R - R_gt| = {eR:.2e} (tol {tol:.1e})"
    assert et <= tol * (1 + np.abs(inst["t_gt"]).max()), f"{where}: |t - t_gt| = {et:.2e}"
    qgt = O.rotmat_to_quat(inst["R_gt"])
    assert min(np.abs(res.q - qgt).max(), np.abs(res.q + qgt).max()) <= 10 * tol
    assert res.cost <= 1e-12 * scale
    assert np.all((inst["points3d"] @ res.R.T + res.t)[:, 2] > 0)


@pytest.fixture(scope="module")
def plain8(data_dir):
    # SQPnP's plain example, shipped in the package (a copy of ../shared/data/sqpnp-robust)
    return json.loads((data_dir / "sqpnp_plain8.json").read_text())


def _bearings_identity_K(pts2d):
    h = np.hstack([np.asarray(pts2d, float), np.ones((len(pts2d), 1))])
    return h / np.linalg.norm(h, axis=1, keepdims=True)


def test_plain8_noise_free_matches_ground_truth(plain8):
    X = np.array(plain8["points3d"])
    x = np.array(plain8["points2d_noise_free"])
    R_gt = np.array(plain8["ground_truth"]["R"])
    t_gt = np.array(plain8["ground_truth"]["t"])
    res = sospnp.solve_pnp(X, x, np.eye(3))
    assert res.certified
    # the ground truth is printed with 6 digits
    assert np.abs(res.R - R_gt).max() < 1e-5, f"R =\n{res.R}\nexpected\n{R_gt}"
    assert np.abs(res.t - t_gt).max() < 2e-5, f"t = {res.t}, expected {t_gt}"
    U = _bearings_identity_K(x)
    P, _ = O.cost_matrix(X, U)
    assert res.cost <= 1e-12 * np.trace(P)
    # same through the bearings entry point
    res_b = sospnp.solve_pnp(X, bearings=U)
    assert np.abs(res_b.R - res.R).max() < 1e-9


def test_plain8_noisy_reaches_oracle_minimum(plain8):
    X = np.array(plain8["points3d"])
    x = np.array(plain8["points2d_noisy"])
    U = _bearings_identity_K(x)
    res = sospnp.solve_pnp(X, x, np.eye(3))
    inst = {"points3d": X, "bearings": U}
    _, scale = check_result(res, inst)
    o = O.global_min_oracle(X, U)
    assert abs(res.cost - o["cost"]) <= tol_cost(o["cost"], scale), (res.cost, o["cost"])
    assert res.certified
    assert res.lower_bound <= o["cost"] + 1e-12 * scale
    R_gt = np.array(plain8["ground_truth"]["R"])
    assert O.rotation_angle_between(res.R, R_gt) < 0.05  # small noise: near the truth
