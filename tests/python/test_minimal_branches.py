"""The minimal solvers' rare branches (src/geometry/p3l.cc, p2p1l.cc, p1p2l.cc): P3L's frame turn
(beta = pi, the root of the tan-half-angle octic at infinity) and each solver's hand-over to the
generic six-plane core, reached by constructed scenes and shown reached by the test hook
_core._minimal_pnpl_branches (bits set on the rare paths only, geometry/plane_constraints.h).
On each: the true pose(s) against the generic core (_minimal_pnpl(generic=True)) and, on a few,
the scipy many-start root search of test_minimal_pnpl; on scenes whose poses form a continuum
(the assumptions' degenerate cases) only that every returned pose solves the six equations.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_minimal_pnpl import oracle_roots, residuals

sospnp = pytest.importorskip("sospnp")
core = sospnp._core
Z = np.zeros((0, 3))
BOX = (np.array([-2.0, -1.5, 4.0]), np.array([2.0, 1.5, 8.0]))  # bench/bench_minimal.py's


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rotation(rng):
    return Rotation.random(random_state=rng.integers(2**31)).as_matrix()


def about(axis, angle):
    return Rotation.from_rotvec(angle * unit(axis)).as_matrix()


def world(c, R, t):
    return (c - t) @ R  # world = R^T (camera - t)


def seen(X, L, R, t):
    """Exact bearings of the world points X (k, 3) and normals of the lines L (3 - k, 2, 3)."""
    X, L = np.asarray(X, float).reshape(-1, 3), np.asarray(L, float)
    U = unit(X @ R.T + t) if len(X) else Z
    N = unit(np.cross(L[:, 0] @ R.T + t, L[:, 1] @ R.T + t)) if len(L) else Z
    c = np.ascontiguousarray
    return dict(X=c(X), U=c(U), L=c(L), N=c(N), poses=[(R, t)])


def run(d, generic=False):
    """The mix's solver (or the generic core) and the rare branches the call took."""
    sols = core._minimal_pnpl(d["X"], d["U"], d["L"], d["N"], generic=generic)
    return sols, core._minimal_pnpl_branches()


def errors(sols, R, t):
    """(rotation angle, |t - t2|) of the pose nearest R (rad, Euclidean)."""
    best = (np.inf, np.inf)
    for R2, t2 in sols:
        a = 2 * np.arcsin(min(1.0, np.linalg.norm(R2 - R) / np.sqrt(8)))
        best = min(best, (a, np.linalg.norm(t2 - t)))
    return best


def solves(d, sols):
    return all(
        np.abs(R @ R.T - np.eye(3)).max() < 1e-12
        and np.abs(residuals(d, R, t)).max() < 1e-9 * (1 + np.linalg.norm(t))
        for R, t in sols
    )


def same_set(a, b, tol=1e-7, ttol=None):
    ttol = tol if ttol is None else ttol

    def has(sols, R, t):
        return any(np.abs(R - R2).max() < tol and np.abs(t - t2).max() < ttol for R2, t2 in sols)

    return all(has(b, R, t) for R, t in a) and all(has(a, R, t) for R, t in b)


def assert_true_poses(d, sols, generic, rot=1e-6, trans=1e-6):
    for R, t in d["poses"]:
        a, e = errors(sols, R, t)
        assert a < rot and e < trans * (1 + np.linalg.norm(t)), (a, e)
    assert solves(d, sols) and same_set(sols, generic)


def assert_oracle_agrees(d, sols, rng):
    """Every root of the many-start search is returned (and the search finds the true poses)."""
    roots = oracle_roots(d, rng, starts=120)
    for R, t in d["poses"]:
        assert errors(roots, R, t)[0] < 1e-6
    for R, t in roots:
        assert errors(sols, R, t)[0] < 1e-6


# ---- P3L: beta in the solver's frames (p3l.cc: Rc takes n_1 to e_3, Rw takes d_1 to e_1)


def frame_to_e3(n):
    h = np.array([1.0, 0, 0]) if abs(n[0]) < 0.6 else np.array([0, 1.0, 0])
    a = unit(h - n @ h * n)
    return np.array([a, np.cross(n, a), n])


