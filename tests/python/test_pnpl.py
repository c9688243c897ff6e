"""sospnp.solve_pnpl (points and lines, docs/lines.md) against independent oracles.

The oracles are written here from the formula, without sospnp:

    E(R, t) = sum_i |(I - u_i u_i^T)(R X_i + t)|^2 + sum_j sum_k (n_j . (R P_jk + t))^2,

u_i = normalize(K^-1 [x_i, 1]), n_j = normalize(b_j1 x b_j2) from the two end pixels of image
segment j: (a) a scipy many-start least-squares minimisation of E over (q, t); (d) the 10x10 SOS
bound of Algorithm 1 solved by cvxpy (Clarabel) on the quartic r^T P r with P assembled here.
"""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from scipy.optimize import least_squares, minimize

sospnp = pytest.importorskip("sospnp")

K = O.default_K()
KINV = np.linalg.inv(K)


# ---- scenes ----------------------------------------------------------------------------------


def _project(xc):
    p = xc @ K.T
    return p[:, :2] / p[:, 2:]


def make_scene(rng, n, m, noise_px=0.0, sub=(0.0, 1.0)):
    """n points and m line segments in front of a camera at a random pose. lines3d: the 3D end
    points; lines2d: the pixels of the points at fractions `sub` along each segment, noisy."""
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.uniform(-1, 1, 3)

    def box(k):
        return np.column_stack(
            [rng.uniform(-2, 2, k), rng.uniform(-1.5, 1.5, k), rng.uniform(4, 8, k)]
        )

    xc = box(n)
    a, b = box(m), box(m)
    X = (xc - t) @ R  # R^T (x - t)
    L = np.stack([(a - t) @ R, (b - t) @ R], axis=1)
    px = _project(xc) + rng.normal(scale=noise_px, size=(n, 2))
    s0, s1 = sub
    ends = [_project(a + s * (b - a)) for s in (s0, s1)]
    l2 = np.stack(ends, axis=1) + rng.normal(scale=noise_px, size=(m, 2, 2))
    return dict(X=X, px=px, L=L, l2=l2, R=R, t=t)


def bearings(px):
    u = np.column_stack([px, np.ones(len(px))]) @ KINV.T
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def normals(l2):
    b1, b2 = bearings(l2[:, 0]), bearings(l2[:, 1])
    nn = np.cross(b1, b2)
    return nn / np.linalg.norm(nn, axis=1, keepdims=True)


def solve(sc, **kw):
    return sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"], sc["l2"], K, **kw)


# ---- oracle (a): E minimised over (q, t) from many starts --------------------------------------


def residuals(theta, X, U, L, N):
    R = O.quat_to_rotmat(theta[:4])
    t = theta[4:]
    x = X @ R.T + t
    rp = x - U * np.sum(U * x, axis=1, keepdims=True)
    y = L @ R.T + t  # (m, 2, 3)
    rl = np.einsum("jc,jkc->jk", N, y)
    return np.concatenate([rp.ravel(), rl.ravel()])


def energy(R, t, X, U, L, N):
    q = O.rotmat_to_quat(R)
    r = residuals(np.concatenate([q, t]), X, U, L, N)
    return float(r @ r)


def best_t(R, X, U, L, N):
    """The least-squares translation of E at R (linear)."""
    rows, rhs = [], []
    for x, u in zip(X, U):
        Q = np.eye(3) - np.outer(u, u)
        rows.append(Q)
        rhs.append(-Q @ R @ x)
    for P2, nj in zip(L, N):
        for p in P2:
            rows.append(nj[None, :])
            rhs.append(np.array([-nj @ R @ p]))
    return np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]


def depths(R, t, X, U, L):
    """The points' depths along their bearings and the lines' points' z (camera frame)."""
    return np.concatenate([np.sum(U * (X @ R.T + t), axis=1), (L @ R.T + t)[..., 2].ravel()])


def many_start_min(sc, seed, n_starts=24):
    """(the least E found, the least E found at a local minimum with every depth > 0)."""
    X, U, L, N = sc["X"], bearings(sc["px"]), sc["L"], normals(sc["l2"])
    rng = np.random.default_rng(seed)
    best, best_front = np.inf, np.inf
    for q0 in rng.normal(size=(n_starts, 4)):
        R0 = O.quat_to_rotmat(q0)
        th0 = np.concatenate([q0 / np.linalg.norm(q0), best_t(R0, X, U, L, N)])
        sol = least_squares(
            residuals,
            th0,
            args=(X, U, L, N),
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
            max_nfev=2000,
        )
        e = float(sol.fun @ sol.fun)
        best = min(best, e)
        if (depths(O.quat_to_rotmat(sol.x[:4]), sol.x[4:], X, U, L) > 0).all():
            best_front = min(best_front, e)
    return best, best_front


