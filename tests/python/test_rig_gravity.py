"""The gravity prior on a camera rig (Rig.solve, Rig.solve_pnpl, solve_pnpl(rig=),
solve_generalized_pnp(l); docs/gravity.md, "Rigs") against an oracle written here from the
formula, in each camera's own frame and without sospnp:

    E(R, t) = sum_i |(I - b_i b_i^T)(R_k (R X_i + t) + t_k)|^2
              + sum_j sum_e (m_j . (R_k (R P_je + t) + t_k))^2 + w_g |R g_w - g_rig|^2,

b_i = normalize(K^-1 [x_i, 1]) the bearing of point i in its camera k (cam_from_rig (R_k, t_k)),
m_j the unit normal of image line j's plane in its camera, and g_rig the vertical in the RIG
frame (the pose is rig-from-world). (1) scipy least squares over (q, t) from many starts: the
certified cost is that minimum, the lower bound never above it; (2) a strong prior on a noisy
scene brings R g_w closer to g_rig; (3) the prior fixes two degrees of freedom: two points
suffice, one does not; (4) a bad prior raises naming ``gravity``.
"""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from scipy.optimize import least_squares
from test_gravity import rotate
from test_pnpl_rig import make_scene

sospnp = pytest.importorskip("sospnp")

K = O.default_K()
KINV = np.linalg.inv(K)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def camera_data(sc):
    """Per observation its camera's (R_k, t_k) and its camera-frame bearing / plane normal."""
    Rs = np.array([Rk for Rk, _ in sc["poses"]]).reshape(-1, 3, 3)
    ts = np.array([tk for _, tk in sc["poses"]]).reshape(-1, 3)

    def bear(px):
        return _unit(np.column_stack([px, np.ones(len(px))]) @ KINV.T)

    n, m = len(sc["ci"]), len(sc["li"])
    b = bear(sc["px"]) if n else np.zeros((0, 3))
    nl = _unit(np.cross(bear(sc["l2"][:, 0]), bear(sc["l2"][:, 1]))) if m else np.zeros((0, 3))
    return Rs, ts, b, nl


def residuals(theta, sc, cams, g):
    Rs, ts, b, nl = cams
    R, t = O.quat_to_rotmat(theta[:4]), theta[4:]
    ci, li = sc["ci"], sc["li"]
    xc = np.einsum("iab,ib->ia", Rs[ci], sc["X"] @ R.T + t) + ts[ci]
    rp = xc - b * np.sum(b * xc, axis=1, keepdims=True)
    yr = sc["L"] @ R.T + t  # (m, 2, 3), rig frame
    yc = np.einsum("jab,jeb->jea", Rs[li], yr) + ts[li][:, None, :]
    rl = np.einsum("ja,jea->je", nl, yc)
    rg = np.sqrt(g.weight) * (R @ _unit(np.asarray(g.world)) - _unit(np.asarray(g.camera)))
    return np.concatenate([rp.ravel(), rl.ravel(), rg])


def energy(R, t, sc, cams, g):
    r = residuals(np.concatenate([O.rotmat_to_quat(R), t]), sc, cams, g)
    return float(r @ r)


def depths(R, t, sc, cams):
    """Each point's depth along its bearing, each line point's z, in its own camera."""
    Rs, ts, b, _ = cams
    ci, li = sc["ci"], sc["li"]
    xc = np.einsum("iab,ib->ia", Rs[ci], sc["X"] @ R.T + t) + ts[ci]
    yc = np.einsum("jab,jeb->jea", Rs[li], sc["L"] @ R.T + t) + ts[li][:, None, :]
    return np.concatenate([np.sum(b * xc, axis=1), yc[..., 2].ravel()])


def many_start_min(sc, cams, g, seed, n_starts=16):
    """(least E + E_g found, least found at a local minimum with every depth > 0)."""
    rng = np.random.default_rng(seed)
    best = best_front = np.inf
    for q0 in rng.normal(size=(n_starts, 4)):
        th0 = np.concatenate([_unit(q0), rng.normal(scale=0.5, size=3) + sc["t"]])
        sol = least_squares(
            residuals, th0, args=(sc, cams, g), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
            max_nfev=3000,
        )  # fmt: skip
        e = float(sol.fun @ sol.fun)
        best = min(best, e)
        if (depths(O.quat_to_rotmat(sol.x[:4]), sol.x[4:], sc, cams) > 0).all():
            best_front = min(best_front, e)
    return best, best_front


