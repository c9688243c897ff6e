"""Algorithm 1 of Keren, Osadchy, Shahar (Sensors 2023) solved by SDPA (sdpa-python / ``sdpap``).

This is the *reference* formulation used by the benchmarks, written independently of the
``sospnp`` C++ code so it can cross-check it.  Everything here is plain numpy/scipy.

Conventions (docs/quartic.md and docs/gram.md):

* pose ``X_cam = R X_world + t``; ``r = vec(R)`` row-major, so ``C_i r = R p_i`` with
  ``C_i = I_3 (kron) p_i^T``;
* ``Q_i = I - u_i u_i^T`` with unit bearings ``u_i``;
  ``A = (sum Q_i)^-1 sum Q_i C_i``, ``P = sum (C_i - A)^T Q_i (C_i - A)`` (9x9, PSD);
* ``q = (w, x, y, z)``, scalar first, and ``R(q)`` is the usual Hamilton rotation matrix
  (for unit q; for general q its entries are the homogeneous quadratics, ``R R^T = |q|^4 I``);
* ``p4(q) = r(q)^T P r(q)``, a homogeneous quartic in q with 35 coefficients, ordered as
  ``MONOMIALS`` below;
* ``v(q)`` = the 10 quadratic monomials of q, ordered as ``QUAD_MONOMIALS`` below.

Algorithm 1 (Gram form):  max gamma  s.t.  coeff(v^T B v) = coeff(p4) - gamma * coeff(|q|^4),
B (10x10) PSD.

In SeDuMi / sdpap "CLP" form (min c^T x, A x - b in J, x in K) the unknown is
x = [gamma, vec(B)] with K = (f=1, s=(10,)), J = (f=35,) - 35 linear equalities, one per quartic
monomial, objective c = -e_gamma.  sdpap converts this to SDPA's LMI form internally; the free
variable gamma is split (frvMethod='split'; 'elimination' crashes on Python 3, docs/benchmarks.md).
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

# Rotations and bearings come from the benchmarks' shared module (it imports nothing from bench/).
from common import bearings_k_inverse as bearings_from_pixels  # noqa: E402,F401
from common import rotation_hamilton, rotation_to_quat  # noqa: E402,F401

# --------------------------------------------------------------------------------------------
# Monomial bookkeeping (one place defines the order)
# --------------------------------------------------------------------------------------------

#: exponent tuples (e_w, e_x, e_y, e_z) of the 35 quartic monomials, lexicographically descending
MONOMIALS: list[tuple[int, int, int, int]] = sorted(
    (e for e in itertools.product(range(5), repeat=4) if sum(e) == 4), reverse=True
)
MONO_INDEX = {e: k for k, e in enumerate(MONOMIALS)}

#: the 10 quadratic monomials of v(q): w^2, wx, wy, wz, x^2, xy, xz, y^2, yz, z^2
QUAD_PAIRS: list[tuple[int, int]] = [(a, b) for a in range(4) for b in range(a, 4)]
QUAD_MONOMIALS: list[tuple[int, ...]] = [
    tuple(int(a == k) + int(b == k) for k in range(4)) for a, b in QUAD_PAIRS
]


def _index_of_product(*idx: int) -> int:
    """Index in MONOMIALS of the product q_idx[0] * q_idx[1] * ... (4 indices)."""
    e = [0, 0, 0, 0]
    for i in idx:
        e[i] += 1
    return MONO_INDEX[tuple(e)]


# aggregation matrix: coefficient vector = AGG4 @ T.ravel() for a 4-tensor T[a,b,c,d] such that
# the quartic is sum_{abcd} T[a,b,c,d] q_a q_b q_c q_d
_AGG4 = np.zeros((35, 256))
for _flat, (_a, _b, _c, _d) in enumerate(itertools.product(range(4), repeat=4)):
    _AGG4[_index_of_product(_a, _b, _c, _d), _flat] = 1.0

# Gram map: coeff(v^T B v)_alpha = sum over ordered pairs (i, j) with v_i v_j = q^alpha of B_ij
GRAM_ROW = np.empty(100, dtype=np.int64)  # row (monomial) of each column-major entry of B
for _j in range(10):
    for _i in range(10):
        _e = tuple(np.add(QUAD_MONOMIALS[_i], QUAD_MONOMIALS[_j]))
        GRAM_ROW[_j * 10 + _i] = MONO_INDEX[_e]

#: coefficients of |q|^4 = (w^2 + x^2 + y^2 + z^2)^2
NORM4_COEFFS = np.zeros(35)
for _a in range(4):
    for _b in range(4):
        NORM4_COEFFS[_index_of_product(_a, _a, _b, _b)] += 1.0


# --------------------------------------------------------------------------------------------
# Rotation as quadratic forms in q
# --------------------------------------------------------------------------------------------


def _rotation_quadratic_forms() -> np.ndarray:
    """M[k] (4x4 symmetric) with vec(R(q))_k = q^T M[k] q, row-major vec; found by polarisation."""
    eye = np.eye(4)
    M = np.zeros((9, 4, 4))
    for a in range(4):
        M[:, a, a] = rotation_hamilton(eye[a]).ravel()
    for a in range(4):
        for b in range(a + 1, 4):
            # R(e_a + e_b) = M_aa + M_bb + 2 M_ab
            mixed = rotation_hamilton(eye[a] + eye[b]).ravel() - M[:, a, a] - M[:, b, b]
            M[:, a, b] = M[:, b, a] = 0.5 * mixed
    return M


ROT_QFORMS = _rotation_quadratic_forms()


def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return rotation_hamilton(q / np.linalg.norm(q))


# --------------------------------------------------------------------------------------------
# Cost matrix and quartic
# --------------------------------------------------------------------------------------------


def cost_matrices(points3d: np.ndarray, bearings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P, A) of docs/quartic.md (world points centred first; P and the cost are invariant to
    it, A refers to the centred points)."""
    p = np.asarray(points3d, float)
    p = p - p.mean(axis=0)
    u = np.asarray(bearings, float)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    n = len(p)
    Q = np.eye(3)[None] - u[:, :, None] * u[:, None, :]  # n x 3 x 3
    C = np.zeros((n, 3, 9))
    for k in range(3):
        C[:, k, 3 * k : 3 * k + 3] = p
    QC = Q @ C  # n x 3 x 9
    A = np.linalg.solve(Q.sum(axis=0), QC.sum(axis=0))  # 3 x 9
    D = C - A[None]
    P = np.einsum("nki,nkl,nlj->ij", D, Q, D)
    return 0.5 * (P + P.T), A