def world_frame(d):
    F = frame_to_e3(d)
    return np.array([F[2], -F[1], F[0]])  # rows d, a x d, a


def p3l_scene(rng, betas, same_alpha_shift=False):
    """Line 1's camera normal n_1 and world direction d_1 first, then a pose Rc^T Rz(alpha)
    Rx(beta) Rw for each beta (beta in the solver's frame 0), lines 2, 3 seen exactly by every
    pose (n_j = R_a d_j x R_b d_j), each line's point solving its plane equations for all poses.
    The first pose is in front (t_z about 6)."""
    n1, d1 = unit(rng.normal(size=3)), unit(rng.normal(size=3))
    Rc, Rw = frame_to_e3(n1), world_frame(d1)
    Rs = [
        Rc.T @ about([0, 0, 1], rng.uniform(-np.pi, np.pi)) @ about([1, 0, 0], b) @ Rw
        for b in betas
    ]
    ts = [rng.normal(size=3) + [0, 0, 6.0]] + [rng.normal(size=3) for _ in betas[1:]]
    if same_alpha_shift:  # R_b = turn about n_1 of R_a: line 1's plane needs n_1 . t equal
        ts[1] -= (n1 @ ts[1] - n1 @ ts[0]) * n1
    dirs = [d1] + list(unit(rng.normal(size=(2, 3))))
    N, L = [n1], []
    for d in dirs[1:]:
        N.append(unit(np.cross(Rs[0] @ d, Rs[-1] @ d)) if len(Rs) > 1 else None)
    for j, d in enumerate(dirs):
        if N[j] is None:  # one pose: any point, its normal
            P = rng.normal(size=3)
            N[j] = unit(np.cross(Rs[0] @ P + ts[0], Rs[0] @ d))
        else:
            A = np.array([N[j] @ R for R in Rs])
            P = np.linalg.lstsq(A, -np.array([N[j] @ t for t in ts]), rcond=None)[0]
        L.append([P, P + rng.uniform(0.5, 2) * d])
    c = np.ascontiguousarray
    return dict(X=Z, U=Z, L=c(L), N=c(N), poses=list(zip(Rs, ts)))


def solver_beta(d, R):
    """beta of R in p3l.cc's frame 0: Rc R Rw^T = Rz(alpha) Rx(beta), row 3 (0, sin, cos)."""
    Rp = frame_to_e3(unit(d["N"][0])) @ R @ world_frame(unit(d["L"][0, 1] - d["L"][0, 0])).T
    assert abs(Rp[2, 0]) < 1e-12  # line 1's equation
    return np.arctan2(Rp[2, 1], Rp[2, 2]) % (2 * np.pi)


def test_p3l_beta_pi_turns_the_frame():
    """beta = pi: the octic's leading coefficient vanishes, the world frame turns about e_1."""
    rng = np.random.default_rng(31)
    for k in range(10):
        d = p3l_scene(rng, [np.pi])
        assert solver_beta(d, d["poses"][0][0]) == pytest.approx(np.pi, abs=1e-12)
        sols, taken = run(d)
        assert taken == ["p3l_frame_turn"]
        assert_true_poses(d, sols, run(d, generic=True)[0])
        if k < 2:
            assert_oracle_agrees(d, sols, rng)


def test_p3l_beta_pi_and_half_pi_go_to_the_generic_core():
    """A second pose at beta = pi / 2 is at beta = pi in the turned frame: both frames fail."""
    rng = np.random.default_rng(32)
    for k in range(10):
        d = p3l_scene(rng, [np.pi, np.pi / 2])
        betas = [solver_beta(d, R) for R, _ in d["poses"]]
        assert betas == pytest.approx([np.pi, np.pi / 2], abs=1e-12)
        sols, taken = run(d)
        assert taken == ["p3l_frame_turn", "p3l_no_frame"]
        assert_true_poses(d, sols, run(d, generic=True)[0])
        if k < 2:
            assert_oracle_agrees(d, sols, rng)


