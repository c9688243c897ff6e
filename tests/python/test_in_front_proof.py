"""The in-front certificate proves exactly what it says (issue 24; docs/in_front.md).

Claim of ``certificate == "in_front"``: the pose has every depth >= 0 and no pose (R, t), the
translation free, with every depth >= 0 has a lower Eq. (1), up to the tolerance; ``lower_bound``
is a rigorous bound on that constrained minimum. Oracle (in_front_oracle.py): SLSQP over the
7 variables (q, t) with every depth >= 0 as constraints, from the certified pose and from many
random rotations with their least-squares translation pushed in front. Where the in-front bound
does not close the status is ``behind_camera`` or ``depth_near_zero`` (the best pose in front
found has a depth below 1e-6 times the RMS distance of the points), never certified.

The fixture ``data/in_front_counterexamples.json`` holds hard pixel scenes where the previous
build certified ``in_front`` with the translation tied to its least-squares value, and the
oracle finds a pose in front below that bound (the old claim was false there).
"""

from __future__ import annotations

import json
from pathlib import Path

import in_front_oracle as F
import numpy as np
import oracles as O
import pytest

sospnp = pytest.importorskip("sospnp")

DATA = Path(__file__).resolve().parent / "data"
NEAR_ZERO = 1e-6


def _tol(res):
    """The certificate's tolerance (SolveOptions defaults) plus rounding."""
    return 1e-9 * res.cost_scale + 1e-6 * abs(res.cost) + 1e-12 * res.cost_scale


def _check_claim(res, X, U, C=None, seed=0, n_random=20):
    """The result's status is honest against the (q, t) oracle. Returns the oracle's value."""
    where = f"{res.status} {res.certificate} cost {res.cost!r} lb {res.lower_bound!r}"
    d = F.depths(res.R, res.t, X, U, C)
    rms = F.rms_distance(res.R, res.t, X, C)
    v, R, t, dm = F.constrained_min(X, U, C, poses=[(res.R, res.t)], n_random=n_random, seed=seed)
    where += f" oracle {v!r} (least depth / rms {dm:.3g})"
    if res.certificate == "in_front":
        assert res.status == "certified" and res.certified, where
        assert np.all(d >= 0), where  # every depth >= 0 at the pose returned
        e = F.eq1(res.R, res.t, X, U, C)
        assert abs(e - res.cost) <= 1e-9 * res.cost + 1e-12 * res.cost_scale, where
        assert res.cost - res.lower_bound <= _tol(res), where
        # the claim: no pose in front costs less than the bound
        assert v >= res.lower_bound - 1e-9 * abs(res.lower_bound) - 1e-12 * res.cost_scale, where
    elif res.status in ("behind_camera", "depth_near_zero"):
        assert not res.certified and res.certificate == "none", where
        assert res.lower_bound <= min(res.cost, v) + 1e-12 * res.cost_scale, where
        if res.n_positive_depth == len(X) or res.status == "depth_near_zero":
            # the pose returned is the in-front stage's: its least depth decides the status
            near = not (np.min(d) >= NEAR_ZERO * rms)
            assert near == (res.status == "depth_near_zero"), (where, np.min(d) / rms)
    return v


def _behind_cases(n_scenes, start=0):
    """Hard pixel scenes whose solve took the in-front path (global minimum behind)."""
    out = []
    for seed in range(start, start + n_scenes):
        X, pix, K, info = F.hard_scene(seed)
        res = sospnp.solve_pnp(X, pix, K)
        if res.certificate == "in_front" or res.status in ("behind_camera", "depth_near_zero"):
            out.append((seed, X, O.bearings_from_pixels(pix, K), res))
    return out


def test_in_front_claim_on_hard_scenes():
    """Hard pixel scenes (quasi-singular, planar, near-planar, n = 4-10, 1-10 px, 5% of the
    points reflected behind the camera): every in_front certificate holds against the oracle,
    every other behind-camera result is honest."""
    cases = _behind_cases(120)
    kinds = {}
    for seed, X, U, res in cases:
        kinds[res.certificate if res.certified else res.status] = (
            kinds.get(res.certificate if res.certified else res.status, 0) + 1
        )
        _check_claim(res, X, U, seed=seed, n_random=12)
    print(f"\n{len(cases)} behind-camera scenes of 120: {kinds}")
    assert kinds.get("in_front", 0) >= 2, kinds  # the proof is exercised
    assert len(cases) >= 10, kinds


def _fixture():
    return json.loads((DATA / "in_front_counterexamples.json").read_text())


