"""Points and lines seen by a camera rig (sospnp.Rig.solve_pnpl, sospnp.solve_generalized_pnpl;
docs/lines.md, "Rigs") against oracles written here from the formula, without sospnp:

    E(R, t) = sum_i |(I - u_i u_i^T)(R X_i + t - c_i)|^2 + sum_j sum_k (n_j . (R P_jk + t - d_j))^2,

u_i = R_k^T normalize(K^-1 [x_i, 1]) and c_i = -R_k^T t_k for the camera k of point i, n_j =
R_k^T normalize(b_j1 x b_j2) and d_j the centre of the camera of line j: a scipy many-start
least-squares minimisation of E over (q, t) (and SLSQP with the depths as constraints where the
certificate is the in-front one); the central solve_pnpl and solve_generalized_pnp where the
rig reduces to them.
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


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def make_rig(rng, n_cams, spread=0.5, turn=2.0, centre=None):
    """n_cams pinhole cameras (K) at random centres (or all at `centre`), turned by random
    rotations of about `turn` rad (2: cameras looking sideways and back, a surround rig)."""
    poses = []
    for _ in range(n_cams):
        Rk = O.quat_to_rotmat(np.concatenate([[1.0], rng.normal(scale=turn / 2, size=3)]))
        c = rng.normal(scale=spread, size=3) if centre is None else np.asarray(centre, float)
        poses.append((Rk, -Rk @ c))
    return sospnp.Rig([sospnp.Camera.from_K(K)] * n_cams, poses), poses


def make_scene(rng, n, m, n_cams=3, noise_px=0.0, **rig_kw):
    """n points and m segments, each in front of a random camera of a rig at a random pose."""
    rig, poses = make_rig(rng, n_cams, **rig_kw)
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.uniform(-1, 1, 3)

    def box(k):
        return np.column_stack(
            [rng.uniform(-2, 2, k), rng.uniform(-1.5, 1.5, k), rng.uniform(4, 8, k)]
        )

    def to_world(xc, k):  # camera k's frame -> world
        Rk, tk = poses[k]
        return ((xc - tk) @ Rk - t) @ R

    ci = rng.integers(0, n_cams, n)
    li = rng.integers(0, n_cams, m)
    xc, a, b = box(n), box(m), box(m)
    X = np.array([to_world(xc[i : i + 1], ci[i])[0] for i in range(n)]).reshape(n, 3)
    L = np.array(
        [
            np.stack([to_world(a[j : j + 1], li[j])[0], to_world(b[j : j + 1], li[j])[0]])
            for j in range(m)
        ]
    ).reshape(m, 2, 3)
    px = _project(xc) + rng.normal(scale=noise_px, size=(n, 2))
    l2 = np.stack([_project(a), _project(b)], axis=1) + rng.normal(scale=noise_px, size=(m, 2, 2))
    return dict(rig=rig, poses=poses, X=X, px=px, ci=ci, L=L, l2=l2, li=li, R=R, t=t)


def rays(sc):
    """(U, C, N, D, A): the rig-frame bearings and centres of the points, normals, centres and
    optical axes of the lines, from the pixels (independent of sospnp)."""

    def bear(px):
        return _unit(np.column_stack([px, np.ones(len(px))]) @ KINV.T)

    Rs = np.array([Rk for Rk, _ in sc["poses"]]).reshape(-1, 3, 3)
    cs = np.array([-Rk.T @ tk for Rk, tk in sc["poses"]]).reshape(-1, 3)
    ci, li = sc["ci"], sc["li"]
    U = np.einsum("iba,ib->ia", Rs[ci], bear(sc["px"])) if len(ci) else np.zeros((0, 3))
    m = len(li)
    if m:
        nc = _unit(np.cross(bear(sc["l2"][:, 0]), bear(sc["l2"][:, 1])))
        N = np.einsum("jba,jb->ja", Rs[li], nc)
        A = Rs[li][:, 2, :]
    else:
        N = A = np.zeros((0, 3))
    return U, cs[ci].reshape(-1, 3), N, cs[li].reshape(-1, 3), A


def solve(sc, **kw):
    return sc["rig"].solve_pnpl(sc["X"], sc["px"], sc["ci"], sc["L"], sc["l2"], sc["li"], **kw)


# ---- the oracle: E minimised over (q, t) from many starts ---------------------------------------


def residuals(theta, X, U, C, L, N, D):
    R = O.quat_to_rotmat(theta[:4])
    t = theta[4:]
    x = X @ R.T + t - C
    rp = x - U * np.sum(U * x, axis=1, keepdims=True)
    y = L @ R.T + t - D[:, None, :]  # (m, 2, 3)
    rl = np.einsum("jc,jkc->jk", N, y)
    return np.concatenate([rp.ravel(), rl.ravel()])


def energy(R, t, data):
    r = residuals(np.concatenate([O.rotmat_to_quat(R), t]), *data)
    return float(r @ r)


def depths(R, t, X, U, C, L, N, D, A):
    dp = np.sum(U * (X @ R.T + t - C), axis=1)
    dl = np.einsum("jc,jkc->jk", A, L @ R.T + t - D[:, None, :]).ravel()
    return np.concatenate([dp, dl])


def best_t(R, X, U, C, L, N, D):
    rows, rhs = [], []
    for x, u, c in zip(X, U, C):
        Q = np.eye(3) - np.outer(u, u)
        rows.append(Q)
        rhs.append(Q @ (c - R @ x))
    for P2, nj, d in zip(L, N, D):
        for p in P2:
            rows.append(nj[None, :])
            rhs.append(np.array([nj @ (d - R @ p)]))
    return np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]


def many_start_min(data, A, seed, n_starts=20):
    """(least E found, least E at a local minimum with every depth > 0, the local minima)."""
    rng = np.random.default_rng(seed)
    best, best_front, minima = np.inf, np.inf, []
    for q0 in rng.normal(size=(n_starts, 4)):
        th0 = np.concatenate([_unit(q0), best_t(O.quat_to_rotmat(q0), *data)])
        sol = least_squares(
            residuals, th0, args=data, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
            max_nfev=2000,
        )  # fmt: skip
        e = float(sol.fun @ sol.fun)
        minima.append(sol.x)
        best = min(best, e)
        if (depths(O.quat_to_rotmat(sol.x[:4]), sol.x[4:], *data, A) > 0).all():
            best_front = min(best_front, e)
    return best, best_front, minima


def front_min(data, A, starts):
    """The least E found by SLSQP with every depth >= 0 as constraints, from `starts`."""
    best = np.inf

    def f(th):
        r = residuals(th, *data)
        return float(r @ r)

    def g(th):
        return depths(O.quat_to_rotmat(th[:4]), th[4:], *data, A)

    for th in starts:
        sol = minimize(
            f, th, method="SLSQP", constraints=[{"type": "ineq", "fun": g}],
            options={"ftol": 1e-16, "maxiter": 500},
        )  # fmt: skip
        if (g(sol.x) >= -1e-12).all():
            best = min(best, f(sol.x))
    return best


# ---- the tests ---------------------------------------------------------------------------------

MIXES = [(0, 4), (0, 5), (0, 8), (0, 12), (2, 2), (3, 3), (5, 5), (10, 10), (20, 20), (50, 50)]
NOISES = (0.0, 0.5, 1.0, 2.0)
SCENES = [(n, m, noise, k) for n, m in MIXES for noise in NOISES for k in range(5)]  # 200


def test_many_start_oracle_over_200_rig_scenes():
    """Over 200 seeded rig scenes (2-4 cameras): E evaluated here at the returned pose is the
    reported cost; the lower bound is never above the many-start minimum of E; a certified
    pose's cost is that minimum (the least found in front for the in-front certificate), every
    depth positive; >= 99.5% certify."""
    certified = in_front = 0
    for n, m, noise, k in SCENES:
        seed = O.stable_seed("rig-pnpl", n, m, noise, k)
        rng = np.random.default_rng(seed)
        sc = make_scene(rng, n, m, n_cams=int(rng.integers(2, 5)), noise_px=noise)
        res = solve(sc)
        U, C, N, D, A = rays(sc)
        data = (sc["X"], U, C, sc["L"], N, D)
        where = f"n={n} m={m} noise={noise} k={k} seed={seed}: {res} {res.certificate}"
        assert res.status != "degenerate", where
        assert res.n_points == n + 2 * m
        assert abs(energy(res.R, res.t, data) - res.cost) <= 1e-9 * res.cost_scale, where
        e_min, e_front, minima = many_start_min(data, A, seed)
        if res.certificate == "in_front":
            in_front += 1
            start = np.concatenate([O.rotmat_to_quat(sc["R"]), sc["t"]])
            e_front = min(e_front, front_min(data, A, [start] + minima[:6]))
        ref = e_front if res.certificate == "in_front" else e_min
        tol = 1e-9 * res.cost_scale + 1e-6 * min(ref, res.cost)
        assert res.lower_bound <= ref + tol, f"{where}: bound above the oracle's {ref}"
        if res.certified:
            certified += 1
            assert (depths(res.R, res.t, *data, A) > 0).all(), where
            assert res.cost <= ref + tol, f"{where}: certified cost above the oracle's {ref}"
            assert res.cost - res.lower_bound <= tol, where
    print(f"certified {certified}/{len(SCENES)} ({in_front} by the in-front bound)")
    assert certified / len(SCENES) >= 0.995, f"certified {certified}/{len(SCENES)}"


FRONT = [(0, 4, 30.0, 2, 0.1), (2, 2, 30.0, 2, 0.05), (1, 3, 50.0, 3, 0.0)]


def test_in_front_certificates_against_slsqp():
    """Heavy noise on small rigs puts the global minimum of E behind a camera in about a third
    of the scenes: the in-front certificate then claims the least E over the poses with every
    depth >= 0 (each point along its bearing from its centre, each line point along its
    camera's axis), checked here against SLSQP with those depths as constraints (one shared
    centre with turned cameras included: spread 0)."""
    checked = 0
    for n, m, noise, cams, spread in FRONT:
        for k in range(12):
            rng = np.random.default_rng(O.stable_seed("rig-front", n, m, k))
            sc = make_scene(rng, n, m, n_cams=cams, noise_px=noise, spread=spread)
            res = solve(sc)
            if res.certificate != "in_front":
                continue
            checked += 1
            U, C, N, D, A = rays(sc)
            data = (sc["X"], U, C, sc["L"], N, D)
            _, e_front, minima = many_start_min(data, A, k, n_starts=12)
            start = np.concatenate([O.rotmat_to_quat(sc["R"]), sc["t"]])
            ref = min(e_front, front_min(data, A, [start] + minima))
            where = f"n={n} m={m} k={k}: {res}"
            tol = 1e-9 * res.cost_scale + 1e-6 * ref
            assert (depths(res.R, res.t, *data, A) >= 0).all(), where
            assert res.lower_bound <= ref + tol and res.cost <= ref + tol, f"{where} oracle {ref}"
    print(f"{checked} of {3 * 12} scenes certified by the in-front bound, checked")
    assert checked >= 8, checked


@pytest.mark.parametrize("n,m", [(0, 4), (0, 7), (2, 2), (1, 3), (3, 3), (10, 10), (50, 50)])
def test_noise_free_recovers_the_pose(n, m):
    """Noise-free: E = 0 at the true pose, which is returned (certified)."""
    sc = make_scene(np.random.default_rng(O.stable_seed("rig-exact", n, m)), n, m)
    res = solve(sc)
    assert res.certified, res
    assert O.rotation_angle_between(res.R, sc["R"]) < 1e-8
    assert np.abs(res.t - sc["t"]).max() < 1e-7
    assert res.cost < 1e-14


def test_one_centre_with_turned_cameras():
    """Cameras sharing one centre but turned (axes off z) take the affine path with b = k = 0:
    the true pose at 0 noise, and at 1 px the cost of the central problem in the frame of the
    rig (the same residuals: solve_pnpl on the rig-frame bearings and normals, t shifted)."""
    rng = np.random.default_rng(O.stable_seed("rig-one-centre"))
    sc = make_scene(rng, 6, 6, n_cams=3, centre=[0.3, -0.2, 0.1])
    res = solve(sc)
    assert res.certified and O.rotation_angle_between(res.R, sc["R"]) < 1e-8, res
    sc = make_scene(rng, 6, 6, n_cams=3, centre=[0.3, -0.2, 0.1], noise_px=1.0)
    res = solve(sc)
    U, C, N, D, A = rays(sc)
    central = sospnp.solve_pnpl(sc["X"], lines3d=sc["L"], bearings=U, line_normals=N)
    assert res.certified and central.certified
    assert abs(res.cost - central.cost) <= 1e-9 * central.cost_scale
    assert O.rotation_angle_between(res.R, central.R) < 1e-6
    np.testing.assert_allclose(res.t, central.t + C[0], atol=1e-6)


def test_identity_camera_is_the_central_solve():
    """A rig of one camera at the identity gives solve_pnpl's result: bit for bit on the same
    bearings and normals (solve_generalized_pnpl with zero origins), to 1e-12 from pixels; a
    centre c with R_k = I shifts only the translations, by c exactly."""
    rng = np.random.default_rng(O.stable_seed("rig-identity"))
    for n, m in [(0, 5), (3, 3), (10, 10)]:
        sc = make_scene(rng, n, m, n_cams=1, spread=0.0, turn=0.0, noise_px=1.0)
        U, C, N, D, A = rays(sc)
        central = sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"], sc["l2"], K)
        low = sospnp.solve_generalized_pnpl(sc["X"], U, C, sc["L"], N, D, line_axes=A)
        same = sospnp.solve_pnpl(sc["X"], lines3d=sc["L"], bearings=U, line_normals=N)
        assert (low.R == same.R).all() and (low.t == same.t).all()
        assert (low.cost, low.lower_bound, low.status) == (same.cost, same.lower_bound, same.status)
        for r in (
            solve(sc),
            sospnp.solve_pnpl(
                sc["X"],
                sc["px"],
                sc["L"],
                sc["l2"],
                rig=sc["rig"],
                camera_index=sc["ci"],
                line_camera_index=sc["li"],
            ),
        ):
            assert r.status == central.status
            np.testing.assert_allclose(r.R, central.R, rtol=0, atol=1e-12)
            np.testing.assert_allclose(r.t, central.t, rtol=0, atol=1e-12)
            assert abs(r.cost - central.cost) <= 1e-12 * max(central.cost_scale, 1.0)
        c = np.array([0.5, -1.0, 2.0])
        moved = sospnp.solve_generalized_pnpl(sc["X"], U, C + c, sc["L"], N, D + c, line_axes=A)
        assert (moved.R == same.R).all() and (moved.t == same.t + c).all()
        assert moved.cost == same.cost


def test_points_only_is_solve_generalized_pnp():
    """No lines: solve_generalized_pnp's result, bit for bit (low level and from pixels)."""
    rng = np.random.default_rng(O.stable_seed("rig-points-only"))
    sc = make_scene(rng, 12, 0, n_cams=3, noise_px=1.0)
    U, C, *_ = rays(sc)
    a = sospnp.solve_generalized_pnpl(
        sc["X"], U, C, np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    )
    b = sospnp.solve_generalized_pnp(sc["X"], U, C)
    assert (a.R == b.R).all() and (a.t == b.t).all() and a.cost == b.cost
    assert a.lower_bound == b.lower_bound and a.status == b.status
    r = solve(sc)
    g = sc["rig"].solve(sc["X"], sc["px"], sc["ci"])
    assert (r.R == g.R).all() and (r.t == g.t).all() and r.cost == g.cost


