"""sospnp's relaxation solver against the independent many-start oracle.

324 seeded instances over ordinary / planar / quasi-singular scenes,
n in {3,4,5,6,10,20,50,100,500}, pixel noise 0..5 px, plus weighted instances
and frame-invariance checks.
"""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from helpers import check_result, describe, solve, tol_cost


def _lowest(res):  # solutions[0] is the pose returned; the lowest minimum by cost
    return min(res.solutions, key=lambda s: s.cost)


sospnp = pytest.importorskip("sospnp")

KINDS = ["ordinary", "planar", "quasi_singular"]
NS = [3, 4, 5, 6, 10, 20, 50, 100, 500]
NOISES = [0.0, 0.1, 0.5, 1.0, 2.0, 5.0]
PER_CELL = 12  # 3 kinds x 9 sizes x 12 = 324 instances


def _cases():
    for kind in KINDS:
        for n in NS:
            for k in range(PER_CELL):
                yield pytest.param(
                    kind,
                    n,
                    NOISES[k % len(NOISES)],
                    k,
                    id=f"{kind}-n{n}-{NOISES[k % len(NOISES)]}px-s{k}",
                )


def _tightness_note(inst, o):
    """Extra context for a failure: is the relaxation itself tight (cvxpy)?"""
    try:
        g = O.sdp_bound_cvxpy(inst["points3d"], inst["bearings"])
        return (
            f"cvxpy/Clarabel gamma = {g!r}, oracle min = {o['cost']!r}, "
            f"(min - gamma)/trace(P) = {(o['cost'] - g) / o['scale']:.3e}"
        )
    except Exception as exc:  # noqa: BLE001  (diagnostics only)
        return f"(cvxpy failed: {exc})"


@pytest.mark.parametrize("kind,n,noise,k", list(_cases()))
def test_relaxation_matches_oracle(kind, n, noise, k):
    seed = O.stable_seed("relax", kind, n, k)
    inst = O.make_instance(np.random.default_rng(seed), kind, n, noise)
    where = describe(inst, seed)
    res = solve(sospnp, inst, use_pixels=bool(k % 2))
    _, scale = check_result(res, inst)
    o = O.global_min_oracle(inst["points3d"], inst["bearings"])
    tol = tol_cost(o["cost"], scale)

    # the global minimum, to 1e-9 relative (the lowest of the minima returned)
    assert abs(_lowest(res).cost - o["cost"]) <= tol, (
        f"{where}: sospnp cost {_lowest(res).cost!r} vs oracle minimum {o['cost']!r} "
        f"(diff {(_lowest(res).cost - o['cost']) / scale:.3e} * trace P)"
    )
    # the rigorous bound really is a lower bound (in_front: on the poses all in front, which
    # the behind-camera global minimum is not)
    assert res.certificate == "in_front" or res.lower_bound <= o["cost"] + 1e-12 * scale, (
        f"{where}: lower_bound {res.lower_bound!r} above the true minimum {o['cost']!r}"
    )
    o_front = O.n_positive_depth(o["R"], o["t"], inst["points3d"], inst["bearings"])
    if n >= 4 and 2 * o_front <= n:
        # the global minimum itself is behind the camera (heavy noise, few points): sospnp
        # must not certify; it returns the best minimum in front of the camera if it found one
        if res.certificate == "in_front":  # issue 14: proven among the poses all in front
            assert res.status == "certified" and res.n_positive_depth == n, where
            return
        assert not res.certified and res.status in ("behind_camera", "depth_near_zero"), where
        fronts = [s for s in res.solutions if 2 * s.n_positive_depth > n]
        if fronts:  # the best found with every point in front (docs/in_front.md), else most
            alls = [s for s in res.solutions if s.n_positive_depth == n]
            assert 2 * res.n_positive_depth > n, where
            if res.n_positive_depth < n and res.status == "behind_camera":
                assert res.cost == fronts[0].cost, where
            elif alls:
                assert res.cost <= alls[0].cost * (1 + 1e-9) + 1e-12 * scale, where
    if n >= 4 and 2 * o_front > n:
        assert abs(res.cost - o["cost"]) <= tol
        assert res.certified, (
            f"{where}: not certified (status {res.status!r}, gap {res.gap!r}, "
            f"rel_gap {res.rel_gap!r}); {_tightness_note(inst, o)}"
        )
        assert res.status == "certified"
        # cheirality: the returned pose has as many points in front as the best
        # global minimiser (for planar scenes: not the behind-camera mirror twin)
        npos = O.n_positive_depth(res.R, res.t, inst["points3d"])
        assert npos >= O.n_positive_depth(o["R"], o["t"], inst["points3d"]), (
            f"{where}: {npos}/{n} positive depths, the oracle's minimiser has "
            f"{O.n_positive_depth(o['R'], o['t'], inst['points3d'])}"
        )
        if noise <= 1.0 or kind == "planar":
            assert npos == n, f"{where}: only {npos}/{n} points in front of the camera"


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [4, 6, 20, 100])
def test_weighted_matches_oracle(kind, n):
    seed = O.stable_seed("weighted", kind, n)
    rng = np.random.default_rng(seed)
    inst = O.make_instance(rng, kind, n, 2.0)
    w = rng.uniform(0.05, 3.0, n)
    res = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], weights=w)
    _, scale = check_result(res, inst, weights=w)
    o = O.global_min_oracle(inst["points3d"], inst["bearings"], w)
    best = _lowest(res).cost
    assert abs(best - o["cost"]) <= tol_cost(o["cost"], scale), f"{describe(inst, seed)}"
    assert res.certificate == "in_front" or res.lower_bound <= o["cost"] + 1e-12 * scale
    if 2 * O.n_positive_depth(o["R"], o["t"], inst["points3d"], inst["bearings"]) <= n:
        # global minimum behind the camera: never certified by Algorithm 1, the in-front
        # minimum is returned (issue 14: proven among the poses all in front, or uncertified)
        if res.certificate == "in_front":
            assert res.status == "certified" and res.n_positive_depth == n
            return
        assert res.status in ("behind_camera", "depth_near_zero") and not res.certified
        assert 2 * res.n_positive_depth > n
    else:
        assert res.certified


