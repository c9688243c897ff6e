"""Independent reference implementations ("oracles") for testing sospnp.

Nothing here imports sospnp: only numpy, scipy and (for the SDP bound) cvxpy.

Conventions (the same as sospnp's public API):

* pose: ``x_cam = R @ X_world + t``, OpenCV camera frame (z forward);
* quaternions are ``(w, x, y, z)``, scalar first, Hamilton convention, and
  ``R(q)`` is the usual active rotation matrix of ``q`` (homogeneous of degree
  2 in ``q``, so ``R(q) = |q|^2 * rotation`` for non-unit ``q``);
* ``r = vec(R)`` is row-major (``r = R.reshape(9)``);
* the object-space cost (Eq. 1) is
  ``sum_i w_i ||(I - u_i u_i^T)(R p_i + t)||^2`` with unit bearings ``u_i``.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial.transform import Rotation

# ---------------------------------------------------------------------------
# quaternions and rotations
# ---------------------------------------------------------------------------


def quat_to_rotmat_homog(q):
    """R(q) for quaternions q = (w, x, y, z), shape (..., 4) -> (..., 3, 3).

    Homogeneous quadratic (no normalisation), Hamilton convention.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = w * w + x * x - y * y - z * z
    R[..., 0, 1] = 2.0 * (x * y - w * z)
    R[..., 0, 2] = 2.0 * (x * z + w * y)
    R[..., 1, 0] = 2.0 * (x * y + w * z)
    R[..., 1, 1] = w * w - x * x + y * y - z * z
    R[..., 1, 2] = 2.0 * (y * z - w * x)
    R[..., 2, 0] = 2.0 * (x * z - w * y)
    R[..., 2, 1] = 2.0 * (y * z + w * x)
    R[..., 2, 2] = w * w - x * x - y * y + z * z
    return R


def quat_to_rotmat(q):
    """Rotation matrix of the (normalised) quaternion q = (w, x, y, z)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_to_rotmat_homog(q)


def rotmat_to_quat(R):
    """(w, x, y, z) with w >= 0 for a rotation matrix R (via scipy)."""
    xyzw = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    q = np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])
    return q if q[0] >= 0 else -q


def rotation_angle_between(R1, R2):
    """Geodesic angle (rad) between two rotation matrices.

    atan2(sin, cos) of the relative rotation: accurate to rounding for tiny angles too (arccos of
    the trace alone cannot resolve angles below ~2e-8, one ulp of the cosine)."""
    M = np.asarray(R1).T @ np.asarray(R2)
    c = (np.trace(M) - 1.0) / 2.0
    s = 0.5 * np.linalg.norm([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    return float(np.arctan2(s, c))


def _quadratic_forms():
    """S (9, 4, 4) with r_k(q) = q^T S_k q, obtained from R(q) by polarisation."""
    E = np.eye(4)
    S = np.zeros((9, 4, 4))
    for a in range(4):
        S[:, a, a] = quat_to_rotmat_homog(E[a]).reshape(9)
    for a, b in itertools.combinations(range(4), 2):
        rab = quat_to_rotmat_homog(E[a] + E[b]).reshape(9)
        off = 0.5 * (rab - S[:, a, a] - S[:, b, b])
        S[:, a, b] = off
        S[:, b, a] = off
    return S


_S = _quadratic_forms()


def uniform_quaternions(rng, m):
    """m unit quaternions uniform on S^3 (normalised Gaussians)."""
    q = rng.standard_normal((m, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def deterministic_quaternions(m=4096):
    """A fixed, well spread set of unit quaternions: unscrambled Halton points
    mapped by Shoemake's area-preserving map, plus the 24-cell vertices."""
    from scipy.stats import qmc

    u = qmc.Halton(d=3, scramble=False).random(m + 1)[1:]
    u1, u2, u3 = u[:, 0], u[:, 1], u[:, 2]
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    q = np.stack(
        [
            b * np.cos(2 * np.pi * u3),
            a * np.sin(2 * np.pi * u2),
            a * np.cos(2 * np.pi * u2),
            b * np.sin(2 * np.pi * u3),
        ],
        axis=1,
    )
    cell = [np.eye(4)[i] * s for i in range(4) for s in (1.0, -1.0)]
    cell += [0.5 * np.array(s) for s in itertools.product((1.0, -1.0), repeat=4)]
    return np.vstack([q, np.array(cell)])