def test_degenerate_inputs():
    """Lines alone all parallel (the rig slides along them), fewer than three blocks, and
    points on one line with lines parallel to it: status degenerate."""
    rng = np.random.default_rng(O.stable_seed("rig-degenerate"))
    sc = make_scene(rng, 0, 6, n_cams=3)
    U, C, N, D, A = rays(sc)
    d = np.array([0.3, 0.5, 0.8])
    L = sc["L"].copy()
    L[:, 1] = L[:, 0] + d  # every line along d
    Lc = L @ sc["R"].T + sc["t"]  # rig frame; normals of the planes through each centre
    Np = _unit(np.cross(Lc[:, 0] - D, Lc[:, 1] - D))
    res = sospnp.solve_generalized_pnpl(
        np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), L, Np, D, line_axes=A
    )
    assert res.status == "degenerate", res
    two = sospnp.solve_generalized_pnpl(
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        sc["L"][:2],
        N[:2],
        D[:2],
        line_axes=A[:2],
    )
    assert two.status == "degenerate", two
    one = sospnp.solve_generalized_pnpl(sc["X"][:0], U[:0], C[:0], sc["L"][:1], N[:1], D[:1])
    assert one.status == "degenerate"


def test_weights_match_repetition():
    """Integer weights are repeated blocks: weight 2 on a line equals that line given twice."""
    rng = np.random.default_rng(O.stable_seed("rig-weights"))
    sc = make_scene(rng, 4, 5, n_cams=3, noise_px=1.0)
    U, C, N, D, A = rays(sc)
    v = np.array([2.0, 1, 1, 1, 1])
    a = sospnp.solve_generalized_pnpl(sc["X"], U, C, sc["L"], N, D, line_axes=A, line_weights=v)
    rep = [0, 0, 1, 2, 3, 4]
    b = sospnp.solve_generalized_pnpl(sc["X"], U, C, sc["L"][rep], N[rep], D[rep], line_axes=A[rep])
    assert a.certified and b.certified
    assert abs(a.cost - b.cost) <= 1e-9 * b.cost_scale
    assert O.rotation_angle_between(a.R, b.R) < 1e-7
    # unweighted points with line weights: the same as explicit unit point weights
    c = sospnp.solve_generalized_pnpl(
        sc["X"], U, C, sc["L"], N, D, line_axes=A, weights=np.ones(4), line_weights=v
    )
    assert (
        abs(a.cost - c.cost) <= 1e-12 * c.cost_scale and O.rotation_angle_between(a.R, c.R) < 1e-9
    )
    # the same for one camera (solve_pnpl gave another pose for weights=None before 4f45f7c)
    one = make_scene(rng, 6, 4, n_cams=1, spread=0.0, turn=0.0, noise_px=1.0)
    U, C, N, D, A = rays(one)
    kw = dict(lines3d=one["L"], bearings=U, line_normals=N, line_weights=2 * np.ones(4))
    a = sospnp.solve_pnpl(one["X"], **kw)
    c = sospnp.solve_pnpl(one["X"], weights=np.ones(6), **kw)
    assert abs(a.cost - c.cost) <= 1e-12 * c.cost_scale
    assert O.rotation_angle_between(a.R, c.R) < 1e-9


