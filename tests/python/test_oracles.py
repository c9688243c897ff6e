"""Self-tests of the independent oracles (no sospnp needed)."""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from scipy.spatial.transform import Rotation

KINDS = ["ordinary", "planar", "quasi_singular"]


# --------------------------------------------------------------------------- conventions


def test_quaternion_convention_matches_scipy():
    rng = np.random.default_rng(1)
    for q in O.uniform_quaternions(rng, 50):
        R = O.quat_to_rotmat(q)
        R_sp = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()  # scipy: (x,y,z,w)
        assert np.abs(R - R_sp).max() < 1e-14
        q2 = O.rotmat_to_quat(R)
        assert min(np.abs(q2 - q).max(), np.abs(q2 + q).max()) < 1e-12
    # homogeneous form: R(s q) = s^2 R(q)
    q = rng.standard_normal(4)
    assert np.allclose(O.quat_to_rotmat_homog(2.0 * q), 4.0 * O.quat_to_rotmat_homog(q))
    # a rotation by +90 degrees about z maps x to y
    q = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    assert np.allclose(O.quat_to_rotmat(q) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def test_quadratic_forms_reproduce_rotation():
    rng = np.random.default_rng(2)
    q = rng.standard_normal(4)
    r = np.einsum("kab,a,b->k", O._S, q, q)
    assert np.allclose(r, O.quat_to_rotmat_homog(q).reshape(9))


@pytest.mark.parametrize("kind", KINDS)
def test_make_instance(kind):
    rng = np.random.default_rng(3)
    inst = O.make_instance(rng, kind, 50, 0.0)
    X, R, t = inst["points3d"], inst["R_gt"], inst["t_gt"]
    Xc = X @ R.T + t
    assert np.allclose(Xc, inst["points_cam"])
    assert np.abs(R @ R.T - np.eye(3)).max() < 1e-14 and np.linalg.det(R) > 0
    assert np.all(Xc[:, 2] > 0)
    assert np.allclose(np.linalg.norm(inst["bearings"], axis=1), 1.0)
    assert np.allclose(np.cross(inst["bearings"], Xc), 0.0, atol=1e-12)
    proj = Xc[:, :2] / Xc[:, 2:] * 800.0 + [320.0, 240.0]
    assert np.allclose(proj, inst["points2d"])
    if kind == "planar":
        centred = Xc - Xc.mean(0)
        assert np.linalg.svd(centred, compute_uv=False)[2] < 1e-12
    if kind == "quasi_singular":
        assert np.all((inst["points_cam"][:, :2] >= 1) & (inst["points_cam"][:, :2] <= 2))
    noisy = O.make_instance(np.random.default_rng(3), kind, 50, 2.0)
    d = noisy["points2d"] - noisy["points2d_clean"]
    assert 1.0 < d.std() < 3.0


# --------------------------------------------------------------------------- the cost


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [3, 4, 10, 100])
def test_cost_matrix_identities(kind, n):
    rng = np.random.default_rng(10 + n)
    inst = O.make_instance(rng, kind, n, 1.0)
    X, U = inst["points3d"], inst["bearings"]
    w = rng.uniform(0.1, 2.0, n)
    for weights in (None, w):
        P, A = O.cost_matrix(X, U, weights)
        assert np.allclose(P, P.T)
        assert np.linalg.eigvalsh(P)[0] > -1e-12 * np.trace(P)
        for _ in range(5):
            R = Rotation.random(random_state=rng).as_matrix()
            r = R.reshape(9)
            t = O.optimal_t(R, X, U, weights)
            assert np.allclose(t, -A @ r, rtol=1e-10, atol=1e-10 * (1 + np.abs(t).max()))
            c = O.eq1_cost(R, t, X, U, weights)
            assert abs(c - r @ P @ r) <= 1e-10 * c + 1e-13 * np.trace(P)
            # any other translation is worse
            t2 = t + rng.standard_normal(3) * 0.1
            assert O.eq1_cost(R, t2, X, U, weights) >= c


def test_cost_matrix_invariances():
    rng = np.random.default_rng(5)
    inst = O.make_instance(rng, "ordinary", 12, 1.0)
    X, U = inst["points3d"], inst["bearings"]
    P, _ = O.cost_matrix(X, U)
    # a world translation leaves P unchanged (centring is exact)
    P2, _ = O.cost_matrix(X + np.array([1e3, -2e3, 5e2]), U)
    assert np.abs(P2 - P).max() < 1e-9 * np.trace(P)
    # bearings are direction-only: scaling / flipping them changes nothing
    P3, _ = O.cost_matrix(X, -3.0 * U)
    assert np.abs(P3 - P).max() < 1e-13 * np.trace(P)
    # integer weights == repeated points
    w = rng.integers(1, 4, len(X)).astype(float)
    Pw, Aw = O.cost_matrix(X, U, w)
    Xr, Ur = np.repeat(X, w.astype(int), axis=0), np.repeat(U, w.astype(int), axis=0)
    Pr, Ar = O.cost_matrix(Xr, Ur)
    assert np.abs(Pw - Pr).max() < 1e-12 * np.trace(Pw)
    assert np.abs(Aw - Ar).max() < 1e-10 * np.abs(Aw).max()