_DETERMINISTIC_Q = deterministic_quaternions()


def stable_seed(*parts):
    """A process-independent 32-bit seed from a tuple of values (unlike hash())."""
    import zlib

    return zlib.crc32(repr(parts).encode())


# ---------------------------------------------------------------------------
# synthetic instances
# ---------------------------------------------------------------------------

FOCAL = 800.0
PRINCIPAL = (320.0, 240.0)


def default_K():
    return np.array([[FOCAL, 0.0, PRINCIPAL[0]], [0.0, FOCAL, PRINCIPAL[1]], [0.0, 0.0, 1.0]])


def bearings_from_pixels(points2d, K):
    """normalize(K^-1 [x, y, 1]) row by row."""
    points2d = np.asarray(points2d, dtype=float)
    h = np.hstack([points2d, np.ones((points2d.shape[0], 1))])
    b = np.linalg.solve(np.asarray(K, dtype=float), h.T).T
    return b / np.linalg.norm(b, axis=1, keepdims=True)


def make_instance(rng, kind="ordinary", n=10, noise_px=0.0):
    """A synthetic PnP instance.

    Points are drawn in the camera frame, ``kind``:
      * "ordinary": uniform in [-2,2] x [-2,2] x [4,8];
      * "quasi_singular": uniform in [1,2] x [1,2] x [4,8] (narrow, off-axis);
      * "planar": on the plane z = 6 + a x + b y (|a|, |b| <= 0.3), x, y in [-2,2].
    A uniform random rotation R_gt and a translation t_gt give the world points
    X = R_gt^T (Xc - t_gt). Pixels use f = 800, principal point (320, 240), plus
    Gaussian noise of std ``noise_px``; bearings come from the noisy pixels.
    """
    n = int(n)
    if kind == "ordinary":
        Xc = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(4, 8, n)])
    elif kind == "quasi_singular":
        Xc = np.column_stack([rng.uniform(1, 2, n), rng.uniform(1, 2, n), rng.uniform(4, 8, n)])
    elif kind == "planar":
        a, b = rng.uniform(-0.3, 0.3, 2)
        x, y = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        Xc = np.column_stack([x, y, 6.0 + a * x + b * y])
    else:
        raise ValueError(f"unknown kind {kind!r}")
    R_gt = Rotation.random(random_state=rng).as_matrix()
    t_gt = rng.uniform(-3.0, 3.0, 3)
    X = (Xc - t_gt) @ R_gt  # rows: R_gt^T (Xc_i - t_gt)
    K = default_K()
    pix_clean = np.column_stack(
        [FOCAL * Xc[:, 0] / Xc[:, 2] + PRINCIPAL[0], FOCAL * Xc[:, 1] / Xc[:, 2] + PRINCIPAL[1]]
    )
    pix = pix_clean + noise_px * rng.standard_normal((n, 2)) if noise_px > 0 else pix_clean
    return {
        "kind": kind,
        "n": n,
        "noise_px": float(noise_px),
        "points3d": X,
        "points2d": pix,
        "points2d_clean": pix_clean,
        "K": K,
        "bearings": bearings_from_pixels(pix, K),
        "points_cam": Xc,
        "R_gt": R_gt,
        "t_gt": t_gt,
    }


# ---------------------------------------------------------------------------
# the cost: Eq. (1), optimal translation, P and A
# ---------------------------------------------------------------------------