_SC = make_scene(np.random.default_rng(5), 4, 4, n_cams=2)


@pytest.mark.parametrize(
    "kw,exc,pattern",
    [
        ({"camera_index": np.full(4, 2)}, ValueError, r"^camera_index: entries must be in 0\.\.1"),
        (
            {"line_camera_index": np.zeros(3, int)},
            ValueError,
            r"^line_camera_index: expected shape",
        ),
        ({"line_camera_index": np.zeros(4)}, TypeError, r"^line_camera_index: expected integers"),
        ({"lines2d": np.zeros((4, 2, 2))}, ValueError, r"^lines2d: segment 0 has two ends"),
        ({"lines2d": np.full((4, 2, 2), np.nan)}, ValueError, r"^lines2d: contains NaN"),
        ({"lines2d": np.zeros((3, 2, 2))}, ValueError, r"^lines2d: expected 4 segments"),
        ({"points2d": np.zeros((3, 2))}, ValueError, r"^points2d: expected 4 rows"),
        ({"K": K}, ValueError, r"^K: not with rig="),
        ({"rig": "rig"}, TypeError, r"^rig: expected a sospnp.Rig"),
    ],
)
def test_bad_arguments_name_themselves(kw, exc, pattern):
    args = dict(
        points2d=_SC["px"],
        lines2d=_SC["l2"],
        rig=_SC["rig"],
        camera_index=_SC["ci"],
        line_camera_index=_SC["li"],
    )
    args.update(kw)
    points2d, lines2d = args.pop("points2d"), args.pop("lines2d")
    with pytest.raises(exc, match=pattern):
        sospnp.solve_pnpl(_SC["X"], points2d, _SC["L"], lines2d, **args)