def test_quartic_coefficients():
    rng = np.random.default_rng(6)
    inst = O.make_instance(rng, "ordinary", 10, 1.0)
    P, _ = O.cost_matrix(inst["points3d"], inst["bearings"])
    c = O.quartic_coefficients(P)
    h = O.norm4_coefficients()
    assert len(c) == 35 == len(O.QUARTIC_MONOMIALS)
    for q in rng.standard_normal((20, 4)):
        assert np.isclose(O.eval_quartic(c, q), O.p4_values(P, q[None])[0], rtol=1e-12)
        assert np.isclose(O.eval_quartic(h, q), (q @ q) ** 2, rtol=1e-14)
    # the Gram map sends B = v v^T-type matrices to the right coefficients
    M = O.gram_map()
    B = rng.standard_normal((10, 10))
    B = B + B.T
    q = rng.standard_normal(4)
    v = np.array([np.prod(q ** np.array(m)) for m in O.QUADRATIC_MONOMIALS])
    assert np.isclose(O.eval_quartic(M @ B.reshape(100), q), v @ B @ v, rtol=1e-12)
    assert np.linalg.matrix_rank(M) == 35  # onto; kernel dimension 100-35 on the full space


# --------------------------------------------------------------------------- the global minimum


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [4, 5, 6, 10, 50, 500])
def test_oracle_noise_free_recovers_ground_truth(kind, n):
    rng = np.random.default_rng(100 + n)
    inst = O.make_instance(rng, kind, n, 0.0)
    o = O.global_min_oracle(inst["points3d"], inst["bearings"])
    assert o["cost"] <= 1e-20 * o["scale"]
    assert abs(o["cost_p4"]) <= 1e-13 * o["scale"]
    # the error is bounded by rounding times the conditioning of the minimum
    _, _, _, hmin = O.riemannian_newton(o["P"], o["q"], max_iter=3)
    tol = max(1e-10, 1e3 * np.finfo(float).eps * o["scale"] / hmin)
    assert np.abs(o["R"] - inst["R_gt"]).max() < tol
    assert np.abs(o["t"] - inst["t_gt"]).max() < tol * (1 + np.abs(inst["t_gt"]).max())
    assert o["minima"][0]["cost_p4"] <= o["cost_p4"] + 1e-13 * o["scale"]
    # planar scenes: the twin at -X_cam has the same cost; the oracle picks positive depths
    assert O.n_positive_depth(o["R"], o["t"], inst["points3d"]) == n
    if kind == "planar":
        twins = [m for m in o["minima"] if m["cost"] <= 1e-20 * o["scale"]]
        assert len(twins) >= 2
        assert sorted(m["n_positive_depth"] for m in twins)[:1] == [0]


def _instances_for_seed_test():
    cases = []
    for kind in KINDS:
        for n, noise in [(3, 1.0), (4, 0.5), (4, 5.0), (6, 2.0), (10, 1.0), (20, 5.0), (100, 1.0)]:
            cases.append((kind, n, noise))
    return cases


@pytest.mark.parametrize("kind,n,noise", _instances_for_seed_test())
def test_oracle_independent_seeds_agree(kind, n, noise):
    rng = np.random.default_rng(O.stable_seed(kind, n, noise))
    inst = O.make_instance(rng, kind, n, noise)
    a = O.global_min_oracle(inst["points3d"], inst["bearings"], seed=1)
    b = O.global_min_oracle(
        inst["points3d"], inst["bearings"], seed=2, n_samples=100000, n_starts=50
    )
    tol = 1e-10 * a["cost"] + 1e-13 * a["scale"]
    assert abs(a["cost"] - b["cost"]) <= tol
    # the minimum is below every sample of a fresh dense set
    qs = O.uniform_quaternions(np.random.default_rng(99), 100000)
    assert a["cost_p4"] <= O.p4_values(a["P"], qs).min() + 1e-13 * a["scale"]
    # and it is a genuine critical point with PSD Riemannian Hessian
    _, _, gn, hmin = O.riemannian_newton(a["P"], a["q"], max_iter=2)
    assert gn <= 1e-12 * a["scale"]
    assert hmin >= -1e-10 * a["scale"]


