"""Shared checks for the reliability tests (test_degenerate, test_properties, test_fuzz, ...).

``check_consistent(res)`` asserts that a PnPResult's status agrees with its numbers, using only
documented fields (docs/certificates.md, "Statuses"; include/sospnp/types.h).
"""

from __future__ import annotations

import math

import numpy as np
import oracles as O
from scipy.spatial.transform import Rotation

ABS_TOL = 1e-9  # SolveOptions::certify_abs_tolerance (default)
REL_TOL = 1e-6  # SolveOptions::certify_rel_tolerance (default)

KNOWN_STATUSES = {
    "certified",
    "not_certified",
    "degenerate",
    "max_iterations",
    "numerical_error",
    "invalid_input",
    "multiple_minima",
    "behind_camera",
    "best_found",
    "upper_bound",
    "depth_near_zero",
}
# statuses that claim the lower bound closes the gap
CLOSED_STATUSES = {"certified", "multiple_minima"}


def tolerance(res, cost=None):
    c = res.cost if cost is None else cost
    return ABS_TOL * res.cost_scale + REL_TOL * c


def check_rotation(R, q, what):
    R = np.asarray(R, dtype=float)
    q = np.asarray(q, dtype=float)
    assert R.shape == (3, 3) and q.shape == (4,), what
    assert np.all(np.isfinite(R)) and np.all(np.isfinite(q)), f"{what}: non-finite pose"
    assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12, f"{what}: R not orthonormal"
    assert abs(np.linalg.det(R) - 1.0) < 1e-12, f"{what}: det R = {np.linalg.det(R)}"
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12, f"{what}: |q| = {np.linalg.norm(q)}"
    assert np.abs(O.quat_to_rotmat_homog(q) - R).max() < 1e-12, f"{what}: R != R(q)"


def check_consistent(res, n_points=None):
    """Every status is consistent with its numbers. Returns the status."""
    st = res.status
    assert st in KNOWN_STATUSES, f"unknown status {st!r}"
    assert isinstance(res.certified, (bool, np.bool_))
    assert res.certified == (st == "certified"), f"certified={res.certified} but status {st!r}"
    if n_points is not None:
        assert res.n_points == n_points
    if st == "degenerate":
        assert not res.certified
        assert np.all(np.isnan(res.R)) and np.all(np.isnan(res.t)) and np.all(np.isnan(res.q))
        assert math.isnan(res.cost)
        return st
    check_rotation(res.R, res.q, "result")
    assert np.all(np.isfinite(res.t)), "result.t not finite"
    assert math.isfinite(res.cost) and res.cost >= 0.0, f"cost {res.cost}"
    assert math.isfinite(res.cost_scale) and res.cost_scale >= 0.0, f"cost_scale {res.cost_scale}"
    lb = res.lower_bound
    assert not math.isnan(lb), "lower_bound is NaN"
    assert lb < math.inf
    if st == "upper_bound":
        assert lb == -math.inf
    # gap == cost - lower_bound (bit-exact: it is computed that way), lower_bound <= cost
    assert res.gap == res.cost - lb, f"gap {res.gap!r} != cost - lower_bound {res.cost - lb!r}"
    assert lb <= res.cost, f"lower_bound {lb!r} > cost {res.cost!r}"
    assert not math.isnan(res.upper_bound)  # (its meaning changed across versions)
    closes = res.gap <= tolerance(res)
    if res.certified:
        assert closes, f"certified with gap {res.gap} > tol {tolerance(res)}"
    if st in CLOSED_STATUSES:
        assert closes, f"status {st} but the gap {res.gap} does not close"
    if st in ("not_certified", "best_found", "max_iterations", "numerical_error", "upper_bound"):
        assert not closes, f"status {st} but the gap {res.gap} closes (should be certified)"
    if math.isfinite(res.gap):
        expect = (
            res.gap / max(res.cost, 1e-12 * res.cost_scale, 2.2250738585072014e-308)
            if res.cost_scale > 0
            else None
        )
        if expect is not None and math.isfinite(expect):
            assert abs(res.rel_gap - expect) <= 1e-12 * abs(expect) + 1e-300
    assert res.iterations >= 0 and res.slice_iterations >= 0
    sols = list(res.solutions)
    check_solutions(res)
    for k, s in enumerate(sols):
        check_rotation(s.R, s.q, f"solutions[{k}]")
        assert np.all(np.isfinite(s.t)) and math.isfinite(s.cost) and s.cost >= 0.0
        assert 0 <= s.n_positive_depth <= res.n_points
    lowest = min(s.cost for s in sols)
    # in_front (issue 14): proven among the poses all in front; the global minimum is behind
    assert (
        st in ("behind_camera", "depth_near_zero")
        or getattr(res, "certificate", "none") == "in_front"
        or res.cost <= lowest + tolerance(res, lowest)
    )
    if st in ("behind_camera", "depth_near_zero"):
        assert not res.certified and res.certificate == "none"
    return st


def rotation_angle(Ra, Rb) -> float:
    """The angle of Ra^T Rb (rad), accurate near 0: 2 asin(|Ra - Rb|_F / (2 sqrt 2))."""
    return 2.0 * math.asin(
        min(1.0, float(np.linalg.norm(np.asarray(Ra) - np.asarray(Rb))) / (2.0 * math.sqrt(2.0)))
    )


def check_solutions(res) -> None:
    """PnPResult.solutions (include/sospnp/types.h): the returned pose first, the others by
    increasing cost, no two the same minimum (rotations within 1e-9 rad, costs within
    1e-12 max(cost_a, cost_b, cost_scale), equal counts in front)."""
    sols = list(res.solutions)
    assert len(sols) >= 1, "no solutions"
    s0 = sols[0]
    assert (
        np.array_equal(s0.R, res.R)
        and np.array_equal(s0.t, res.t)
        and s0.cost == res.cost
        and s0.n_positive_depth == res.n_positive_depth
    ), "solutions[0] is not the pose"
    rest = [s.cost for s in sols[1:]]
    assert rest == sorted(rest), f"solutions[1:] not sorted by cost: {rest}"
    for a in range(len(sols)):
        for b in range(a):
            sa, sb = sols[a], sols[b]
            same = (
                rotation_angle(sa.R, sb.R) < 1e-9
                and abs(sa.cost - sb.cost) <= 1e-12 * max(sa.cost, sb.cost, res.cost_scale)
                and sa.n_positive_depth == sb.n_positive_depth
            )
            assert not same, f"solutions[{b}] and solutions[{a}] are the same minimum"


def rigid(rng):
    return Rotation.random(random_state=rng).as_matrix(), rng.uniform(-3, 3, 3)


def angle(R1, R2):
    return O.rotation_angle_between(R1, R2)
