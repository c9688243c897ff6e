"""Property-based tests (hypothesis): invariances of the pose and status/number consistency.

Deterministic and bounded: a fixed profile with derandomize=True, no example database,
deadline=None and a modest max_examples. Instances are drawn from numpy generators seeded by
hypothesis-chosen integers, so every failure prints a reproducible seed.
"""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from reliability_checks import angle, check_consistent, rigid

sospnp = pytest.importorskip("sospnp")
hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

PROFILE = settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
    print_blob=True,
)

seeds = st.integers(0, 2**32 - 1)
kinds = st.sampled_from(["ordinary", "quasi_singular", "planar"])
noises = st.sampled_from([0.0, 0.5, 2.0])
sizes = st.integers(4, 30)


def _inst(seed, kind, n, noise):
    return O.make_instance(np.random.default_rng(seed), kind, n, noise_px=noise)


def _solve(X, U, **kw):
    r = sospnp.solve_pnp(X, bearings=U, **kw)
    check_consistent(r, len(X))
    return r


def _same_pose(r1, r2, t_scale, tol_R=1e-9, tol_t=1e-9):
    assert r1.status == r2.status, (r1.status, r2.status)
    if r1.status in ("certified",):
        assert np.abs(r1.R - r2.R).max() < tol_R, np.abs(r1.R - r2.R).max()
        assert np.linalg.norm(r1.t - r2.t) <= tol_t * t_scale, np.linalg.norm(r1.t - r2.t)
    assert abs(r1.cost - r2.cost) <= 1e-8 * max(r1.cost, r2.cost) + 1e-12 * r1.cost_scale


@PROFILE
@given(seed=seeds, kind=kinds, n=sizes, noise=noises, motion_seed=seeds)
def test_world_rigid_motion_moves_pose(seed, kind, n, noise, motion_seed):
    inst = _inst(seed, kind, n, noise)
    X, U = inst["points3d"], inst["bearings"]
    Rm, tm = rigid(np.random.default_rng(motion_seed))
    r0 = _solve(X, U)
    r1 = _solve(X @ Rm.T + tm, U)  # X' = Rm X + tm
    if r0.status != "certified":
        return
    # x_cam = R X + t = (R Rm^T) X' + (t - R Rm^T tm)
    R_exp = r0.R @ Rm.T
    t_exp = r0.t - R_exp @ tm
    assert r1.status == "certified"
    assert np.abs(r1.R - R_exp).max() < 1e-9
    scale = np.linalg.norm(t_exp) + np.abs(X).max() + np.linalg.norm(tm)
    assert np.linalg.norm(r1.t - t_exp) <= 1e-9 * scale
    assert abs(r1.cost - r0.cost) <= 1e-8 * r0.cost + 1e-12 * r0.cost_scale


@PROFILE
@given(seed=seeds, kind=kinds, n=sizes, noise=noises, perm_seed=seeds)
def test_permutation_changes_nothing(seed, kind, n, noise, perm_seed):
    inst = _inst(seed, kind, n, noise)
    X, U = inst["points3d"], inst["bearings"]
    w = np.random.default_rng(seed + 1).uniform(0.5, 2.0, n)
    p = np.random.default_rng(perm_seed).permutation(n)
    r0 = _solve(X, U, weights=w)
    r1 = _solve(X[p], U[p], weights=w[p])
    assert r0.status == r1.status
    if r0.status in ("certified", "behind_camera", "multiple_minima"):
        assert np.abs(r0.R - r1.R).max() < 1e-10
        assert np.linalg.norm(r0.t - r1.t) < 1e-10 * (1 + np.linalg.norm(r0.t))
        assert abs(r0.cost - r1.cost) <= 1e-10 * r0.cost + 1e-13 * r0.cost_scale