@pytest.mark.parametrize("kind", ["ordinary", "planar"])
def test_oracle_not_above_opencv_sqpnp(kind):
    cv2 = pytest.importorskip("cv2")
    for seed in range(10):
        rng = np.random.default_rng(500 + seed)
        inst = O.make_instance(rng, kind, 10 + 5 * seed, 2.0)
        o = O.global_min_oracle(inst["points3d"], inst["bearings"])
        ok, rvec, tvec = cv2.solvePnP(
            inst["points3d"], inst["points2d"], inst["K"], None, flags=cv2.SOLVEPNP_SQPNP
        )
        assert ok
        R = cv2.Rodrigues(rvec)[0]
        c_cv = O.eq1_cost(R, tvec.ravel(), inst["points3d"], inst["bearings"])
        assert o["cost"] <= c_cv + 1e-12 * o["scale"]
        # SQPnP's pose is close to the Eq.(1) optimum, so the two agree up to noise level
        assert O.rotation_angle_between(R, o["R"]) < 0.1


def test_oracle_weights_zero_equals_removal():
    rng = np.random.default_rng(8)
    inst = O.make_instance(rng, "ordinary", 12, 2.0)
    w = np.ones(12)
    w[[2, 7]] = 0.0
    a = O.global_min_oracle(inst["points3d"], inst["bearings"], w)
    keep = w > 0
    b = O.global_min_oracle(inst["points3d"][keep], inst["bearings"][keep])
    assert abs(a["cost"] - b["cost"]) <= 1e-10 * b["cost"] + 1e-13 * b["scale"]
    assert np.abs(a["R"] - b["R"]).max() < 1e-9


# --------------------------------------------------------------------------- the SOS bound


def _sdp_cases():
    cases = []
    for kind in KINDS:
        for n, noise in [(3, 1.0), (4, 0.0), (4, 2.0), (6, 1.0), (10, 5.0), (50, 0.5)]:
            cases.append((kind, n, noise))
    return cases


@pytest.mark.parametrize("kind,n,noise", _sdp_cases())
def test_cvxpy_bound_below_and_tight(kind, n, noise):
    pytest.importorskip("cvxpy")
    rng = np.random.default_rng(O.stable_seed(kind, n, noise, "sdp"))
    inst = O.make_instance(rng, kind, n, noise)
    o = O.global_min_oracle(inst["points3d"], inst["bearings"])
    g = O.sdp_bound_cvxpy(inst["points3d"], inst["bearings"], solver="CLARABEL")
    # a lower bound up to the solver's tolerance ...
    assert g <= o["cost"] + 1e-7 * o["scale"]
    # ... and on random PnP data the 10x10 relaxation is tight
    assert g >= o["cost"] - 1e-6 * o["scale"]


def test_cvxpy_scs_and_clarabel_agree():
    pytest.importorskip("cvxpy")
    rng = np.random.default_rng(9)
    inst = O.make_instance(rng, "ordinary", 8, 1.0)
    g1 = O.sdp_bound_cvxpy(inst["points3d"], inst["bearings"], solver="CLARABEL")
    g2 = O.sdp_bound_cvxpy(inst["points3d"], inst["bearings"], solver="SCS")
    P, _ = O.cost_matrix(inst["points3d"], inst["bearings"])
    assert abs(g1 - g2) <= 1e-4 * np.trace(P)


def test_cvxpy_bound_not_tight_on_constructed_non_sos_form():
    """Sanity of the Gram/SOS machinery on a known non-SOS form, independent of PnP:
    the Choi-Lam form w^4 + x^2y^2 + y^2z^2 + z^2x^2 - 4xyzw is >= 0 (min 0 on S^3)
    but not a sum of squares; its 10x10 bound is about -0.034 (docs/certificates.md)."""
    pytest.importorskip("cvxpy")
    import cvxpy as cp

    mons = O.QUARTIC_MONOMIALS
    f = np.zeros(35)

    def setc(e, v):
        f[mons.index(e)] += v

    # variables are (w, x, y, z)
    setc((4, 0, 0, 0), 1.0)
    setc((0, 2, 2, 0), 1.0)
    setc((0, 0, 2, 2), 1.0)
    setc((0, 2, 0, 2), 1.0)
    setc((1, 1, 1, 1), -4.0)
    h = O.norm4_coefficients()
    B = cp.Variable((10, 10), symmetric=True)
    gam = cp.Variable()
    prob = cp.Problem(
        cp.Maximize(gam), [B >> 0, O.gram_map() @ cp.vec(B, order="C") == f - gam * h]
    )
    prob.solve(solver="CLARABEL")
    # the notes quote -0.034 for the 10x10 bound of the form itself (its min on S^3 is 0)
    assert -0.04 < gam.value < -0.03