@pytest.mark.parametrize(
    "name,value,pattern",
    [
        ("origins", np.zeros((3, 3)), r"^origins: expected 4 rows"),
        ("line_origins", np.zeros((3, 3)), r"^line_origins: expected 4 rows"),
        ("line_axes", np.zeros((4, 2)), r"^line_axes: expected shape \(n, 3\)"),
        ("line_axes", np.zeros((4, 3)), r"^line_axes: column 0 is zero"),
        ("line_normals", np.zeros((4, 3)), r"^line_normals: column 0 is zero"),
        ("line_origins", np.full((4, 3), np.inf), r"^line_origins: contains NaN or infinite"),
        ("bearings", np.full((4, 3), np.nan), r"^bearings: contains NaN or infinite"),
    ],
)
def test_low_level_bad_values_name_themselves(name, value, pattern):
    U, C, N, D, A = rays(_SC)
    args = dict(bearings=U, origins=C, line_normals=N, line_origins=D, line_axes=A)
    args[name] = value
    with pytest.raises(ValueError, match=pattern):
        sospnp.solve_generalized_pnpl(
            _SC["X"],
            args.pop("bearings"),
            args.pop("origins"),
            _SC["L"],
            args.pop("line_normals"),
            args.pop("line_origins"),
            **args,
        )