def quartic_coeffs(P: np.ndarray) -> np.ndarray:
    """35 coefficients (order MONOMIALS) of p4(q) = r(q)^T P r(q)."""
    # T[a,b,c,d] = sum_kl P_kl M_k[a,b] M_l[c,d]
    T = np.einsum("kl,kab,lcd->abcd", P, ROT_QFORMS, ROT_QFORMS)
    return _AGG4 @ T.ravel()


def eval_quartic(coeffs: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Evaluate the quartic at q (shape (4,) or (m, 4))."""
    q = np.atleast_2d(q)
    E = np.array(MONOMIALS)  # 35 x 4
    vals = np.prod(q[:, None, :] ** E[None, :, :], axis=2) @ coeffs
    return vals if len(vals) > 1 else vals[0]


def p4_value(P: np.ndarray, q: np.ndarray) -> float:
    r = rotation_hamilton(np.asarray(q, float)).ravel()
    return float(r @ P @ r)


# --------------------------------------------------------------------------------------------
# The SDP in sdpap's CLP (SeDuMi-like) format
# --------------------------------------------------------------------------------------------

# constant structure of the equality constraints: column 0 is gamma (coefficient h_alpha),
# columns 1..100 are vec(B) column-major (coefficient 1 at the monomial of v_i v_j)
_A_ROWS = np.concatenate([np.nonzero(NORM4_COEFFS)[0], GRAM_ROW])
_A_COLS = np.concatenate([np.zeros(np.count_nonzero(NORM4_COEFFS), np.int64), 1 + np.arange(100)])
_A_VALS = np.concatenate([NORM4_COEFFS[NORM4_COEFFS != 0], np.ones(100)])


def build_alg1_sdp(coeffs: np.ndarray):
    """(A, b, c, K, J) for sdpap.solve: max gamma s.t. coeff(v^T B v) + gamma*h = coeffs, B PSD."""
    import sdpap

    A = sparse.csc_matrix((_A_VALS, (_A_ROWS, _A_COLS)), shape=(35, 101))
    b = np.asarray(coeffs, float).reshape(35, 1)
    c = np.zeros((101, 1))
    c[0, 0] = -1.0  # minimise -gamma
    K = sdpap.SymCone(f=1, s=(10,))
    J = sdpap.SymCone(f=35)
    return A, b, c, K, J


def default_sdpa_option() -> dict:
    # defaults otherwise (lambdaStar=1 breaks Alg. 1, docs/benchmarks.md)
    return {"print": "no", "frvMethod": "split"}


@dataclass
class SdpaResult:
    gamma: float  # in the units of the coefficients passed in (NOT normalised)
    gamma_normalised: float  # gamma / scale
    scale: float  # trace(P) (or whatever scale the coefficients were divided by)
    seconds: float  # setup (from coefficients) + sdpap.solve, perf_counter_ns
    phase: str
    B: np.ndarray = field(repr=False, default=None)
    info: dict = field(repr=False, default=None)


def solve_alg1_sdpa(
    coeffs: np.ndarray, scale: float = 1.0, option: dict | None = None
) -> SdpaResult:
    """Solve Algorithm 1 with SDPA for the quartic with the given coefficients divided by ``scale``
    (pass scale = trace(P) to normalise P to unit trace).

    The returned ``seconds`` covers building the sdpap input from the (already computed) 35
    coefficients plus ``sdpap.solve``; computing P and the coefficients is not timed."""
    import sdpap

    opt = default_sdpa_option() if option is None else dict(option)
    t0 = time.perf_counter_ns()
    A, b, c, K, J = build_alg1_sdp(np.asarray(coeffs, float) / scale)
    x, y, sdpapinfo, timeinfo, sdpainfo = sdpap.solve(A, b, c, K, J, opt)
    t1 = time.perf_counter_ns()
    x = np.asarray(x.todense() if sparse.issparse(x) else x).ravel()
    gamma_n = float(x[0])
    B = x[1:].reshape(10, 10, order="F")
    return SdpaResult(
        gamma=gamma_n * scale,
        gamma_normalised=gamma_n,
        scale=scale,
        seconds=(t1 - t0) * 1e-9,
        phase=str(sdpapinfo.get("phasevalue")),
        B=0.5 * (B + B.T),
        info={"sdpap": sdpapinfo, "sdpa": sdpainfo, "time": timeinfo},
    )


def alg1_from_points(points3d, bearings, option=None) -> SdpaResult:
    """Convenience: P from the data, normalised to unit trace, then SDPA."""
    P, _ = cost_matrices(points3d, bearings)
    tr = float(np.trace(P))
    return solve_alg1_sdpa(quartic_coeffs(P), scale=tr, option=option)


def rigorous_lower_bound(coeffs: np.ndarray, gamma: float, B: np.ndarray) -> float:
    """docs/certificates.md: LB = gamma + min(0, lambda_min(B)) - ||e||_1 <= min_{S^3} p4."""
    gram = np.bincount(GRAM_ROW, weights=np.asarray(B).ravel(order="F"), minlength=35)
    e = np.asarray(coeffs) - gamma * NORM4_COEFFS - gram
    return float(gamma + min(0.0, np.linalg.eigvalsh(B)[0]) - np.abs(e).sum())


# --------------------------------------------------------------------------------------------
# Independent checks (used by the self-test below and by bench_core.py)
# --------------------------------------------------------------------------------------------


def sampled_min(
    coeffs: np.ndarray, rng: np.random.Generator, m: int = 20000
) -> tuple[float, np.ndarray]:
    """min of the quartic over m random unit quaternions, then polished by a local method."""
    from scipy.optimize import minimize

    q = rng.standard_normal((m, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    vals = eval_quartic(coeffs, q)
    best = q[np.argmin(vals)]
    sampled = float(vals.min())

    def f(z):
        return eval_quartic(coeffs, z) / np.dot(z, z) ** 2

    res = minimize(f, best, method="BFGS", options={"gtol": 1e-14})
    qq = res.x / np.linalg.norm(res.x)
    return min(sampled, float(eval_quartic(coeffs, qq))), qq


def _self_test() -> None:
    from common import bench_core_instance as make_instance

    rng = np.random.default_rng(1)
    # 1. the coefficients reproduce r^T P r
    P = rng.standard_normal((9, 9))
    P = P @ P.T
    cf = quartic_coeffs(P)
    for _ in range(5):
        q = rng.standard_normal(4)
        assert abs(eval_quartic(cf, q) - p4_value(P, q)) < 1e-9 * abs(p4_value(P, q))
    # 2. |q|^4 coefficients, Gram map of H = diag(1,2,2,2,1,2,2,1,2,1) in our order is |q|^4
    H = np.diag([1.0 if a == b else 2.0 for a, b in QUAD_PAIRS])
    assert np.allclose(
        np.bincount(GRAM_ROW, weights=H.ravel(order="F"), minlength=35), NORM4_COEFFS
    )
    # 3. SDPA on instances
    for noise in (0.0, 1.0):
        for n in (10, 100):
            inst = make_instance(n, rng, noise_px=noise)
            Pn, _ = cost_matrices(inst.points3d, inst.bearings)
            tr = np.trace(Pn)
            cfn = quartic_coeffs(Pn)
            res = solve_alg1_sdpa(cfn, scale=tr)
            smin, qmin = sampled_min(cfn, rng)
            lb = rigorous_lower_bound(cfn / tr, res.gamma_normalised, res.B) * tr
            q_gt = rotation_to_quat(inst.R)
            gt_val = p4_value(Pn, q_gt)
            print(
                f"noise={noise} n={n:4d}: gamma/tr={res.gamma_normalised:+.3e} "
                f"min_sampled/tr={smin / tr:.3e} p4(gt)/tr={gt_val / tr:.3e} "
                f"LB/tr={lb / tr:+.3e} ({res.phase}, {res.seconds * 1e3:.2f} ms)"
            )
            assert res.gamma <= smin + 1e-6 * tr, "gamma above sampled minimum"
            assert lb <= smin + 1e-12 * tr
            assert abs(res.gamma - smin) < 1e-5 * tr, "relaxation not tight?"
            if noise == 0.0:
                assert abs(res.gamma_normalised) < 1e-6 and gt_val / tr < 1e-20
    print("sdpa_formulation self-test OK")


if __name__ == "__main__":
    _self_test()


# --------------------------------------------------------------------------------------------
# The NPnP baseline (Jubran et al., IROS 2022): the 15x15 degree-4 Lasserre relaxation
# --------------------------------------------------------------------------------------------
#
#   max gamma  s.t.  p4(q) - gamma = z^T B z + lambda(q) (|q|^2 - 1),  B (15x15) PSD,
#
# z = (1, w, x, y, z, v(q)) (all monomials of degree <= 2), lambda a free degree-2 polynomial
# (15 coefficients, one per entry of z): 70 coefficient equalities (monomials of degree <= 4).
# CLP form: x = [gamma, lambda (15), vec(B) (225)], K = (f=16, s=(15,)), J = (f=70).

#: exponents of z: 1, q_a, then the 10 quadratics of v(q)
Z_MONOMIALS: list[tuple[int, ...]] = (
    [(0, 0, 0, 0)] + [tuple(int(a == k) for k in range(4)) for a in range(4)] + QUAD_MONOMIALS
)
#: the 70 monomials of degree <= 4 (degree 0 first; degree 4 in the order of MONOMIALS)
MONOMIALS_LE4: list[tuple[int, ...]] = [
    e
    for d in range(5)
    for e in sorted((e for e in itertools.product(range(5), repeat=4) if sum(e) == d), reverse=True)
]
_MONO4_INDEX = {e: k for k, e in enumerate(MONOMIALS_LE4)}


def _build_npnp_structure():
    rows, cols, vals = [0], [0], [1.0]  # gamma * 1
    for m, em in enumerate(Z_MONOMIALS):  # lambda_m * m (|q|^2 - 1)
        for c in range(4):
            e = list(em)
            e[c] += 2
            rows.append(_MONO4_INDEX[tuple(e)])
            cols.append(1 + m)
            vals.append(1.0)
        rows.append(_MONO4_INDEX[em])
        cols.append(1 + m)
        vals.append(-1.0)
    for j in range(15):  # vec(B) column-major
        for i in range(15):
            e = tuple(np.add(Z_MONOMIALS[i], Z_MONOMIALS[j]))
            rows.append(_MONO4_INDEX[e])
            cols.append(16 + 15 * j + i)
            vals.append(1.0)
    return np.array(rows), np.array(cols), np.array(vals)


_NP_ROWS, _NP_COLS, _NP_VALS = _build_npnp_structure()
_QUARTIC_TO_LE4 = np.array([_MONO4_INDEX[e] for e in MONOMIALS])


def build_npnp_sdp(coeffs: np.ndarray):
    """(A, b, c, K, J) for sdpap.solve: the 15x15 Lasserre relaxation of min p4 on |q| = 1."""
    import sdpap

    A = sparse.csc_matrix((_NP_VALS, (_NP_ROWS, _NP_COLS)), shape=(70, 241))
    b = np.zeros((70, 1))
    b[_QUARTIC_TO_LE4, 0] = np.asarray(coeffs, float)
    c = np.zeros((241, 1))
    c[0, 0] = -1.0
    K = sdpap.SymCone(f=16, s=(15,))
    J = sdpap.SymCone(f=70)
    return A, b, c, K, J


def solve_npnp_sdpa(
    coeffs: np.ndarray, scale: float = 1.0, option: dict | None = None
) -> SdpaResult:
    """The NPnP 15x15 relaxation with SDPA; timing as in solve_alg1_sdpa. ``B`` is the 15x15
    Gram matrix; ``info['lambda']`` the multiplier's 15 coefficients (order Z_MONOMIALS)."""
    import sdpap

    opt = default_sdpa_option() if option is None else dict(option)
    t0 = time.perf_counter_ns()
    A, b, c, K, J = build_npnp_sdp(np.asarray(coeffs, float) / scale)
    x, y, sdpapinfo, timeinfo, sdpainfo = sdpap.solve(A, b, c, K, J, opt)
    t1 = time.perf_counter_ns()
    x = np.asarray(x.todense() if sparse.issparse(x) else x).ravel()
    gamma_n = float(x[0])
    B = x[16:].reshape(15, 15, order="F")
    return SdpaResult(
        gamma=gamma_n * scale,
        gamma_normalised=gamma_n,
        scale=scale,
        seconds=(t1 - t0) * 1e-9,
        phase=str(sdpapinfo.get("phasevalue")),
        B=0.5 * (B + B.T),
        info={"sdpap": sdpapinfo, "sdpa": sdpainfo, "time": timeinfo, "lambda": x[1:16]},
    )
