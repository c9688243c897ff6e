"""Planar scenes certified in closed form (issue 18; src/sos/twin_certificate.h).

On planar scenes both mirror twins minimise Eq. (1); the closed-form certificate puts both in
the kernel of its Gram matrix. Checked against independent oracles: a many-start Riemannian
Newton search for the global minimum (the certified bound is never above it) and the generic
SDP solver cvxpy/Clarabel on the same relaxation (the bound agrees with it); the pose returned
is the twin in front of the camera and matches the interior-point method run the paper's way.
"""

import numpy as np
import oracles as O
import pytest
import sospnp

NOISES = (0.0, 0.5, 2.0, 5.0)


def _solve(inst, **kw):
    return sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], **kw)


@pytest.mark.parametrize("noise", NOISES)
def test_closed_form_reached_and_sound(noise):
    """n = 10..60: certified with no interior-point iteration on >= 95% of the scenes; the
    lower bound is never above the many-start minimum and within 1e-9 (relative to the cost
    scale) of it; the pose is in front of the camera."""
    closed = total = 0
    for seed in range(40):
        rng = np.random.default_rng(O.stable_seed("planar_cf", noise, seed))
        n = int(rng.integers(10, 61))
        inst = O.make_instance(rng, "planar", n, noise)
        res = _solve(inst)
        orc = O.global_min_oracle(inst["points3d"], inst["bearings"], seed=seed, n_samples=5000)
        total += 1
        closed += bool(res.certified and res.iterations == 0)
        assert res.certified, seed
        scale = res.cost_scale
        assert res.lower_bound <= orc["cost"] + 1e-12 * scale, (seed, res.lower_bound, orc["cost"])
        assert orc["cost"] - res.lower_bound <= 1e-9 * scale, (seed, res.lower_bound, orc["cost"])
        assert res.n_positive_depth == n, seed
        assert abs(res.cost - orc["cost"]) <= 1e-9 * scale, seed
    assert closed >= 0.95 * total, (closed, total)


@pytest.mark.parametrize("noise", (0.5, 5.0))
def test_bound_agrees_with_cvxpy(noise):
    """The closed-form bound matches the generic SDP solver's optimum of the same relaxation
    (Clarabel's default accuracy, ~1e-7 of the cost scale)."""
    for seed in range(6):
        rng = np.random.default_rng(O.stable_seed("planar_cvx", noise, seed))
        inst = O.make_instance(rng, "planar", 12 + 7 * seed, noise)
        res = _solve(inst)
        assert res.certified and res.iterations == 0, seed
        g = O.sdp_bound_cvxpy(inst["points3d"], inst["bearings"])
        assert abs(res.lower_bound - g) <= 1e-6 * res.cost_scale, (seed, res.lower_bound, g)


def test_same_pose_as_paper_path():
    """The closed form changes how the bound is proven, not the answer: the same pose (to
    rounding) and cost as the interior-point method run the paper's way."""
    for seed in range(30):
        rng = np.random.default_rng(O.stable_seed("planar_paper", seed))
        inst = O.make_instance(rng, "planar", 8 + seed, NOISES[seed % 4])
        fast = _solve(inst)
        slow = _solve(inst, fast_certificate=False)
        assert fast.iterations == 0 and slow.iterations > 0, seed
        assert fast.certified and slow.certified, seed
        assert abs(fast.cost - slow.cost) <= 1e-10 * fast.cost_scale, seed
        assert O.rotation_angle_between(fast.R, slow.R) < 1e-6, seed