def test_unit_weights_equal_no_weights():
    inst = O.make_instance(np.random.default_rng(11), "ordinary", 15, 1.0)
    a = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"])
    b = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], weights=np.ones(15))
    assert np.abs(a.R - b.R).max() < 1e-12 and np.abs(a.t - b.t).max() < 1e-12
    # integer weights == repeated points
    w = np.array([1, 2, 3] * 5, dtype=float)
    c = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], weights=w)
    X = np.repeat(inst["points3d"], w.astype(int), axis=0)
    U = np.repeat(inst["bearings"], w.astype(int), axis=0)
    d = sospnp.solve_pnp(X, bearings=U)
    assert np.abs(c.R - d.R).max() < 1e-9
    assert abs(c.cost - d.cost) <= 1e-9 * d.cost


@pytest.mark.parametrize("kind", KINDS)
def test_world_frame_invariance(kind):
    """X' = S X + d  =>  R' = R S^T, t' = t - R S^T d, same cost."""
    from scipy.spatial.transform import Rotation

    for s in range(5):
        rng = np.random.default_rng(O.stable_seed("frame", kind, s))
        inst = O.make_instance(rng, kind, 8 + 4 * s, 1.0)
        S = Rotation.random(random_state=rng).as_matrix()
        d = rng.uniform(-100, 100, 3)
        a = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"])
        b = sospnp.solve_pnp(inst["points3d"] @ S.T + d, bearings=inst["bearings"])
        assert abs(a.cost - b.cost) <= 1e-9 * a.cost + 1e-12
        assert np.abs(b.R - a.R @ S.T).max() < 1e-8
        assert np.abs(b.t - (a.t - a.R @ S.T @ d)).max() < 1e-7 * (1 + np.abs(d).max())


def test_large_world_offset():
    """Centring matters: offsets of 1e6 must not cost accuracy (docs/quartic.md)."""
    inst = O.make_instance(np.random.default_rng(12), "ordinary", 20, 1.0)
    off = np.array([1e6, -2e6, 5e5])
    X = inst["points3d"] + off
    res = sospnp.solve_pnp(X, bearings=inst["bearings"])
    o = O.global_min_oracle(inst["points3d"], inst["bearings"])
    assert abs(res.cost - o["cost"]) <= 1e-6 * o["cost"]
    assert np.abs(res.R - o["R"]).max() < 1e-6
