"""Degenerate geometry and extreme inputs: documented statuses, no crash, no silent wrong answer.

Every result is also run through reliability_checks.check_consistent (status vs numbers).
Bugs these tests found (fixed): n = 3 missing P3P poses; bearing norms beyond 1e+-154
and weights beyond 1e+-120 overflowing the normalisation.
"""

from __future__ import annotations

import math

import numpy as np
import oracles as O
import pytest
from reliability_checks import angle, check_consistent, rigid, tolerance


def _lowest(res):  # solutions[0] is the pose returned; the lowest minimum by cost
    return min(res.solutions, key=lambda s: s.cost)


sospnp = pytest.importorskip("sospnp")


def _solve(X, U, **kw):
    res = sospnp.solve_pnp(X, bearings=U, **kw)
    check_consistent(res, len(X))
    return res


def _project(Xc):
    return Xc / np.linalg.norm(Xc, axis=1, keepdims=True)


def _to_world(rng, Xc):
    R, t = rigid(rng)
    return (Xc - t) @ R, R, t  # rows R^T (Xc - t)


# --------------------------------------------------------------------------- n < 3


@pytest.mark.parametrize("n", [0, 1, 2])
def test_too_few_points_value_error(n):
    inst = O.make_instance(np.random.default_rng(1), "ordinary", 5)
    with pytest.raises(ValueError, match="at least 3"):
        sospnp.solve_pnp(inst["points3d"][:n], bearings=inst["bearings"][:n])
    with pytest.raises(ValueError):
        sospnp.solve_pnp(inst["points3d"][:n], inst["points2d"][:n], inst["K"])
    # the batch API reports it per problem
    b = sospnp.solve_pnp_batch(inst["points3d"][:n], bearings=inst["bearings"][:n], offsets=[0, n])
    assert b.status_names == ["invalid_input"] and not b.certified[0]


# --------------------------------------------------------------------------- n == 3

P3P_SEEDS = list(range(12))
P3P_SCAN = list(range(30))  # the status check scans these (which seeds fail depends on the build)


def _p3p(seed):
    inst = O.make_instance(np.random.default_rng(seed), "ordinary", 3)
    return inst["points3d"], inst["bearings"], inst


@pytest.mark.parametrize("seed", P3P_SEEDS)
def test_p3p_every_returned_minimum_is_exact(seed):
    X, U, inst = _p3p(seed)
    res = _solve(X, U)
    assert res.status in ("multiple_minima", "certified")
    assert len(res.solutions) >= 2  # 3 points are planar: at least the pose and its mirror twin
    for s in res.solutions:  # noise-free: every minimum found is an exact P3P solution
        c = O.eq1_cost(s.R, s.t, X, U)
        assert c <= 1e-12 * res.cost_scale, f"returned minimum has cost {c}"
        assert abs(s.cost - c) <= 1e-12 * res.cost_scale
    in_front = [s for s in res.solutions if 2 * s.n_positive_depth > 3]
    assert len(in_front) >= 1
    if res.status == "certified":
        assert len(in_front) == 1
    else:
        assert len(in_front) >= 2


def _oracle_in_front_exact(X, U, scale):
    o = O.global_min_oracle(X, U, n_samples=20000)
    return [m for m in o["minima"] if m["cost"] <= 1e-12 * scale and 2 * m["n_positive_depth"] > 3]


def test_p3p_multiple_minima_never_claimed_falsely():
    for seed in P3P_SEEDS:
        X, U, _ = _p3p(seed)
        res = _solve(X, U)
        if res.status == "multiple_minima":
            assert len(_oracle_in_front_exact(X, U, res.cost_scale)) >= 2, f"seed {seed}"


def test_p3p_status_matches_oracle():
    bad = []
    for seed in P3P_SCAN:
        X, U, inst = _p3p(seed)
        res = _solve(X, U)
        front = _oracle_in_front_exact(X, U, res.cost_scale)
        expect = "certified" if len(front) == 1 else "multiple_minima"
        gt = min(angle(s.R, inst["R_gt"]) for s in res.solutions) < 1e-6
        if res.status != expect or not gt:
            bad.append((seed, res.status, expect, len(front), gt))
    # `solutions` lists the minima *found*; it need not hold every P3P solution, but a
    # certified pose must be the unique one in front
    assert not bad, f"(seed, status, expected, oracle poses in front, ground truth found): {bad}"


# --------------------------------------------------------------------------- degenerate