def test_cli_rig_with_lines(tmp_path):
    """``sospnp solve FILE --rig RIG`` with lines3d: Rig.solve_pnpl's pose (JSON), the counts
    in the text report, --ransac refused, a missing key named."""
    import json
    import subprocess
    import sys

    sc = make_scene(np.random.default_rng(O.stable_seed("rig-cli")), 4, 5, noise_px=0.5)
    rig_file = tmp_path / "rig.json"
    rig_file.write_text(json.dumps(sc["rig"].to_dict()))
    data = {
        "points3d": sc["X"].tolist(), "points2d": sc["px"].tolist(),
        "camera_index": sc["ci"].tolist(), "lines3d": sc["L"].tolist(),
        "lines2d": sc["l2"].tolist(), "line_camera_index": sc["li"].tolist(),
    }  # fmt: skip
    f = tmp_path / "p.json"
    f.write_text(json.dumps(data))

    def cli(*a):
        cmd = [sys.executable, "-m", "sospnp", "solve", str(f), "--rig", str(rig_file), *a]
        return subprocess.run(cmd, capture_output=True, text=True)

    out = cli("--json")
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    res = solve(sc)
    assert got["status"] == res.status == "certified"
    np.testing.assert_allclose(got["R"], res.R, atol=1e-12)
    assert (got["n_lines"], got["n_point_correspondences"]) == (5, 4)
    assert "(4 points, 5 lines)" in cli().stdout.splitlines()[0]
    assert "--ransac takes points only" in cli("--ransac").stderr
    del data["line_camera_index"]
    f.write_text(json.dumps(data))
    assert "line_camera_index" in cli().stderr