def test_p3l_poses_sharing_beta_go_to_the_generic_core():
    """Two poses that differ by a turn about n_1 share beta: M_2 v || M_3 v there, w = 0, a
    double root of the octic that fixes no alpha. Before p3l.cc handed such roots over, 39 of
    these 200 scenes returned one of the two poses only (polish took both roots to one alpha),
    now none (both: 103 then, 142 now); where rounding turns the double root into a complex
    pair both poses are lost (the limit of root isolation by Sturm counts, as in the generic
    core's near-double roots)."""
    rng = np.random.default_rng(33)
    both = handed = 0
    for _ in range(200):
        d = p3l_scene(rng, [rng.uniform(0.2, 3.0)] * 2, same_alpha_shift=True)
        sols, taken = run(d)
        found = [errors(sols, R, t)[0] < 1e-6 for R, t in d["poses"]]
        assert solves(d, sols) and found[0] == found[1]
        both += found[0]
        if "p3l_roots" in taken:
            handed += 1
            assert_true_poses(d, sols, run(d, generic=True)[0])
    assert handed >= 130 and both >= 130, (handed, both)  # 142 and 142 of 200


# ---- P2P1L


def p2p1l_sample(rng, Xc=None, Lc=None):
    R, t = rotation(rng), rng.uniform(-1, 1, 3)
    Xc = rng.uniform(*BOX, (2, 3)) if Xc is None else Xc
    Lc = rng.uniform(*BOX, (1, 2, 3)) if Lc is None else Lc
    return seen(world(Xc, R, t), world(Lc, R, t), R, t)


def test_p2p1l_ray_in_the_plane_off_the_line_goes_to_the_generic_core():
    """A point in the line's interpretation plane, not on the line: n^T u_1 = 0, lambda_1 = s_1 /
    (n^T u_1) undefined; finitely many poses, the generic core's."""
    rng = np.random.default_rng(34)
    for k in range(10):
        Xc, Lc = rng.uniform(*BOX, (2, 3)), rng.uniform(*BOX, (1, 2, 3))
        Xc[0] = 1.3 * (0.6 * Lc[0, 0] + 0.4 * Lc[0, 1])
        d = p2p1l_sample(rng, Xc, Lc)
        sols, taken = run(d)
        assert taken == ["p2p1l_setup"]
        assert_true_poses(d, sols, run(d, generic=True)[0])
        if k < 2:
            assert_oracle_agrees(d, sols, rng)


def p2p1l_vanishing_form(rng):
    """Data whose quadratic form in (cos psi, sin psi) vanishes: A, B orthogonal, |A| = |B| =
    k_1 k_2 |X_2 - X_1| (p2p1l.cc's names). The world line is the z axis through 0 (so p2p1l.cc's
    e_1 = e_y, e_2 = -e_x); X_i = alpha_i e_1 + beta_i e_2 + gamma_i e_z."""
    while True:
        u, n = unit(rng.normal(size=(2, 3))), unit(rng.normal(size=3))
        k = u @ n
        c = rng.normal(size=2)
        A = c[0] * u[0] + c[1] * u[1]
        perp = unit(np.cross(u[0], u[1]))
        B = np.cross(perp, A)  # A turned a quarter in the span of u_1, u_2
        cb = np.linalg.lstsq(u.T, B, rcond=None)[0]
        alpha = np.array([-c[0] / k[1], c[1] / k[0]])  # A = alpha_2 k_1 u_2 - alpha_1 k_2 u_1
        beta = np.array([-cb[0] / k[1], cb[1] / k[0]])
        gap = (A @ A) / (k[0] * k[1]) ** 2 - np.diff(alpha)[0] ** 2 - np.diff(beta)[0] ** 2
        if gap > 0.1 and abs(k).min() > 0.1:
            break
    gamma = np.array([0.0, np.sqrt(gap)])
    X = np.stack([[-beta[i], alpha[i], gamma[i]] for i in range(2)])
    L = np.array([[[0.0, 0, 0], [0, 0, 1.5]]])
    c = np.ascontiguousarray
    return dict(X=c(X), U=c(u), L=c(L), N=c(n[None]), poses=[])