def test_collinear_points_degenerate(rng):
    d = rng.standard_normal(3)
    Xc = np.outer(np.linspace(-1, 1, 8), d) + np.array([0.3, -0.2, 6.0])
    Xw, _, _ = _to_world(rng, Xc)
    for U in (_project(Xc), _project(rng.standard_normal((8, 3)) + [0, 0, 5])):
        res = _solve(Xw, U)
        assert res.status == "degenerate" and not res.certified
    res = sospnp.solve_pnp(Xw, Xc[:, :2] / Xc[:, 2:] * 800 + 320, O.default_K())
    assert res.status == "degenerate" and not res.certified


def test_coincident_points_degenerate(rng):
    res = _solve(np.tile(rng.standard_normal(3), (6, 1)), _project(rng.standard_normal((6, 3))))
    assert res.status == "degenerate" and not res.certified


def test_points_on_one_viewing_ray_degenerate(rng):
    direction = np.array([0.1, -0.2, 1.0])
    Xc = np.outer(rng.uniform(2, 9, 7), direction)  # all on one ray through the centre
    Xw, _, _ = _to_world(rng, Xc)
    res = _solve(Xw, _project(Xc))
    assert res.status == "degenerate" and not res.certified


def test_parallel_bearings_degenerate(rng):
    X = rng.standard_normal((9, 3)) * 2
    for U in (
        np.tile([0.0, 0.0, 1.0], (9, 1)),
        np.tile([0.3, 0.4, -2.0], (9, 1)) * rng.uniform(0.1, 9, (9, 1)),
    ):
        res = _solve(X, U)
        assert res.status == "degenerate" and not res.certified
    # antiparallel bearings (points on both sides of the centre, one line of sight) too
    U = np.tile([0.0, 0.0, 1.0], (9, 1)) * np.where(np.arange(9) % 2, 1.0, -1.0)[:, None]
    assert _solve(X, U).status == "degenerate"


def test_duplicated_points_equal_weight_two():
    inst = O.make_instance(np.random.default_rng(7), "ordinary", 10, noise_px=2.0)
    X, U = inst["points3d"], inst["bearings"]
    idx = [0, 3, 3, 7]  # point 3 three times in all
    w = np.ones(10)
    np.add.at(w, idx, 1.0)
    rd = _solve(np.vstack([X, X[idx]]), np.vstack([U, U[idx]]))
    rw = _solve(X, U, weights=w)
    assert rd.status == rw.status == "certified"
    assert np.abs(rd.R - rw.R).max() < 1e-10
    assert np.abs(rd.t - rw.t).max() < 1e-10 * (1 + np.linalg.norm(rw.t))
    assert abs(rd.cost - rw.cost) <= 1e-9 * rw.cost


@pytest.mark.parametrize("bearing", ["true", "arbitrary"])
def test_world_point_at_camera_centre(bearing):
    inst = O.make_instance(np.random.default_rng(11), "ordinary", 9)
    X, U = inst["points3d"].copy(), inst["bearings"].copy()
    X[0] = -inst["R_gt"].T @ inst["t_gt"]  # the camera centre: x_cam = 0
    if bearing == "arbitrary":
        U[0] = [0.6, -0.3, 0.2]
    res = _solve(X, U)
    assert math.isfinite(res.cost)
    # the centre point costs nothing at the true pose whatever its bearing: pose unchanged
    assert res.status == "certified"
    assert angle(res.R, inst["R_gt"]) < 1e-7


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("noise", [0.0, 1.0])
def test_points_behind_camera(seed, noise):
    # negated bearings: Eq. (1) is unchanged, but the optimum now has every point behind
    inst = O.make_instance(np.random.default_rng(100 + seed), "ordinary", 10, noise_px=noise)
    X, U = inst["points3d"], -inst["bearings"]
    res = _solve(X, U)
    if res.certificate == "in_front":  # issue 14: proven among the poses all in front
        assert res.status == "certified" and res.n_positive_depth == 10
        return
    assert res.status in ("behind_camera", "depth_near_zero") and not res.certified
    assert res.certificate == "none"
    best = _lowest(res)
    assert 2 * best.n_positive_depth <= 10
    if any(2 * s.n_positive_depth > 10 for s in res.solutions):
        assert 2 * res.n_positive_depth > 10  # returns a pose in front when one was found


# --------------------------------------------------------------------------- scale / offset


@pytest.fixture(scope="module")
def reference():
    inst = O.make_instance(np.random.default_rng(9), "ordinary", 12, noise_px=1.0)
    res = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"])
    assert res.status == "certified"
    return inst, res