def front_min(sc, seed, n_starts=12):
    """The least E found over the poses with every depth >= 0 (the in-front claim's set): SLSQP
    over (q, t) with the depths as constraints, from random rotations with their least-squares
    translation pushed along z until every depth is >= 0 (z raises every depth: u_z > 0)."""
    X, U, L, N = sc["X"], bearings(sc["px"]), sc["L"], normals(sc["l2"])
    rng = np.random.default_rng(seed + 1)
    best = np.inf

    def f(th):
        r = residuals(th, X, U, L, N)
        return float(r @ r)

    def g(th):
        return depths(O.quat_to_rotmat(th[:4]), th[4:], X, U, L)

    for q0 in rng.normal(size=(n_starts, 4)):
        R0 = O.quat_to_rotmat(q0)
        t0 = best_t(R0, X, U, L, N)
        d = depths(R0, t0, X, U, L)
        dz = np.concatenate([U[:, 2], np.ones(L.shape[0] * 2)])
        t0 = t0 + [0, 0, max(0.0, float(np.max(-d / dz))) + 1e-3]
        sol = minimize(
            f,
            np.concatenate([q0 / np.linalg.norm(q0), t0]),
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": g}],
            options={"ftol": 1e-16, "maxiter": 500},
        )
        if (g(sol.x) >= 0).all():
            best = min(best, f(sol.x))
    return best


# ---- oracle (d): Algorithm 1's SDP on P assembled here ------------------------------------------


def cost_matrix(X, U, L, N):
    """P with E(R, t(R)) = r^T P r (r = R.reshape(9)), by a plain loop over the blocks."""
    blocks = [(np.eye(3) - np.outer(u, u), x) for x, u in zip(X, U)]
    blocks += [(np.outer(nj, nj), p) for P2, nj in zip(L, N) for p in P2]
    c = np.mean([p for _, p in blocks], axis=0)
    S = sum(Q for Q, _ in blocks)
    B = sum(Q @ O._C_matrix(p - c) for Q, p in blocks)
    A = np.linalg.solve(S, B)
    P = sum((O._C_matrix(p - c) - A).T @ Q @ (O._C_matrix(p - c) - A) for Q, p in blocks)
    return 0.5 * (P + P.T)


def sdp_bound(P):
    import cvxpy as cp

    scale = np.trace(P)
    c = O.quartic_coefficients(P / scale)
    G = cp.Variable((10, 10), symmetric=True)
    gamma = cp.Variable()
    cons = [G >> 0, O.gram_map() @ cp.vec(G, order="C") == c - gamma * O.norm4_coefficients()]
    prob = cp.Problem(cp.Maximize(gamma), cons)
    prob.solve(solver="CLARABEL")
    assert prob.status in ("optimal", "optimal_inaccurate"), prob.status
    return float(gamma.value) * scale


# ---- the tests ---------------------------------------------------------------------------------

MIXES = [(0, m) for m in (4, 5, 6, 8, 10, 14, 20)] + [(2, 2), (3, 3), (10, 10)]
NOISES = (0.0, 0.5, 1.0, 2.0)
SCENES = [(n, m, noise, k) for n, m in MIXES for noise in NOISES for k in range(5)]  # 200