def pose_of_plane(d, psi):
    """The pose whose world plane through the line with normal (cos psi, sin psi) in p2p1l.cc's
    e_1, e_2 is the interpretation plane (lambda_i = s_i / k_i, R takes nu to n and the in-plane
    part of X_2 - X_1 to the camera's)."""
    nu = np.cos(psi) * np.array([0, 1.0, 0]) + np.sin(psi) * np.array([-1.0, 0, 0])
    n, u, X = unit(d["N"][0]), unit(d["U"]), d["X"]
    lam = (X - d["L"][0, 0]) @ nu / (u @ n)
    D, dc = X[1] - X[0], lam[1] * u[1] - lam[0] * u[0]
    f, g = unit(D - D @ nu * nu), unit(dc - dc @ n * n)
    R = np.outer(n, nu) + np.outer(g, f) + np.outer(np.cross(n, g), np.cross(nu, f))
    return R, lam[0] * u[0] - R @ X[0]


def test_p2p1l_vanishing_form_is_a_continuum_and_goes_to_the_generic_core():
    """Every psi gives a pose (a one-parameter family, so no true pose to single out): handed
    to the generic core, whose poses (if any) solve the six equations."""
    rng = np.random.default_rng(35)
    for _ in range(10):
        d = p2p1l_vanishing_form(rng)
        for psi in np.linspace(0, np.pi, 7):
            R, t = pose_of_plane(d, psi)
            assert np.abs(residuals(d, R, t)).max() < 1e-9 * (1 + np.linalg.norm(t))
        sols, taken = run(d)
        assert taken == ["p2p1l_form"] and solves(d, sols)


def assert_handed_over(d, sols, want):
    R, t = d["poses"][0]
    a, e = errors(sols, R, t)
    assert a < 1e-6 and e < 1e-6 * np.linalg.norm(t), (want, a, e)
    generic = run(d, generic=True)[0]
    assert same_set(sols, generic, ttol=1e-7 * np.linalg.norm(t)), want


def test_p2p1l_root_failing_its_check_goes_to_the_generic_core():
    """X_2 - X_1 nearly along the plane's normal (in-plane part 1e-2 of it; at 0 a continuum,
    the turn about n free): in a few samples a root's in-plane lengths miss p2p1l.cc's check
    (1e-9), and the generic core's poses, the true one among them, are returned."""
    rng = np.random.default_rng(36)
    handed = 0
    for _ in range(200):
        Xc, Lc = rng.uniform(*BOX, (2, 3)), rng.uniform(*BOX, (1, 2, 3))
        nu = unit(np.cross(Lc[0, 0], Lc[0, 1]))
        side = unit(np.cross(nu, Lc[0, 1] - Lc[0, 0]))
        Xc[1] = Xc[0] + 0.8 * nu + 8e-3 * side
        d = p2p1l_sample(rng, Xc, Lc)
        sols, taken = run(d)
        assert taken in ([], ["p2p1l_root"])
        if taken:
            handed += 1
            assert_handed_over(d, sols, taken)
    assert handed >= 1


def test_p2p1l_overflowing_coordinates_go_to_the_generic_core():
    """World coordinates near 1e92: b^2 and a e overflow (disc inf: a NaN direction fails the
    root check; disc NaN: no direction, poses empty); the generic core scales them."""
    rng = np.random.default_rng(43)
    seen_branches = set()
    for _ in range(40):
        d = p2p1l_sample(rng)
        d["X"], d["L"] = d["X"] * 1e92, d["L"] * 1e92
        d["poses"] = [(R, t * 1e92) for R, t in d["poses"]]
        sols, taken = run(d)
        assert taken in (["p2p1l_root"], ["p2p1l_empty"])
        seen_branches |= set(taken)
        assert_handed_over(d, sols, taken)
    assert seen_branches == {"p2p1l_root", "p2p1l_empty"}


# ---- P1P2L: p1p2l.cc orders the lines (i, j), the ray well off plane i and X well off line j