@pytest.mark.parametrize("s", [1e-6, 1e-4, 1e-2, 1e2, 1e4, 1e7])
def test_scale_invariance(reference, s):
    inst, r0 = reference
    r = _solve(inst["points3d"] * s, inst["bearings"])
    assert r.status == "certified"
    assert np.abs(r.R - r0.R).max() < 1e-9
    assert np.linalg.norm(r.t - s * r0.t) <= 1e-9 * s * np.linalg.norm(r0.t)
    assert abs(r.cost - s * s * r0.cost) <= 1e-8 * s * s * r0.cost


@pytest.mark.parametrize("off", [1e2, 1e4, 1e6, 1e7])
@pytest.mark.parametrize("s", [1.0, 1e-6, 1e3])
def test_world_offset_invariance(reference, off, s):
    inst, r0 = reference
    c = off * np.array([1.0, -0.7, 0.3])
    r = _solve((inst["points3d"] + c) * s, inst["bearings"])
    assert r.status == "certified"
    assert np.abs(r.R - r0.R).max() < 1e-9
    t_exp = s * (r0.t - r0.R @ c)  # x_cam = R (X + c) + t'  =>  t' = t - R c
    assert np.linalg.norm(r.t - t_exp) <= 1e-9 * np.linalg.norm(t_exp)


# --------------------------------------------------------------------------- nearly planar


def _nearly_planar(rng, n, thickness, noise=0.0):
    a, b = rng.uniform(-0.3, 0.3, 2)
    x, y = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
    Xc = np.column_stack([x, y, 6 + a * x + b * y])
    normal = np.array([-a, -b, 1.0]) / np.linalg.norm([-a, -b, 1.0])
    Xc = Xc + thickness * rng.uniform(-1, 1, n)[:, None] * normal
    Xw, R, t = _to_world(rng, Xc)
    U = _project(Xc)
    if noise:
        U = _project(U + noise * rng.standard_normal(U.shape))
    return Xw, U, R


