"""Checks on sospnp result objects shared by several test modules.

These use only the documented result fields and the independent oracles; they do
not import sospnp themselves.
"""

from __future__ import annotations

import numpy as np
import oracles as O


def solve(sospnp, inst, use_pixels=False, **kw):
    """Run sospnp.solve_pnp on an instance from oracles.make_instance."""
    if use_pixels:
        return sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"], **kw)
    return sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], **kw)


def tol_cost(ref_cost, scale, rel=1e-9, abs_floor=1e-12):
    """Tolerance for comparing two values of the cost: relative with an absolute
    floor proportional to trace(P) (for noise-free cases where the minimum is ~0)."""
    return rel * abs(ref_cost) + abs_floor * scale


def describe(inst, seed=None):
    s = f"kind={inst['kind']} n={inst['n']} noise_px={inst['noise_px']}"
    return s if seed is None else f"{s} seed={seed}"


def check_pose_fields(obj, what="result"):
    """R is a rotation, q a unit quaternion (w,x,y,z) with R = R(q), t finite."""
    R = np.asarray(obj.R, dtype=float)
    t = np.asarray(obj.t, dtype=float)
    q = np.asarray(obj.q, dtype=float)
    assert R.shape == (3, 3), f"{what}.R shape {R.shape}"
    assert t.shape == (3,), f"{what}.t shape {t.shape}"
    assert q.shape == (4,), f"{what}.q shape {q.shape}"
    assert np.all(np.isfinite(R)) and np.all(np.isfinite(t)) and np.all(np.isfinite(q))
    assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12, f"{what}.R not orthonormal"
    assert abs(np.linalg.det(R) - 1.0) < 1e-12, f"{what}.R has det {np.linalg.det(R)}"
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12, f"{what}.q not unit: {q}"
    err = np.abs(O.quat_to_rotmat_homog(q) - R).max()
    assert err < 1e-12, f"{what}: R != R(q) in the Hamilton (w,x,y,z) convention (err {err:.2e})"


def check_result(res, inst, bearings=None, weights=None):
    """Internal consistency of a sospnp result against the documented fields.

    Returns (P, scale) for the instance.
    """
    X = inst["points3d"]
    U = inst["bearings"] if bearings is None else bearings
    P, _ = O.cost_matrix(X, U, weights)
    scale = O.cost_scale(P)
    check_pose_fields(res)
    cost_here = O.eq1_cost(res.R, res.t, X, U, weights)
    assert abs(res.cost - cost_here) <= tol_cost(cost_here, scale), (
        f"result.cost {res.cost!r} != Eq.(1) at the returned pose {cost_here!r}"
    )
    # the returned t is the optimal translation for the returned R
    t_opt = O.optimal_t(res.R, X, U, weights)
    c_opt = O.eq1_cost(res.R, t_opt, X, U, weights)
    assert cost_here - c_opt <= tol_cost(c_opt, scale), "returned t is not optimal for R"
    for name in ("gamma", "lower_bound", "gap", "rel_gap"):
        assert np.isfinite(getattr(res, name)), f"result.{name} not finite"
    assert abs(res.gap - (res.cost - res.lower_bound)) <= 1e-12 * scale + 1e-9 * abs(res.gap), (
        f"gap {res.gap} != cost - lower_bound {res.cost - res.lower_bound}"
    )
    assert res.lower_bound <= res.cost + 1e-12 * scale, "lower_bound above the returned cost"
    assert isinstance(res.certified, (bool, np.bool_))
    assert isinstance(res.status, str)
    if res.certified:
        assert res.status == "certified", f"certified but status {res.status!r}"
    assert int(res.iterations) >= 0
    sols = list(res.solutions)
    assert len(sols) >= 1, "no solutions returned"
    # solutions[0] is the pose returned, the others by increasing cost (types.h)
    costs = [s.cost for s in sols[1:]]
    assert all(a <= b + tol_cost(b, scale) for a, b in zip(costs, costs[1:])), (
        f"solutions[1:] not sorted by cost: {costs}"
    )
    assert np.array_equal(sols[0].R, res.R) and sols[0].cost == res.cost, (
        "solutions[0] is not the pose returned"
    )
    costs = sorted(s.cost for s in sols)
    for k, s in enumerate(sols):
        check_pose_fields(s, f"solutions[{k}]")
        cs = O.eq1_cost(s.R, s.t, X, U, weights)
        assert abs(s.cost - cs) <= tol_cost(cs, scale), f"solutions[{k}].cost != Eq.(1) at its pose"
        assert int(s.n_positive_depth) == O.n_positive_depth(s.R, s.t, X, U), (
            f"solutions[{k}].n_positive_depth {s.n_positive_depth} != "
            f"{O.n_positive_depth(s.R, s.t, X, U)}"
        )
    # (in_front: the pose is proven among the poses all in front; the global one is behind)
    in_front = getattr(res, "certificate", "none") == "in_front"
    behind = res.status in ("behind_camera", "depth_near_zero")
    assert behind or in_front or res.cost <= costs[0] + tol_cost(costs[0], scale), (
        "returned pose is costlier than the best listed solution"
    )
    return P, scale


def depth_forms(X, U):
    """d_i(q) = u_i . (R(q) X_i + t(R(q))) as 4x4 forms (t eliminated, Eq. (1)'s optimal t),
    each scaled to unit spectral norm (the sign of a depth is what the tests use)."""
    _, A = O.cost_matrix(X, U)
    Un = U / np.linalg.norm(U, axis=1, keepdims=True)
    E = np.eye(4)
    out = []
    for i in range(len(X)):
        lin = Un[i] @ (O._C_matrix(X[i]) - A)

        def d(q, lin=lin):
            return lin @ O.quat_to_rotmat_homog(q).reshape(9)

        M = np.array(
            [[0.25 * (d(E[a] + E[b]) - d(E[a] - E[b])) for b in range(4)] for a in range(4)]
        )
        out.append(M / np.abs(np.linalg.eigvalsh(M)).max())
    return out