def p1p2l_order(d):
    u, X = unit(d["U"][0]), d["X"][0]
    nu, off = [], []
    for k in range(2):
        dk, Q = unit(d["L"][k, 1] - d["L"][k, 0]), d["L"][k, 0] - X
        nu.append(unit(d["N"][k]) @ u)
        off.append(np.linalg.norm(np.cross(dk, Q)) / np.linalg.norm(Q))
    return 0 if abs(nu[0]) * off[1] >= abs(nu[1]) * off[0] else 1


def line_solving(n, Rs, ts, d, rng):
    """A segment along d whose points solve n . (R P + t) = 0 for each pose."""
    A = np.array([n @ R for R in Rs])
    P = np.linalg.lstsq(A, -np.array([n @ t for t in ts]), rcond=None)[0]
    P = P + rng.normal() * unit(np.cross(A[0], A[1]))
    return [P, P + rng.uniform(0.5, 2) * d]


def p1p2l_roots_at_zero_and_infinity(rng):
    """Two poses with r1 = R^T n_i along p1p2l.cc's e and along f (e = d_i.unitOrthogonal(), f =
    d_i x e): the binary quartic's roots (1 : 0) and (0 : 1), both end coefficients vanish."""
    while True:
        di, ni = unit(rng.normal(size=(2, 3)))
        e = unit(np.array([-di[1], di[0], 0]))  # Eigen's unitOrthogonal (d_i off the z axis)
        f = np.cross(di, e)
        Ra, Rb = (
            about(ni, rng.uniform(-np.pi, np.pi)) @ Rotation.align_vectors([ni], [v])[0].as_matrix()
            for v in (e, f)
        )
        X = rng.normal(size=3)
        ta = rng.normal(size=3) + [0, 0, 6.0]
        u = unit(Ra @ X + ta)
        tb = rng.uniform(4, 8) * u - Rb @ X  # the same ray
        dj = unit(rng.normal(size=3))
        nj = unit(np.cross(Ra @ dj, Rb @ dj))
        L = [line_solving(n, [Ra, Rb], [ta, tb], dd, rng) for n, dd in ((ni, di), (nj, dj))]
        c = np.ascontiguousarray
        d = dict(X=c(X[None]), U=c(u[None]), L=c(L), N=c([ni, nj]), poses=[(Ra, ta), (Rb, tb)])
        if p1p2l_order(d) == 0:
            return d


def test_p1p2l_roots_at_zero_and_infinity_go_to_the_generic_core():
    rng = np.random.default_rng(37)
    for k in range(10):
        d = p1p2l_roots_at_zero_and_infinity(rng)
        sols, taken = run(d)
        assert taken == ["p1p2l_infinity"]
        assert_true_poses(d, sols, run(d, generic=True)[0])
        if k < 2:
            assert_oracle_agrees(d, sols, rng)


def test_p1p2l_root_with_l_zero_goes_to_the_generic_core():
    """X in the camera frame at P_j1 + a n_i + b d_j: l = r1 . m = 0 at the true root, where q =
    0 too, so the quartic (h l^2 - |m|^2 q^2) has a double root there and two poses share it
    (r1 . r2 = q + z l = 0 fixes no z). p1p2l.cc hands such a root over (|l| below 1e-6 of
    |r1| |m|), and quartic_real_roots keeps a critical point whose value is exactly 0: before
    that, 21 of 200 of these scenes lost the true pose (f = 0 at the double root, the next
    piece negative: neither a sign change nor an extremum missing zero)."""
    rng = np.random.default_rng(38)
    for k in range(60):
        while True:
            R, t = rotation(rng), rng.uniform(-1, 1, 3)
            Lc = rng.uniform(*BOX, (2, 2, 3))
            n0, d1 = unit(np.cross(Lc[0, 0], Lc[0, 1])), unit(Lc[1, 1] - Lc[1, 0])
            Xc = Lc[1, 0] + rng.uniform(0.5, 1.5) * n0 + rng.uniform(-1, 1) * d1
            d = seen(world(Xc, R, t), world(Lc, R, t), R, t)
            if Xc[2] > 1 and p1p2l_order(d) == 0:
                break
        sols, taken = run(d)
        assert taken == ["p1p2l_root"]
        assert_true_poses(d, sols, run(d, generic=True)[0])
        if k < 2:
            assert_oracle_agrees(d, sols, rng)