@pytest.mark.parametrize("thickness", [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 0.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_nearly_planar_noise_free(thickness, seed):
    X, U, R_gt = _nearly_planar(np.random.default_rng(seed), 10, thickness)
    res = _solve(X, U)
    assert res.status == "certified"
    o = O.global_min_oracle(X, U, n_samples=20000)
    assert abs(res.cost - o["cost"]) <= 1e-12 * res.cost_scale
    assert res.n_positive_depth == 10
    assert angle(res.R, o["R"]) < 1e-6 and angle(res.R, R_gt) < 1e-6


@pytest.mark.parametrize("thickness", [1e-4, 1e-6, 1e-8])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nearly_planar_noisy_honest(thickness, seed):
    # with noise the global minimum of Eq. (1) may be the mirror twin behind the camera
    X, U, _ = _nearly_planar(np.random.default_rng(seed), 10, thickness, noise=1e-3)
    res = _solve(X, U)
    assert res.status in ("certified", "behind_camera", "depth_near_zero")
    o = O.global_min_oracle(X, U, n_samples=20000)
    glob = o["minima"][0]
    if res.certificate == "in_front":  # issue 14: proven among the poses all in front
        assert res.n_positive_depth == 10 and 2 * glob["n_positive_depth"] <= 10
    elif res.status == "certified":
        assert res.cost <= glob["cost"] + tolerance(res) + 1e-12 * res.cost_scale
        assert 2 * res.n_positive_depth > 10
    else:
        assert res.cost > glob["cost"]  # the global minimum really is behind the camera
        assert 2 * glob["n_positive_depth"] <= 10


# --------------------------------------------------------------------------- extreme inputs
# The SDP solver's own limits: results with an honest status and finite (or -inf) bounds.


def _extreme_cases():
    rng = np.random.default_rng(3)
    inst = O.make_instance(rng, "ordinary", 10, noise_px=1.0)
    X, U = inst["points3d"], inst["bearings"]
    cases = {}
    for e in (3, 6, 9, 11, 12, 15, 50, 300):
        w = np.ones(10)
        w[0] = 10.0**e
        cases[f"one_weight_1e{e}"] = (X, U, w)
        w = np.full(10, 10.0**-e)
        w[0] = 1.0
        cases[f"weights_1e-{e}_but_one"] = (X, U, w)
    for e in (-300, -150, -50, 50, 150, 200, 300):
        cases[f"X_times_1e{e}"] = (X * 10.0**e, U, None)
    Xf = X.copy()
    Xf[0] *= 1e8
    cases["one_far_point"] = (Xf, U, None)
    for e in (3, 6, 9, 12, 15):
        Ub = np.column_stack([rng.standard_normal((10, 2)) * 10.0**-e, np.ones(10)])
        cases[f"narrow_bearings_1e-{e}"] = (X, Ub, None)
    for e in (3, 6, 9, 12):
        Xl = np.outer(np.linspace(-1, 1, 10), [1.0, 2.0, 3.0]) + 10.0**-e * rng.standard_normal(
            (10, 3)
        )
        cases[f"near_collinear_1e-{e}"] = (Xl, _project(Xl + [0, 0, 10.0]), None)
    for e in (6, 9, 12, 15):
        cases[f"near_coincident_1e-{e}"] = (1 + 10.0**-e * rng.standard_normal((10, 3)), U, None)
    cases["denormal_points"] = (X * 1e-310, U, None)
    cases["mixed_magnitudes"] = (X * np.logspace(-8, 8, 10)[:, None], U, None)
    return cases


EXTREME = _extreme_cases()


@pytest.mark.parametrize("method", ["auto", "relaxation", "slices"])
def test_extreme_inputs_honest(method):
    for name, (X, U, w) in EXTREME.items():
        try:
            res = sospnp.solve_pnp(X, bearings=U, weights=w, method=method, n_slices=20)
        except ValueError:
            continue
        try:
            st = check_consistent(res, len(X))
        except AssertionError as exc:
            raise AssertionError(f"{name} ({method}): {exc}") from None
        if st != "degenerate":
            assert math.isfinite(res.lower_bound) or (
                st != "certified" and res.lower_bound == -math.inf
            )


WELL_SCALED = [
    "one_weight_1e3",
    "one_weight_1e6",
    "one_weight_1e9",
    "weights_1e-3_but_one",
    "weights_1e-6_but_one",
    "X_times_1e-50",
    "X_times_1e50",
    "X_times_1e150",
    "narrow_bearings_1e-3",
    "near_coincident_1e-6",
    "near_coincident_1e-9",
]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the oracle's numpy overflows at 1e150
@pytest.mark.parametrize("name", WELL_SCALED)
def test_extreme_lower_bound_rigorous(name):
    X, U, w = EXTREME[name]
    res = _solve(X, U, weights=w)
    o = O.global_min_oracle(X, U, w, n_samples=20000)
    slack = 1e-9 * res.cost_scale + 1e-7 * o["cost"]
    assert res.lower_bound <= o["cost"] + slack, f"lower bound {res.lower_bound} > min {o['cost']}"
    if res.certified:
        assert res.cost <= o["cost"] + tolerance(res) + slack


# --------------------------------------------------------------------------- known bugs


@pytest.fixture(scope="module")
def base3():
    inst = O.make_instance(np.random.default_rng(3), "ordinary", 10, noise_px=1.0)
    res = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"])
    assert res.status == "certified"
    return inst, res


@pytest.mark.parametrize("s", [1e-150, 1e-100, 1e100, 1e150])
def test_bearing_length_irrelevant(base3, s):
    inst, r0 = base3
    r = _solve(inst["points3d"], inst["bearings"] * s)
    assert r.status == "certified" and np.abs(r.R - r0.R).max() < 1e-12 * 1e3


@pytest.mark.parametrize("which", ["one", "all"])
def test_huge_bearing_not_silently_changed(base3, which):
    inst, r0 = base3
    U = inst["bearings"].copy()
    if which == "one":
        U[0] *= 1e200
    else:
        U *= 1e200
    try:
        r = sospnp.solve_pnp(inst["points3d"], bearings=U)
    except ValueError:
        return  # rejecting it would be fine too
    assert r.status == "certified" and np.abs(r.R - r0.R).max() < 1e-9


def test_tiny_bearing_not_silently_changed(base3):
    inst, r0 = base3
    try:
        r = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"] * 1e-160)
    except ValueError:
        return
    assert r.status == "certified" and np.abs(r.R - r0.R).max() < 1e-9


@pytest.mark.parametrize("wscale", [1e-100, 1e-20, 1e20, 1e100])
def test_uniform_weight_scale_irrelevant(base3, wscale):
    inst, r0 = base3
    r = _solve(inst["points3d"], inst["bearings"], weights=np.full(10, wscale))
    assert r.status == "certified" and np.abs(r.R - r0.R).max() < 1e-12 * 1e3
    assert abs(r.cost - wscale * r0.cost) <= 1e-9 * wscale * r0.cost


@pytest.mark.parametrize("wscale", [1e-150, 1e150])
def test_uniform_weight_scale_extreme(base3, wscale):
    inst, r0 = base3
    r = _solve(inst["points3d"], inst["bearings"], weights=np.full(10, wscale))
    assert r.status == "certified" and np.abs(r.R - r0.R).max() < 1e-9