def test_many_start_oracle_over_200_scenes():
    """Certified results sit at the many-start minimum of E (never above it by more than the
    tolerance), the lower bound never above it; >= 99% of the 200 scenes certify. Where the
    global minimum is behind the camera the claim (certificate "in_front") is about the poses
    with every depth >= 0: the oracle is then the least E found in front (the unconstrained
    local minima in front, and SLSQP with the depths as constraints)."""
    certified = in_front = 0
    for n, m, noise, k in SCENES:
        seed = O.stable_seed("pnpl", n, m, noise, k)
        sc = make_scene(np.random.default_rng(seed), n, m, noise)
        res = solve(sc)
        e_min, e_front = many_start_min(sc, seed)
        where = f"n={n} m={m} noise={noise} k={k} seed={seed}: {res} {res.certificate}"
        assert res.status != "degenerate", where
        # E evaluated directly at the returned pose, by the formula here
        X, U, L, N = sc["X"], bearings(sc["px"]), sc["L"], normals(sc["l2"])
        assert abs(energy(res.R, res.t, X, U, L, N) - res.cost) <= 1e-9 * res.cost_scale, where
        # the in-front certificate bounds the poses with every depth >= 0 only (docs/in_front.md)
        if res.certificate == "in_front":
            e_front = min(e_front, front_min(sc, seed))
        ref = e_front if res.certificate == "in_front" else e_min
        in_front += res.certificate == "in_front"
        tol = 1e-9 * res.cost_scale + 1e-6 * min(ref, res.cost)
        assert res.lower_bound <= ref + tol, f"{where}: bound above the oracle's {ref}"
        if res.certified:
            certified += 1
            assert (depths(res.R, res.t, X, U, L) > 0).all(), where
            assert res.cost <= ref + tol, f"{where}: certified cost above the oracle's {ref}"
            assert res.cost - res.lower_bound <= tol
    print(f"certified {certified}/{len(SCENES)} ({in_front} by the in-front bound)")
    frac = certified / len(SCENES)
    assert frac >= 0.99, f"certified {certified}/{len(SCENES)}"


@pytest.mark.parametrize("n,m", [(0, 3), (0, 4), (0, 9), (2, 2), (3, 3), (1, 2), (2, 1), (10, 10)])
def test_noise_free_recovers_the_pose(n, m):
    """Noise-free: E = 0 at the true pose. Minimal samples (n + m = 3: P1P2L, P2P1L, ...) have
    several exact poses (status multiple_minima, each listed in solutions); else it is the one."""
    sc = make_scene(np.random.default_rng(O.stable_seed("exact", n, m)), n, m)
    res = solve(sc)
    poses = [res] if n + m > 3 else res.solutions
    assert res.status == ("certified" if n + m > 3 else "multiple_minima"), res
    assert len(poses) >= 1 + (n + m == 3)
    err = min(O.rotation_angle_between(s.R, sc["R"]) + np.linalg.norm(s.t - sc["t"]) for s in poses)
    assert err < 1e-6 * (1 + np.linalg.norm(sc["t"]))


def test_sub_segments_give_the_same_pose():
    """Only the image line matters: other points of the same (noisy) image lines, the same pose."""
    rng = np.random.default_rng(O.stable_seed("sub"))
    sc = make_scene(rng, 3, 6, noise_px=1.0)
    res = solve(sc)
    d = sc["l2"][:, 1] - sc["l2"][:, 0]
    for s0, s1 in [(0.2, 0.7), (-0.5, 0.3), (1.4, 0.9)]:
        sub = np.stack([sc["l2"][:, 0] + s0 * d, sc["l2"][:, 0] + s1 * d], axis=1)
        r2 = sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"], sub, K)
        assert r2.certified
        assert O.rotation_angle_between(res.R, r2.R) < 1e-8
        assert np.linalg.norm(res.t - r2.t) < 1e-8 * (1 + np.linalg.norm(res.t))
        assert abs(res.cost - r2.cost) <= 1e-9 * res.cost_scale


def test_bearings_and_normals_equal_pixels():
    sc = make_scene(np.random.default_rng(O.stable_seed("bearings")), 4, 4, noise_px=1.0)
    a = solve(sc)
    b = sospnp.solve_pnpl(
        sc["X"], None, sc["L"], None, bearings=bearings(sc["px"]), line_normals=normals(sc["l2"])
    )
    assert O.rotation_angle_between(a.R, b.R) < 1e-9
    assert abs(a.cost - b.cost) <= 1e-9 * a.cost_scale


@pytest.mark.parametrize("n,m", [(0, 12), (5, 20), (3, 9)])
def test_normals_of_any_length_give_the_same_solve(n, m):
    """A line's plane is its normal's direction: normals scaled by 1e-150, 1e150 or 1e-5 (every
    third one; |n|^2 then under- or overflows, the kernels' one-at-a-time path) give the unit
    normals' pose, cost and status; with 12 or 20 lines both the SIMD blocks and the rest."""
    sc = make_scene(np.random.default_rng(O.stable_seed("lengths", n, m)), n, m, noise_px=1.0)
    U, N = bearings(sc["px"]), normals(sc["l2"])
    a = sospnp.solve_pnpl(sc["X"], None, sc["L"], None, bearings=U, line_normals=N)
    for scale in (1e-150, 1e150, 1e-5):
        Ns = N.copy()
        Ns[::3] *= scale
        b = sospnp.solve_pnpl(sc["X"], None, sc["L"], None, bearings=U, line_normals=Ns)
        assert b.status == a.status and b.n_positive_depth == a.n_positive_depth, scale
        assert O.rotation_angle_between(a.R, b.R) < 1e-9, scale
        assert abs(a.cost - b.cost) <= 1e-9 * a.cost_scale, scale