@pytest.mark.parametrize("case", _fixture()["scenes"], ids=lambda c: f"seed{c['seed']}")
def test_old_false_certificates_now_honest(case):
    """Scenes where the old certificate (t = T(R) only) was false: the oracle's pose in front
    (stored, re-evaluated here) is below the old bound; the new result never claims more."""
    X, pix, K = (np.asarray(case[k], dtype=float) for k in ("points3d", "points2d", "K"))
    U = O.bearings_from_pixels(pix, K)
    R, t = np.asarray(case["oracle_R"]), np.asarray(case["oracle_t"])
    assert np.all(F.depths(R, t, X, U) >= 0)
    v_old = F.eq1(R, t, X, U)
    # the old claim was false
    assert v_old < case["old_lower_bound"] - 1e-6 * case["old_lower_bound"]
    res = sospnp.solve_pnp(X, pix, K)
    v = _check_claim(res, X, U, seed=case["seed"], n_random=20)
    assert v <= v_old * (1 + 1e-9)  # the oracle finds at least the stored pose's value
    if res.certified:
        assert res.lower_bound <= v_old + 1e-12 * res.cost_scale
    else:
        assert res.status in ("behind_camera", "depth_near_zero")


def test_rigs_in_front_claim():
    """Non-central rigs with points reflected behind their cameras: the same claim with every
    depth u_i^T (R X_i + t - c_i) >= 0 (sospnp.solve_generalized_pnp)."""
    kinds, checked = {}, 0
    for seed in range(60):
        X, U, C = F.random_rig(seed, reflect=0.4)
        res = sospnp.solve_generalized_pnp(X, U, C)
        key = res.certificate if res.certified else res.status
        kinds[key] = kinds.get(key, 0) + 1
        if res.certificate == "in_front" or res.status in ("behind_camera", "depth_near_zero"):
            _check_claim(res, X, U, C, seed=seed, n_random=12)
            checked += 1
    print(f"\nrigs: {kinds}")
    assert checked >= 5, kinds


def test_depth_near_zero_status():
    """depth_near_zero: the best pose in front found has a depth below 1e-6 times the points'
    RMS distance (the oracle's own depths of the pose returned); never certified. The fixture
    holds such scenes (found by the sweep)."""
    fx = _fixture()
    assert fx["near_zero"], "fixture has no depth_near_zero scene"
    kinds = set()
    for case in fx["near_zero"]:
        X = np.asarray(case["points3d"], dtype=float)
        if case["kind"] == "rig":
            U, C = (np.asarray(case[k], dtype=float) for k in ("bearings", "origins"))
            res = sospnp.solve_generalized_pnp(X, U, C)
        else:
            pix, K = (np.asarray(case[k], dtype=float) for k in ("points2d", "K"))
            U, C = O.bearings_from_pixels(pix, K), None
            res = sospnp.solve_pnp(X, pix, K)
        kinds.add(case["kind"])
        where = (case["kind"], case["seed"], res.status)
        assert res.status == "depth_near_zero" and not res.certified, where
        assert res.certificate == "none"
        d = F.depths(res.R, res.t, X, U, C)
        assert np.min(d) < NEAR_ZERO * F.rms_distance(res.R, res.t, X, C), where
        # the status is honest: the lowest minimum found is behind (solutions[0] is the pose
        # returned, the others by cost), the bound below every pose in front
        assert res.solutions[0].cost == res.cost, where
        lowest = min(res.solutions, key=lambda s: s.cost)
        assert 2 * lowest.n_positive_depth <= len(X), where
        v, *_ = F.constrained_min(X, U, C, poses=[(res.R, res.t)], n_random=4, seed=case["seed"])
        assert res.lower_bound <= v + 1e-12 * res.cost_scale, where
    assert kinds == {"rig", "pixel"}
    assert "depth_near_zero" in sospnp.STATUS_NAMES
    assert sospnp.STATUS_NAMES[-1] == "depth_near_zero"  # appended: batch codes unchanged


def test_no_pose_in_front_is_gone():
    """The emptiness certificate could never hold for bearings in a half space (move the camera
    back): it is removed, from the library's names and from the package."""
    import sospnp._core as core

    blob = Path(core.__file__).read_bytes()
    assert b"no_pose_in_front" not in blob
    for p in Path(sospnp.__file__).parent.rglob("*.py"):
        assert "no_pose_in_front" not in p.read_text(), p


def test_small_sweep_behind_camera_path():
    """A small version of bench/sweep_in_front.py: scenes with 30% of the points reflected
    (most hit the behind-camera path); every certificate checked by its oracle."""
    n_behind = 0
    for seed in range(132):
        X, pix, K, _ = F.hard_scene(10_000 + seed, reflect=0.3)
        res = sospnp.solve_pnp(X, pix, K)
        U = O.bearings_from_pixels(pix, K)
        if res.certificate == "in_front" or res.status in ("behind_camera", "depth_near_zero"):
            n_behind += 1
            _check_claim(res, X, U, seed=seed, n_random=4)
        elif res.certified:  # relaxation / wedges: over all poses, many-start minimum not below
            P, _ = O.cost_matrix(X, U)
            qs = O.deterministic_quaternions(2048)
            vals = O.p4_values(P, qs)
            best = min(O.riemannian_newton(P, qs[k])[1] for k in np.argsort(vals)[:4])
            assert res.lower_bound <= min(best, vals.min()) + 1e-9 * res.cost_scale, seed
    assert n_behind >= 30, n_behind