def prior_of(sc, rng, noise_deg, weight):
    """A random world vertical g_w and g_rig = R g_w (rig frame) off by noise_deg."""
    gw = _unit(rng.normal(size=3))
    g = sc["R"] @ gw
    g = rotate(g, np.cross(g, rng.normal(size=3)), np.deg2rad(noise_deg))
    return sospnp.GravityPrior(gw, g, weight)


def solve(sc, g, **kw):
    if len(sc["li"]) == 0:
        return sc["rig"].solve(sc["X"], sc["px"], sc["ci"], gravity=g, **kw)
    return sc["rig"].solve_pnpl(
        sc["X"], sc["px"], sc["ci"], sc["L"], sc["l2"], sc["li"], gravity=g, **kw
    )


def angle(a, b):
    return float(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


# ---- (1) the many-start oracle -------------------------------------------------------------------

MIXES = [(4, 0), (6, 0), (12, 0), (0, 4), (0, 6), (2, 2), (3, 3), (6, 6)]
WEIGHTS = (1e-3, 0.1, 10.0, 1e3)  # the points' share of E is ~ 1e-4 .. 1e-2 here
SCENES = [(n, m, px, k) for n, m in MIXES for px in (0.5, 2.0) for k in range(4)]  # 64


def test_many_start_oracle_on_rigs():
    """On 64 seeded rigs of 2-3 cameras (points only, lines only, both; 0.5-2 px, prior 0-2 deg
    off, weights 1e-3..1e3): the cost is E + E_g at the pose (evaluated here in each camera's
    frame); the lower bound is never above the many-start minimum (the least found in front for
    the in-front certificate); a certified cost is that minimum; >= 95% certify."""
    certified = 0
    for idx, (n, m, px, k) in enumerate(SCENES):
        seed = O.stable_seed("rig-gravity", n, m, px, k)
        rng = np.random.default_rng(seed)
        sc = make_scene(rng, n, m, n_cams=2 + k % 2, noise_px=px)
        g = prior_of(sc, rng, [0.0, 1.0, 2.0][idx % 3], WEIGHTS[(idx + k) % len(WEIGHTS)])
        res = solve(sc, g)
        cams = camera_data(sc)
        where = f"n={n} m={m} px={px} k={k} w={g.weight}: {res} {res.certificate}"
        assert res.status != "degenerate", where
        assert abs(energy(res.R, res.t, sc, cams, g) - res.cost) <= 1e-9 * res.cost_scale, where
        e_min, e_front = many_start_min(sc, cams, g, seed)
        certified += O.check_against_minimum(res, e_min, where, e_front)
    print(f"certified {certified}/{len(SCENES)}")
    assert certified >= 0.95 * len(SCENES), f"certified {certified}/{len(SCENES)}"


# ---- (2) a strong prior pulls the vertical ----------------------------------------------------


@pytest.mark.parametrize("n,m", [(8, 0), (0, 6), (4, 4)])
def test_strong_prior_brings_the_vertical_closer(n, m):
    """3 px noise, a prior 0.2 deg off with weight 1e4 (the points' E ~ 1e-2): R g_w is within
    1e-3 rad of g_rig, at least 10x closer than without the prior, and the rotation's vertical
    is within the prior's noise of the true one."""
    rng = np.random.default_rng(O.stable_seed("rig-pull", n, m))
    sc = make_scene(rng, n, m, n_cams=3, noise_px=3.0)
    g = prior_of(sc, rng, 0.2, 1e4)
    res, free = solve(sc, g), solve(sc, None)
    assert res.certified and free.certified, (res, free)
    a, a_free = angle(res.R @ g.world, g.camera), angle(free.R @ g.world, g.camera)
    assert a < 1e-3 and a_free > 10 * a, (a, a_free)
    assert angle(res.R @ g.world, sc["R"] @ g.world) <= np.deg2rad(0.2) + 1e-3


@pytest.mark.parametrize("n,m", [(6, 0), (0, 5), (3, 3)])
def test_weight_zero_is_the_solve_without_prior(n, m):
    rng = np.random.default_rng(O.stable_seed("rig-zero", n, m))
    sc = make_scene(rng, n, m, n_cams=3, noise_px=1.0)
    a, b = solve(sc, sospnp.GravityPrior([0, 0, 1], [0, 1, 0], 0.0)), solve(sc, None)
    for f in ("R", "t", "q"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    for f in ("cost", "lower_bound", "status", "iterations", "n_sdps"):
        assert getattr(a, f) == getattr(b, f), f


def test_one_camera_rig_is_the_central_prior():
    """A rig of one camera at the identity with a prior: solve_pnp's / solve_pnpl's result with
    the same prior (the prior's camera vector is the rig's, the camera's here)."""
    rng = np.random.default_rng(O.stable_seed("rig-central-prior"))
    for n, m in [(6, 0), (3, 3)]:
        sc = make_scene(rng, n, m, n_cams=1, spread=0.0, turn=0.0, noise_px=1.0)
        g = prior_of(sc, rng, 1.0, 1.0)
        r = solve(sc, g)
        if m == 0:
            c = sospnp.solve_pnp(sc["X"], sc["px"], K, gravity=g)
        else:
            c = sospnp.solve_pnpl(sc["X"], sc["px"], sc["L"], sc["l2"], K, gravity=g)
        assert r.status == c.status and r.certified
        np.testing.assert_allclose(r.R, c.R, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.t, c.t, rtol=0, atol=1e-12)
        assert abs(r.cost - c.cost) <= 1e-12 * max(c.cost_scale, 1.0)


def test_gravity_prior_of_a_camera_reading():
    """Rig.gravity_prior turns camera k's reading g_k into the rig frame (R_k^T g_k): with a
    strong weight the solved pose puts g_w at g_k in camera k, R_k R g_w = g_k."""
    rng = np.random.default_rng(O.stable_seed("rig-reading"))
    sc = make_scene(rng, 6, 3, n_cams=3, noise_px=1.0)
    gw = np.array([0.0, 0.0, -9.81])
    Rk = sc["poses"][2][0]
    g_k = Rk @ sc["R"] @ gw * 1.01  # the reading, any length
    g = sc["rig"].gravity_prior(gw, g_k, 1e6, camera_index=2)
    np.testing.assert_allclose(g.camera, Rk.T @ _unit(g_k), atol=1e-15)
    res = solve(sc, g)
    assert res.certified and angle(Rk @ res.R @ gw, g_k) < 1e-5
    with pytest.raises(ValueError, match="^camera_index: must be in 0..2"):
        sc["rig"].gravity_prior(gw, g_k, 1.0, camera_index=3)
    with pytest.raises(ValueError, match="^gravity: camera must not be zero"):
        sc["rig"].gravity_prior(gw, [0, 0, 0], 1.0)


# ---- (3) degeneracy: the prior fixes two of the six degrees of freedom --------------------------


def test_two_points_with_prior_one_without():
    """Two points seen by two cameras and the vertical: solved (noise-free: the true pose at
    E = 0 among the solutions), by Rig.solve, Rig.solve_pnpl and the rays' entry alike; without
    the prior Rig.solve refuses two points; one point with the prior: refused by Rig.solve,
    degenerate by Rig.solve_pnpl (as solve_pnp and solve_pnpl)."""
    for s in range(4):
        rng, sc = _two_cameras("rig-two", s, 2, 0, lambda sc: sc["ci"][0] != sc["ci"][1])
        g = prior_of(sc, rng, 0.0, 1.0)
        res = solve(sc, g)
        assert res.status in ("certified", "multiple_minima"), res
        assert res.cost < 1e-12 * res.cost_scale + 1e-20
        assert any(O.rotation_angle_between(x.R, sc["R"]) < 1e-6 for x in res.solutions), s
        no_lines = np.zeros((0, 2, 3)), np.zeros((0, 2, 2)), np.zeros(0, np.int32)
        r2 = sc["rig"].solve_pnpl(sc["X"], sc["px"], sc["ci"], *no_lines, gravity=g)
        assert np.array_equal(r2.R, res.R) and r2.cost == res.cost
        with pytest.raises(ValueError, match="^points3d: need at least 3 points"):
            sc["rig"].solve(sc["X"], sc["px"], sc["ci"])
        with pytest.raises(ValueError, match="^points3d: need at least 2 points"):
            sc["rig"].solve(sc["X"][:1], sc["px"][:1], sc["ci"][:1], gravity=g)
        one = sc["rig"].solve_pnpl(sc["X"][:1], sc["px"][:1], sc["ci"][:1], *no_lines, gravity=g)
        assert one.status == "degenerate"


def test_point_and_line_on_two_cameras_with_prior():
    """A point in one camera and a line in another (four equations) with the vertical: solved;
    without the prior degenerate (two blocks)."""
    rng, sc = _two_cameras("rig-pl", 0, 1, 1, lambda sc: sc["ci"][0] != sc["li"][0])
    assert solve(sc, None).status == "degenerate"
    res = solve(sc, prior_of(sc, rng, 0.0, 1.0))
    assert res.status != "degenerate", res
    assert any(O.rotation_angle_between(x.R, sc["R"]) < 1e-6 for x in res.solutions)


def _two_cameras(tag, s, n, m, ok):
    """The first seeded scene of two cameras with ok(scene) (its observations in both)."""
    for k in range(100):
        rng = np.random.default_rng(O.stable_seed(tag, s, k))
        sc = make_scene(rng, n, m, n_cams=2)
        if ok(sc):
            return rng, sc
    raise AssertionError(f"no scene in 100 seeds ({tag})")


def _reproject(sc):
    """The pixels of sc's points and lines in the cameras sc["ci"], sc["li"] name."""
    rig, R, t = sc["rig"], sc["R"], sc["t"]
    px = rig.project(sc["X"], sc["ci"], R, t)
    L = sc["L"]
    l2 = np.stack([rig.project(L[:, e], sc["li"], R, t) for e in (0, 1)], axis=1)
    return dict(sc, px=px, l2=l2)


def test_collinear_points_on_a_rig_with_prior():
    """Points on one line (seen by two cameras) leave the rotation about it free: degenerate
    without the prior, solved with it unless the line is parallel to g_w."""
    rng = np.random.default_rng(O.stable_seed("rig-line"))
    sc = make_scene(rng, 5, 0, n_cams=2, turn=0.0)  # both cameras look along the rig's z
    d = np.array([1.0, 0.3, 0.2])
    X = sc["X"][0] + np.outer(np.linspace(-1, 1, 5), d)
    sc = _reproject(dict(sc, X=X, ci=np.array([0, 1, 0, 1, 0])))
    assert solve(sc, None).status == "degenerate"
    gw = np.array([0.0, 0.0, 1.0])
    res = solve(sc, sospnp.GravityPrior(gw, sc["R"] @ gw, 1.0))
    assert res.status != "degenerate" and res.cost < 1e-12, res
    assert any(O.rotation_angle_between(x.R, sc["R"]) < 1e-6 for x in res.solutions)
    assert solve(sc, sospnp.GravityPrior(d, sc["R"] @ d, 1.0)).status == "degenerate"


# ---- (4) the argument's rule, on every rig entry -----------------------------------------------

_SC = make_scene(np.random.default_rng(7), 5, 3, n_cams=2)
_ARR = dict(
    U=np.tile([0.0, 0.0, 1.0], (5, 1)), C=np.zeros((5, 3)), N=np.tile([0.0, 1.0, 0.0], (3, 1))
)
ENTRIES = {
    "Rig.solve": lambda g, **kw: _SC["rig"].solve(_SC["X"], _SC["px"], _SC["ci"], gravity=g, **kw),
    "Rig.solve_pnpl": lambda g: solve(_SC, g),
    "solve_pnpl(rig=)": lambda g: sospnp.solve_pnpl(
        _SC["X"],
        _SC["px"],
        _SC["L"],
        _SC["l2"],
        rig=_SC["rig"],
        camera_index=_SC["ci"],
        line_camera_index=_SC["li"],
        gravity=g,
    ),  # fmt: skip
    "solve_generalized_pnp": lambda g: sospnp.solve_generalized_pnp(
        _SC["X"], _ARR["U"], _ARR["C"], gravity=g
    ),
    "solve_generalized_pnpl": lambda g: sospnp.solve_generalized_pnpl(
        _SC["X"], _ARR["U"], _ARR["C"], _SC["L"], _ARR["N"], np.zeros((3, 3)), gravity=g
    ),
}
BAD = [
    ("up", TypeError, r"^gravity: expected a sospnp.GravityPrior"),
    (sospnp.GravityPrior([0, 0, 0], [0, 0, 1], 1.0), ValueError, r"^gravity: world must not"),
    (sospnp.GravityPrior([0, 0, 1], [0, np.nan, 1], 1.0), ValueError, r"^gravity: camera must"),
    (sospnp.GravityPrior([0, 1], [0, 0, 1], 1.0), ValueError, r"^gravity: world must have"),
    (sospnp.GravityPrior([0, 0, 1], [0, 0, 1], -1.0), ValueError, r"^gravity: weight"),
    (sospnp.GravityPrior([0, 0, 1], [0, 0, 1], np.inf), ValueError, r"^gravity: weight"),
]


@pytest.mark.parametrize("entry", sorted(ENTRIES))
@pytest.mark.parametrize("g,exc,pattern", BAD)
def test_bad_gravity_names_itself(entry, g, exc, pattern):
    with pytest.raises(exc, match=pattern):
        ENTRIES[entry](g)


def test_gravity_not_with_refine():
    g = sospnp.GravityPrior([0, 0, 1], [0, 0, 1], 1.0)
    with pytest.raises(ValueError, match=r"^gravity: not with refine='lm'"):
        ENTRIES["Rig.solve"](g, refine="lm")


# ---- the command line: sospnp solve --rig --gravity ------------------------------------------


def test_cli_rig_gravity(tmp_path):
    """``solve FILE --rig RIGFILE --gravity ...`` gives Rig.solve's / Rig.solve_pnpl's result with
    that prior (points, and points with lines); with --ransac a usage error naming --gravity."""
    import json
    import subprocess
    import sys

    sc = make_scene(np.random.default_rng(O.stable_seed("rig-cli-gravity")), 6, 3, noise_px=1.0)
    g = prior_of(sc, np.random.default_rng(1), 1.0, 0.5)
    flag = ":".join([",".join(map(repr, v.tolist())) for v in (g.world, g.camera)] + ["0.5"])
    rig_file = tmp_path / "rig.json"
    rig_file.write_text(json.dumps(sc["rig"].to_dict()))
    points = {k: sc[v].tolist() for k, v in (("points3d", "X"), ("points2d", "px"))}
    points["camera_index"] = sc["ci"].tolist()
    both = dict(points, lines3d=sc["L"].tolist(), lines2d=sc["l2"].tolist())
    both["line_camera_index"] = sc["li"].tolist()
    for name, data, ref in (
        ("points", points, solve(dict(sc, li=sc["li"][:0]), g)),
        ("both", both, solve(sc, g)),
    ):
        f = tmp_path / f"{name}.json"
        f.write_text(json.dumps(data))
        cmd = [sys.executable, "-m", "sospnp", "solve", str(f), "--rig", str(rig_file)]
        out = subprocess.run([*cmd, "--json", "--gravity", flag], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        got = json.loads(out.stdout)
        assert got["certified"] and got["cost"] == pytest.approx(ref.cost, rel=1e-9)
        np.testing.assert_allclose(got["R"], ref.R, atol=1e-9)
        assert ref.cost > solve(sc if name == "both" else dict(sc, li=sc["li"][:0]), None).cost
    bad = subprocess.run([*cmd, "--ransac", "--gravity", flag], capture_output=True, text=True)
    assert bad.returncode == 2 and "--gravity" in bad.stderr