def p1p2l_sample(rng, Xc, Lc):
    R, t = rotation(rng), rng.uniform(-1, 1, 3)
    return seen(world(Xc, R, t), world(Lc, R, t), R, t)


def test_p1p2l_ray_nearly_in_both_planes_goes_to_the_generic_core():
    """The point's image 3e-8 from the two image lines' crossing: |n_i^T u| off_j < 1e-7 for
    both orders. At 0 a continuum (t + s u for any s: u in both planes); here the rotation is
    the generic core's to 1e-6 rad, the translation along u only to about 1e-16 / 3e-8 of the
    data's scale times the lever (asserted to 1e-3)."""
    rng = np.random.default_rng(39)
    for _ in range(20):
        Lc, Xc = rng.uniform(*BOX, (2, 2, 3)), rng.uniform(*BOX, (1, 3))
        Lc[:, 1] = Xc[0] * np.array([[1.4], [0.7]])
        Xc[0] += 3e-8 * rng.normal(size=3)
        d = p1p2l_sample(rng, Xc, Lc)
        sols, taken = run(d)
        assert taken == ["p1p2l_point_ray"]
        assert_true_poses(d, sols, run(d, generic=True)[0], rot=1e-6, trans=1e-3)


@pytest.mark.parametrize("case", ["point on a line", "ray in both planes", "same plane"])
def test_p1p2l_continua_go_to_the_generic_core(case):
    """The exact degenerate cases behind p1p2l.cc's setup checks have a continuum of poses (the
    point on line j: a turn about that line's direction is free once the ray is in plane j;
    the ray in both planes: t + s u; one plane for both lines: the plane's in-plane motions):
    only that the generic core's poses solve the equations."""
    rng = np.random.default_rng(40)
    want = "p1p2l_same_plane" if case == "same plane" else "p1p2l_point_ray"
    for _ in range(20):
        Lc, Xc = rng.uniform(*BOX, (2, 2, 3)), rng.uniform(*BOX, (1, 3))
        if case == "point on a line":
            Xc[0] = 0.3 * Lc[1, 0] + 0.7 * Lc[1, 1]
        elif case == "ray in both planes":
            Lc[:, 1] = Xc[0] * np.array([[1.4], [0.7]])
        else:
            Lc[1] = [0.5 * Lc[0, 0] + 0.3 * Lc[0, 1], 1.1 * Lc[0, 1] - 0.4 * Lc[0, 0]]
        d = p1p2l_sample(rng, Xc, Lc)
        sols, taken = run(d)
        assert taken == [want] and solves(d, sols)


def test_p1p2l_non_finite_line_goes_to_the_generic_core():
    """A NaN end point of the line the ray is farthest from: its off_j is NaN, the order picks
    it as line i and the setup passes, the frame's vectors are not finite: no pose."""
    rng = np.random.default_rng(41)
    for _ in range(5):
        d = p1p2l_sample(rng, rng.uniform(*BOX, (1, 3)), rng.uniform(*BOX, (2, 2, 3)))
        d["L"][1, 1] = np.nan
        sols, taken = run(d)
        assert taken == ["p1p2l_not_finite"] and sols == []


def test_common_samples_take_no_rare_branch():
    """The hook is quiet on samples the closed forms handle (the bits are cleared per call)."""
    rng = np.random.default_rng(42)
    for k in (0, 1, 2):
        for _ in range(20):
            R, t = rotation(rng), rng.uniform(-1, 1, 3)
            d = seen(
                world(rng.uniform(*BOX, (k, 3)), R, t),
                world(rng.uniform(*BOX, (3 - k, 2, 3)), R, t),
                R,
                t,
            )
            sols, taken = run(d)
            assert taken == [] and errors(sols, R, t)[0] < 1e-9