CAMERAS = {
    "opencv": dict(model="opencv", fx=800, fy=800, cx=320, cy=240, dist=[-0.2, 0.05, 1e-3, 0, 0]),
    "fisheye": dict(model="fisheye", fx=400, fy=400, cx=320, cy=240, dist=[0.05, -0.01, 0, 0]),
    "bearing": dict(model="bearing"),
}


@pytest.mark.parametrize("model", sorted(CAMERAS))
def test_camera_models(model):
    """Every camera model: the pixels go through its to_bearings (for a distorted camera the
    image of a 3D line is a curve; any two of its pixels give the plane). The bearing camera
    takes (n, 3) and (m, 2, 3) bearings."""
    cam = sospnp.Camera(**CAMERAS[model])
    rng = np.random.default_rng(O.stable_seed("camera", model))
    sc = make_scene(rng, 2, 5)
    xc = sc["X"] @ sc["R"].T + sc["t"]
    lc = sc["L"] @ sc["R"].T + sc["t"]
    sub = lc[:, 0] + 0.3 * (lc[:, 1] - lc[:, 0])  # another point of each line
    px = cam.project(xc)
    l2 = np.stack([cam.project(lc[:, 0]), cam.project(sub)], axis=1)
    res = sospnp.solve_pnpl(sc["X"], px, sc["L"], l2, camera=cam)
    assert res.certified, res
    assert O.rotation_angle_between(res.R, sc["R"]) < 1e-6
    assert np.linalg.norm(res.t - sc["t"]) < 1e-6 * (1 + np.linalg.norm(sc["t"]))


@pytest.mark.parametrize("n,m,noise", [(0, 5, 1.0), (2, 2, 0.5), (3, 3, 2.0), (10, 10, 1.0)])
def test_bound_against_cvxpy(n, m, noise):
    """Algorithm 1's bound on the same quartic, solved by cvxpy/Clarabel: sospnp's rigorous bound
    is below the raw SDP value; both are at the certified cost."""
    pytest.importorskip("cvxpy")
    sc = make_scene(np.random.default_rng(O.stable_seed("cvx", n, m, noise)), n, m, noise)
    res = solve(sc)
    P = cost_matrix(sc["X"], bearings(sc["px"]), sc["L"], normals(sc["l2"]))
    gamma = sdp_bound(P)
    scale = np.trace(P)
    assert res.lower_bound <= gamma + 1e-7 * scale
    assert abs(res.gamma - gamma) <= 1e-6 * scale or res.iterations == 0
    if res.certified:
        assert abs(gamma - res.cost) <= 1e-6 * scale


def test_points_only_is_solve_pnp():
    sc = make_scene(np.random.default_rng(O.stable_seed("points")), 8, 0, noise_px=1.0)
    a = solve(sc)
    b = sospnp.solve_pnp(sc["X"], sc["px"], K)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.t, b.t) and a.cost == b.cost
    assert a.lower_bound == b.lower_bound and a.status == b.status


def _lines_through(rng, c, m):
    d = rng.normal(size=(m, 3))
    return np.stack([c + d, c - 0.5 * d], axis=1)


def test_degenerate_inputs():
    rng = np.random.default_rng(O.stable_seed("degenerate"))
    R, t = np.eye(3), np.array([0.1, -0.2, 0.3])

    def observe(X, L, noise=0.3):
        xc, lc = X @ R.T + t, L @ R.T + t
        px = _project(xc) + rng.normal(scale=noise, size=(len(X), 2))
        l2 = np.stack([_project(lc[:, 0]), _project(lc[:, 1])], axis=1)
        return px, l2 + rng.normal(scale=noise, size=l2.shape)

    none = np.zeros((0, 3))
    cases = {}
    box = lambda k: rng.uniform([-1, -1, 4], [1, 1, 7], (k, 3))  # noqa: E731
    cases["1 point + 1 line"] = (box(1), np.stack([box(1), box(1)], axis=1))
    cases["2 lines"] = (none, np.stack([box(2), box(2)], axis=1))
    cases["2 points"] = (box(2), np.zeros((0, 2, 3)))
    a = box(6)
    cases["parallel lines"] = (none, np.stack([a, a + [0.3, 0.4, 0.5]], axis=1))
    cases["concurrent lines"] = (none, _lines_through(rng, np.array([0.2, 0.1, 5.0]), 6))
    for what, (X, L) in cases.items():
        px, l2 = observe(X, L)
        res = sospnp.solve_pnpl(X, px, L, l2, K)
        assert res.status == "degenerate", f"{what}: {res}"
        assert np.isnan(res.R).all()