@PROFILE
@given(seed=seeds, kind=kinds, n=sizes, noise=noises, log_s=st.floats(-6, 7))
def test_scaling_scales_t(seed, kind, n, noise, log_s):
    inst = _inst(seed, kind, n, noise)
    X, U = inst["points3d"], inst["bearings"]
    s = 10.0**log_s
    r0 = _solve(X, U)
    r1 = _solve(X * s, U)
    assert r0.status == r1.status
    if r0.status == "certified":
        assert np.abs(r1.R - r0.R).max() < 1e-9
        assert np.linalg.norm(r1.t - s * r0.t) <= 1e-9 * s * (1 + np.linalg.norm(r0.t))
        assert abs(r1.cost - s * s * r0.cost) <= 1e-8 * s * s * r0.cost + 1e-12 * r1.cost_scale


@PROFILE
@given(
    seed=seeds,
    kind=st.sampled_from(["ordinary", "quasi_singular"]),
    n=st.integers(4, 20),
    extra_seed=seeds,
)
def test_adding_consistent_point_keeps_pose(seed, kind, n, extra_seed):
    inst = _inst(seed, kind, n, 0.0)
    X, U = inst["points3d"], inst["bearings"]
    r0 = _solve(X, U)
    rng = np.random.default_rng(extra_seed)
    xc = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(3, 9)])  # camera frame
    xw = inst["R_gt"].T @ (xc - inst["t_gt"])
    r1 = _solve(np.vstack([X, xw]), np.vstack([U, xc / np.linalg.norm(xc)]))
    assert r0.status == "certified" and r1.status == "certified"
    assert angle(r0.R, inst["R_gt"]) < 1e-7 and angle(r1.R, inst["R_gt"]) < 1e-7
    assert np.abs(r1.R - r0.R).max() < 1e-7
    assert np.linalg.norm(r1.t - r0.t) < 1e-7 * (1 + np.linalg.norm(r0.t))


@PROFILE
@given(
    seed=seeds,
    kind=kinds,
    n=st.integers(3, 40),
    noise=st.sampled_from([0.0, 0.5, 5.0, 50.0]),
    method=st.sampled_from(["auto", "relaxation", "slices"]),
    pixels=st.booleans(),
    weighted=st.booleans(),
)
def test_status_consistent_with_numbers(seed, kind, n, noise, method, pixels, weighted):
    inst = _inst(seed, kind, n, noise)
    w = np.random.default_rng(seed).uniform(0.0, 3.0, n) if weighted else None
    if w is not None:
        w[0] = 1.0
    if pixels:
        r = sospnp.solve_pnp(
            inst["points3d"], inst["points2d"], inst["K"], weights=w, method=method, n_slices=20
        )
    else:
        r = sospnp.solve_pnp(
            inst["points3d"], bearings=inst["bearings"], weights=w, method=method, n_slices=20
        )
    st_ = check_consistent(r, n)
    if st_ != "degenerate":
        # the reported cost is Eq. (1) at the reported pose
        c = O.eq1_cost(r.R, r.t, inst["points3d"], inst["bearings"], w)
        assert abs(r.cost - c) <= 1e-9 * c + 1e-12 * r.cost_scale


@PROFILE
@given(seed=seeds, kind=kinds, n=sizes, noise=noises)
def test_batch_matches_single(seed, kind, n, noise):
    inst = _inst(seed, kind, n, noise)
    X, U = inst["points3d"], inst["bearings"]
    r = sospnp.solve_pnp(X, bearings=U)
    b = sospnp.solve_pnp_batch(
        np.vstack([X, X]), bearings=np.vstack([U, U]), offsets=[0, n, 2 * n], num_threads=2
    )
    for i in range(2):
        assert b.status_names[i] == r.status
        np.testing.assert_array_equal(b.R[i], r.R)
        np.testing.assert_array_equal(b.t[i], r.t)
        assert b.cost[i] == r.cost and b.lower_bound[i] == r.lower_bound
        assert bool(b.certified[i]) == r.certified