def _prep(points3d, bearings, weights):
    X = np.asarray(points3d, dtype=float).reshape(-1, 3)
    U = np.asarray(bearings, dtype=float).reshape(-1, 3)
    U = U / np.linalg.norm(U, axis=1, keepdims=True)
    w = np.ones(len(X)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    assert len(X) == len(U) == len(w)
    return X, U, w


def projectors(bearings):
    """Q_i = I - u_i u_i^T, shape (n, 3, 3)."""
    U = np.asarray(bearings, dtype=float)
    U = U / np.linalg.norm(U, axis=1, keepdims=True)
    return np.eye(3)[None] - U[:, :, None] * U[:, None, :]


def eq1_cost(R, t, points3d, bearings, weights=None):
    """Eq. (1) evaluated directly: sum_i w_i ||(I - u_i u_i^T)(R p_i + t)||^2."""
    X, U, w = _prep(points3d, bearings, weights)
    Xc = X @ np.asarray(R, dtype=float).T + np.asarray(t, dtype=float).reshape(1, 3)
    # (I - u u^T) x = x - u (u.x)
    res = Xc - U * np.sum(U * Xc, axis=1, keepdims=True)
    return float(np.sum(w * np.sum(res * res, axis=1)))


def optimal_t(R, points3d, bearings, weights=None):
    """argmin_t of Eq. (1) for fixed R: (sum w Q_i) t = -sum w Q_i R p_i."""
    X, U, w = _prep(points3d, bearings, weights)
    Q = projectors(U)
    M = np.einsum("i,iab->ab", w, Q)
    Xr = X @ np.asarray(R, dtype=float).T
    rhs = -np.einsum("i,iab,ib->a", w, Q, Xr)
    return np.linalg.solve(M, rhs)


def _C_matrix(p):
    """C(p) = I_3 kron p^T (3 x 9), so that C(p) @ vec(R) = R @ p (row-major vec)."""
    C = np.zeros((3, 9))
    for a in range(3):
        C[a, 3 * a : 3 * a + 3] = p
    return C


def cost_matrix(points3d, bearings, weights=None):
    """(P, A): cost(R) = r^T P r with t(R) = -A r for the ORIGINAL world points.

    Built by a plain loop over the points. The world points are centred first
    (P is exactly invariant under a world translation c; A picks up C(c)).
    """
    X, U, w = _prep(points3d, bearings, weights)
    c = X.mean(axis=0)
    Xc = X - c
    Q = projectors(U)
    M = np.zeros((3, 3))
    N = np.zeros((3, 9))
    for i in range(len(Xc)):
        Ci = _C_matrix(Xc[i])
        M += w[i] * Q[i]
        N += w[i] * Q[i] @ Ci
    A_c = np.linalg.solve(M, N)
    P = np.zeros((9, 9))
    for i in range(len(Xc)):
        D = _C_matrix(Xc[i]) - A_c
        P += w[i] * D.T @ Q[i] @ D
    P = 0.5 * (P + P.T)
    # t = t_c - R c  with t_c = -A_c r  =>  A = A_c + C(c)
    A = A_c + _C_matrix(c)
    return P, A


def cost_scale(P):
    """A natural scale for absolute tolerances: trace(P)."""
    return float(np.trace(P))


def p4_values(P, quats):
    """r(q)^T P r(q) for an array of quaternions (m, 4)."""
    r = quat_to_rotmat_homog(quats).reshape(-1, 9)
    return np.einsum("mi,ij,mj->m", r, P, r)


def n_positive_depth(R, t, points3d, bearings=None):
    """Points in front of the camera: u_i . (R X_i + t) > 0 along each bearing (sospnp's
    definition, valid for any central camera); without bearings, z_cam > 0."""
    Xc = np.asarray(points3d, dtype=float) @ np.asarray(R).T + np.asarray(t).reshape(1, 3)
    if bearings is None:
        return int(np.sum(Xc[:, 2] > 0))
    return int(np.sum(np.sum(Xc * np.asarray(bearings, dtype=float), axis=1) > 0))


# ---------------------------------------------------------------------------
# the global minimum by many-start Riemannian Newton on S^3
# ---------------------------------------------------------------------------


def _f_grad_hess(P, q):
    """Value, Euclidean gradient and Hessian of f(q) = r(q)^T P r(q) in R^4."""
    r = np.einsum("kab,a,b->k", _S, q, q)
    J = 2.0 * np.einsum("kab,b->ka", _S, q)  # dr/dq, 9 x 4
    Pr = P @ r
    f = float(r @ Pr)
    g = 2.0 * J.T @ Pr
    H = 2.0 * J.T @ P @ J + 4.0 * np.einsum("k,kab->ab", Pr, _S)
    return f, g, H


def _tangent_basis(q):
    # the last three left singular vectors of q span its orthogonal complement
    Uq, _, _ = np.linalg.svd(q.reshape(4, 1))
    return Uq[:, 1:]


def riemannian_newton(P, q0, max_iter=100):
    """Minimise f on S^3 from q0 by a safeguarded Riemannian Newton method.

    Returns (q, f, grad_norm, min_hess_eig) at the final point.
    """
    q = np.asarray(q0, dtype=float)
    q = q / np.linalg.norm(q)
    scale = max(np.trace(P), 1e-300)
    f, g, H = _f_grad_hess(P, q)
    stall = 0
    for _ in range(max_iter):
        T = _tangent_basis(q)
        gt = T.T @ g
        Ht = T.T @ H @ T - (q @ g) * np.eye(3)
        evals, evecs = np.linalg.eigh(Ht)
        # saddle-free Newton: use |eigenvalues|, floored
        floor = 1e-12 * scale
        mod = np.maximum(np.abs(evals), floor)
        xi = -evecs @ ((evecs.T @ gt) / mod)
        # keep the step within a sensible trust radius on the sphere
        nx = np.linalg.norm(xi)
        if nx > 0.5:
            xi *= 0.5 / nx
        slope = float(gt @ xi)
        gnorm = np.linalg.norm(gt)
        step = 1.0
        accepted = False
        while step > 1e-12:
            qn = q + step * (T @ xi)
            qn /= np.linalg.norm(qn)
            fn, gn, Hn = _f_grad_hess(P, qn)
            if fn <= f + 1e-4 * step * slope:
                accepted = True
                break
            if step == 1.0:
                # near the minimum the value is at rounding level and cannot show
                # progress: accept the full Newton step if it shrinks the gradient
                gn_norm = np.linalg.norm(gn - (qn @ gn) * qn)
                if gn_norm < 0.5 * gnorm and fn <= f + 1e-12 * scale:
                    accepted = True
                    break
            step *= 0.5
        if not accepted:
            break
        moved = np.linalg.norm(qn - q)
        q, f, g, H = qn, fn, gn, Hn
        if moved < 1e-15:
            stall += 1
            if stall >= 2:
                break
        else:
            stall = 0
    T = _tangent_basis(q)
    gt = T.T @ g
    Ht = T.T @ H @ T - (q @ g) * np.eye(3)
    return q, f, float(np.linalg.norm(gt)), float(np.linalg.eigvalsh(Ht)[0])


def global_min_oracle(points3d, bearings, weights=None, seed=0, n_samples=40000, n_starts=30):
    """Many-start search for min_{|q|=1} r(q)^T P r(q).

    Evaluates the quartic on ``n_samples`` seeded uniform quaternions plus a fixed
    deterministic set, takes the ``n_starts`` best mutually distinct (mod q -> -q)
    samples as starts and polishes each by Riemannian Newton to machine precision.

    Returns a dict: cost (Eq. 1 evaluated directly at the best pose: >= 0 and
    accurate to rounding even when the minimum is ~0), cost_p4 (r^T P r at the
    best q, which carries an absolute rounding error ~1e-16 * trace P), q, R, t,
    P, A, scale (= trace P) and ``minima``: the distinct local minima found,
    sorted by p4 value, each a dict with q, R, t, cost (Eq. 1), cost_p4,
    n_positive_depth. Among minima of equal cost (e.g. the two mirror twins of a
    planar scene) the best one is the one with the most positive depths.
    """
    X, U, w = _prep(points3d, bearings, weights)
    P, A = cost_matrix(X, U, w)
    scale = cost_scale(P)
    rng = np.random.default_rng(seed)
    Qs = np.vstack([uniform_quaternions(rng, n_samples), _DETERMINISTIC_Q])
    vals = p4_values(P, Qs)
    order = np.argsort(vals)
    starts = []
    sep = np.cos(0.15)  # starts at least 0.15 rad apart on S^3 (mod sign)
    for idx in order:
        qi = Qs[idx]
        if all(abs(qi @ s) < sep for s in starts):
            starts.append(qi)
            if len(starts) >= n_starts:
                break
    minima = []
    for s in starts:
        q, f, _, hmin = riemannian_newton(P, s)
        if hmin < -1e-7 * scale:  # a saddle, not a minimum
            continue
        if q[0] < 0 or (q[0] == 0 and q[np.argmax(np.abs(q))] < 0):
            q = -q
        dup = False
        for m in minima:
            if abs(m["q"] @ q) > 1.0 - 1e-8:
                dup = True
                if f < m["cost"]:
                    m["q"], m["cost"] = q, f
                break
        if not dup:
            minima.append({"q": q, "cost": f})
    for m in minima:
        R = quat_to_rotmat(m["q"])
        m["R"] = R
        m["t"] = -A @ R.reshape(9)
        m["n_positive_depth"] = n_positive_depth(R, m["t"], X, U)
    minima.sort(key=lambda m: m["cost"])
    best_cost = minima[0]["cost"]
    tie = 1e-9 * abs(best_cost) + 1e-13 * scale
    ties = [m for m in minima if m["cost"] <= best_cost + tie]
    best = max(ties, key=lambda m: (m["n_positive_depth"], -m["cost"]))
    for m in minima:
        m["cost_p4"] = m["cost"]
        m["cost"] = eq1_cost(m["R"], m["t"], X, U, w)
    return {
        "cost": best["cost"],
        "cost_p4": best["cost_p4"],
        "min_cost_p4": best_cost,
        "q": best["q"],
        "R": best["R"],
        "t": best["t"],
        "P": P,
        "A": A,
        "scale": scale,
        "minima": minima,
        "n_starts": len(starts),
    }


# ---------------------------------------------------------------------------
# quartic coefficients by dict-based polynomial arithmetic, and the SOS bound
# ---------------------------------------------------------------------------
#
# A polynomial in (w, x, y, z) is a dict {(a, b, c, d): coefficient} for the
# monomial w^a x^b y^c z^d.


def _padd(p, r, s=1.0):
    out = dict(p)
    for k, v in r.items():
        out[k] = out.get(k, 0.0) + s * v
    return out


def _pmul(p, r):
    out = {}
    for k1, v1 in p.items():
        for k2, v2 in r.items():
            k = tuple(a + b for a, b in zip(k1, k2))
            out[k] = out.get(k, 0.0) + v1 * v2
    return out


def _pscale(p, s):
    return {k: s * v for k, v in p.items()}


def _var(i):
    e = [0, 0, 0, 0]
    e[i] = 1
    return {tuple(e): 1.0}


def rotation_polys():
    """The nine entries of R(q) (row-major) as quadratic polynomials in (w,x,y,z)."""
    w, x, y, z = (_var(i) for i in range(4))

    def sq(a):
        return _pmul(a, a)

    def pr(a, b):
        return _pscale(_pmul(a, b), 2.0)

    R11 = _padd(_padd(_padd(sq(w), sq(x)), sq(y), -1.0), sq(z), -1.0)
    R22 = _padd(_padd(_padd(sq(w), sq(x), -1.0), sq(y)), sq(z), -1.0)
    R33 = _padd(_padd(_padd(sq(w), sq(x), -1.0), sq(y), -1.0), sq(z))
    R12 = _padd(pr(x, y), pr(w, z), -1.0)
    R13 = _padd(pr(x, z), pr(w, y))
    R21 = _padd(pr(x, y), pr(w, z))
    R23 = _padd(pr(y, z), pr(w, x), -1.0)
    R31 = _padd(pr(x, z), pr(w, y), -1.0)
    R32 = _padd(pr(y, z), pr(w, x))
    return [R11, R12, R13, R21, R22, R23, R31, R32, R33]


QUARTIC_MONOMIALS = sorted(
    (e for e in itertools.product(range(5), repeat=4) if sum(e) == 4), reverse=True
)  # 35 exponent tuples
QUADRATIC_MONOMIALS = sorted(
    (e for e in itertools.product(range(3), repeat=4) if sum(e) == 2), reverse=True
)  # 10 exponent tuples


def quartic_coefficients(P):
    """The 35 coefficients of p4(q) = r(q)^T P r(q), in QUARTIC_MONOMIALS order."""
    rp = rotation_polys()
    p = {}
    for k in range(9):
        for j in range(9):
            if P[k, j] != 0.0:
                p = _padd(p, _pmul(rp[k], rp[j]), P[k, j])
    return np.array([p.get(m, 0.0) for m in QUARTIC_MONOMIALS])


def norm4_coefficients():
    """Coefficients of |q|^4 = (w^2+x^2+y^2+z^2)^2."""
    s = {}
    for i in range(4):
        s = _padd(s, _pmul(_var(i), _var(i)))
    h = _pmul(s, s)
    return np.array([h.get(m, 0.0) for m in QUARTIC_MONOMIALS])


def eval_quartic(coeffs, q):
    q = np.asarray(q, dtype=float)
    return float(sum(c * np.prod(q ** np.array(m)) for c, m in zip(coeffs, QUARTIC_MONOMIALS)))


def gram_map():
    """M (35 x 100) with coeff(v^T B v) = M @ B.reshape(100), v = quadratic monomials."""
    index = {m: i for i, m in enumerate(QUARTIC_MONOMIALS)}
    M = np.zeros((35, 100))
    for i, mi in enumerate(QUADRATIC_MONOMIALS):
        for j, mj in enumerate(QUADRATIC_MONOMIALS):
            M[index[tuple(a + b for a, b in zip(mi, mj))], 10 * i + j] += 1.0
    return M


def sdp_bound_cvxpy(
    points3d, bearings, weights=None, solver="CLARABEL", return_details=False, **solver_opts
):
    """The 10x10 SOS lower bound on min_{S^3} p4:

        max gamma  s.t.  p4 - gamma |q|^4 = v^T B v,  B PSD  (35 equations).

    P is scaled to unit trace for conditioning; gamma is returned in original units.
    """
    import cvxpy as cp

    P, _ = cost_matrix(points3d, bearings, weights)
    scale = cost_scale(P)
    c = quartic_coefficients(P / scale)
    h = norm4_coefficients()
    M = gram_map()
    B = cp.Variable((10, 10), symmetric=True)
    gamma = cp.Variable()
    cons = [B >> 0, M @ cp.vec(B, order="C") == c - gamma * h]
    prob = cp.Problem(cp.Maximize(gamma), cons)
    prob.solve(solver=solver, **solver_opts)
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"cvxpy/{solver} failed: {prob.status}")
    g = float(gamma.value) * scale
    if return_details:
        return g, {"status": prob.status, "B": B.value * scale, "scale": scale}
    return g


def check_against_minimum(res, e_min, where, e_front=None):
    """The certificate's claims against an oracle's minimum of the same cost: the lower bound is
    not above it (the in-front bound: not above the minimum over poses in front, e_front, when
    given; else that bound is not checked), and a certified cost is at it (or, in front, not
    above e_front). Returns whether res is certified."""
    in_front = res.certificate == "in_front"
    ref = e_front if in_front and e_front is not None else e_min
    tol = 1e-9 * res.cost_scale + 1e-6 * ref
    if not in_front or e_front is not None:
        assert res.lower_bound <= ref + tol, f"{where}: bound above the oracle's {ref}"
    if res.certified:
        assert res.cost <= ref + tol, f"{where}: certified cost above the oracle's {ref}"
        assert abs(res.cost - e_min) <= tol or in_front, where
    return bool(res.certified)