@pytest.mark.parametrize(
    "kw,exc,pattern",
    [
        (dict(lines3d=np.zeros((4, 3))), ValueError, r"^lines3d: expected shape \(m, 2, 3\)"),
        (dict(lines2d=np.zeros((4, 2, 3))), ValueError, r"^lines2d: expected shape \(m, 2, 2\)"),
        (dict(lines2d=np.zeros((3, 2, 2))), ValueError, r"^lines2d: expected 4 segments"),
        (dict(points2d=np.zeros((2, 2))), ValueError, r"^points2d: expected 3 rows"),
        (dict(points3d=np.zeros((3, 2))), ValueError, r"^points3d: expected shape \(n, 3\)"),
        (dict(line_weights=np.ones(3)), ValueError, r"^line_weights: expected shape \(4,\)"),
        (dict(line_weights=-np.ones(4)), ValueError, r"^line_weights: must be finite and non-neg"),
        (dict(lines3d="abc"), TypeError, r"^lines3d: expected real numbers"),
        (dict(lines2d=None), ValueError, r"^lines2d: give points2d and lines2d"),
    ],
)
def test_bad_arguments_name_themselves(kw, exc, pattern):
    sc = make_scene(np.random.default_rng(1), 3, 4)
    args = dict(points3d=sc["X"], points2d=sc["px"], lines3d=sc["L"], lines2d=sc["l2"])
    extra = {k: v for k, v in kw.items() if k not in args}
    args.update(kw)
    with pytest.raises(exc, match=pattern):
        sospnp.solve_pnpl(
            args["points3d"], args["points2d"], args["lines3d"], args["lines2d"], K, **extra
        )


def test_bad_values_name_themselves():
    sc = make_scene(np.random.default_rng(2), 3, 4)
    L = sc["L"].copy()
    L[1, 1] = L[1, 0]
    with pytest.raises(ValueError, match=r"^lines3d: line 1 has two equal points"):
        sospnp.solve_pnpl(sc["X"], sc["px"], L, sc["l2"], K)
    l2 = sc["l2"].copy()
    l2[2, 1] = l2[2, 0]
    with pytest.raises(ValueError, match=r"^lines2d: segment 2 has two ends"):
        sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"], l2, K)
    l2[2, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"^lines2d: contains NaN"):
        sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"], l2, K)


def test_weights():
    """Weights enter E linearly: all doubled, the same pose at twice the cost; a line of weight 0
    is a line left out; point weights against line weights move the optimum as the formula says
    (E of the weighted formula at sospnp's pose equals its cost)."""
    sc = make_scene(np.random.default_rng(O.stable_seed("weights")), 4, 6, noise_px=1.0)
    a = solve(sc)
    b = solve(sc, weights=2 * np.ones(4), line_weights=2 * np.ones(6))
    assert O.rotation_angle_between(a.R, b.R) < 1e-9
    assert abs(b.cost - 2 * a.cost) <= 1e-9 * b.cost_scale
    v = np.ones(6)
    v[2] = 0
    c = solve(sc, line_weights=v)
    keep = np.arange(6) != 2
    d = sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"][keep], sc["l2"][keep], K)
    assert O.rotation_angle_between(c.R, d.R) < 1e-9 and abs(c.cost - d.cost) <= 1e-9 * d.cost_scale
    w, v = np.array([1.0, 0.2, 3.0, 0.5]), np.array([0.1, 2.0, 1.0, 0.0, 5.0, 1.0])
    e = solve(sc, weights=w, line_weights=v)
    assert e.certified
    X, U, L, N = sc["X"], bearings(sc["px"]), sc["L"], normals(sc["l2"])
    x, y = X @ e.R.T + e.t, L @ e.R.T + e.t
    rp = x - U * np.sum(U * x, axis=1, keepdims=True)
    direct = w @ np.sum(rp**2, axis=1) + v @ np.sum(np.einsum("jc,jkc->jk", N, y) ** 2, axis=1)
    assert abs(direct - e.cost) <= 1e-9 * e.cost_scale
    assert O.rotation_angle_between(e.R, a.R) > 1e-6  # the weights matter
