"""The gravity prior (sospnp.GravityPrior, docs/gravity.md) against independent oracles.

The cost with the prior, written here from the formula without sospnp:

    E(R, t) = sum_i |(I - u_i u_i^T)(R X_i + t)|^2 + sum_j sum_k (n_j . (R P_jk + t))^2
              + w_g |R g_w - g_c|^2,

(a) minimised by scipy least squares over (q, t) from many starts: the certified cost equals
that minimum and the lower bound is below it; (b) the share of seeded random scenes certified;
(c) a large weight pins R g_w to g_c; (d) weight 0 is the solve without the prior, bit for bit;
(e) a scene with several exact poses (three points): the prior picks the one that matches it.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import oracles as O
import pytest
from scipy.optimize import least_squares
from test_pnpl import bearings, best_t, depths, make_scene, normals
from test_pnpl import residuals as pnpl_residuals

sospnp = pytest.importorskip("sospnp")

K = O.default_K()


def rotate(v, axis, angle):
    """v rotated by `angle` rad about the unit `axis` (Rodrigues)."""
    a = axis / np.linalg.norm(axis)
    return v * np.cos(angle) + np.cross(a, v) * np.sin(angle) + a * (a @ v) * (1 - np.cos(angle))


def gravity_of(sc, rng, noise_deg, weight):
    """A prior for scene sc: a random world vertical g_w and g_c = R g_w off by noise_deg."""
    gw = rng.normal(size=3)
    gw /= np.linalg.norm(gw)
    gc = sc["R"] @ gw
    axis = np.cross(gc, rng.normal(size=3))
    gc = rotate(gc, axis, np.deg2rad(noise_deg))
    return sospnp.GravityPrior(gw, gc, weight)


def arrays(sc):
    return sc["X"], bearings(sc["px"]), sc["L"], normals(sc["l2"])


def residuals(theta, X, U, L, N, g):
    r = pnpl_residuals(theta, X, U, L, N)
    R = O.quat_to_rotmat(theta[:4])
    return np.concatenate([r, np.sqrt(g.weight) * (R @ g.world - g.camera)])


def energy(R, t, X, U, L, N, g):
    r = residuals(np.concatenate([O.rotmat_to_quat(R), t]), X, U, L, N, g)
    return float(r @ r)


def many_start_min(X, U, L, N, g, seed, n_starts=20, front=False):
    """The least E + E_g found (front: the least found at a local minimum with every depth of
    the points and the lines' points > 0)."""
    rng = np.random.default_rng(seed)
    best = np.inf
    for q0 in rng.normal(size=(n_starts, 4)):
        R0 = O.quat_to_rotmat(q0)
        th0 = np.concatenate([q0 / np.linalg.norm(q0), best_t(R0, X, U, L, N)])
        sol = least_squares(
            residuals,
            th0,
            args=(X, U, L, N, g),
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
            max_nfev=2000,
        )
        R = O.quat_to_rotmat(sol.x[:4])
        if not front or (depths(R, sol.x[4:], X, U, L) > 0).all():
            best = min(best, float(sol.fun @ sol.fun))
    return best


def solve(sc, g, **kw):
    X, U, L, N = arrays(sc)
    if len(L) == 0:
        return sospnp.solve_pnp(X, sc["px"], K, gravity=g, **kw)
    return sospnp.solve_pnpl(X, sc["px"], L, sc["l2"], K, gravity=g, **kw)


def angle(a, b):
    return float(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))


# ---- (a) and (b): many scenes against the many-start oracle ------------------------------------

MIXES = [(n, 0) for n in (3, 4, 5, 6, 8, 12, 20, 50)] + [(0, m) for m in (4, 6, 8, 12, 20)]
MIXES += [(2, 2)]
NOISES = [(0.0, 0.0), (0.5, 0.5), (1.0, 1.0), (2.0, 2.0), (2.0, 0.0), (0.0, 2.0)]
WEIGHTS = (1e-3, 0.1, 10.0, 1e3)  # the points' share of E is ~ 1e-4 .. 1 here
SCENES = [(n, m, px, deg, k) for n, m in MIXES for px, deg in NOISES for k in range(3)]  # 252


def test_many_start_oracle_and_certified_share():
    """Every result's cost is E + E_g at its pose (evaluated here), at the many-start minimum
    (rel 1e-6) when certified, and its lower bound never above that minimum; >= 99.5% of the
    252 scenes (points only n = 3..50, lines only m = 4..20, 2 points + 2 lines; pixel noise
    0-2 px, prior noise 0-2 deg, weights 1e-3..1e3) certify."""
    certified = 0
    for idx, (n, m, px, deg, k) in enumerate(SCENES):
        seed = O.stable_seed("gravity", n, m, px, deg, k)
        rng = np.random.default_rng(seed)
        sc = make_scene(rng, n, m, px)
        g = gravity_of(sc, rng, deg, WEIGHTS[(idx + k) % len(WEIGHTS)])
        res = solve(sc, g)
        X, U, L, N = arrays(sc)
        where = f"n={n} m={m} px={px} deg={deg} k={k} w={g.weight}: {res} {res.certificate}"
        assert res.status != "degenerate", where
        e_here = energy(res.R, res.t, X, U, L, N, g)
        assert abs(e_here - res.cost) <= 1e-9 * res.cost_scale + 1e-9 * res.cost, where
        # the in-front bound is over the poses in front only: not checked against e_min
        certified += O.check_against_minimum(res, many_start_min(X, U, L, N, g, seed), where)
    print(f"certified {certified}/{len(SCENES)}")
    assert certified >= 0.995 * len(SCENES), f"certified {certified}/{len(SCENES)}"


def test_wrong_prior_still_certifies_the_sum():
    """A vertical 30-150 degrees off (a wrong IMU) with weights 1e-2..1e2: the cost is still
    the minimum of E + E_g, certified over all poses (at the many-start minimum) or over the
    poses in front (certificate in_front: at most the least local minimum in front found)."""
    certified = 0
    for s in range(24):
        rng = np.random.default_rng(O.stable_seed("wrong", s))
        n, m = [(6, 0), (0, 6), (3, 3), (4, 0)][s % 4]
        sc = make_scene(rng, n, m, 1.0)
        g = gravity_of(sc, rng, [30, 90, 150][s % 3], [1e-2, 1, 100][(s // 3) % 3])
        res = solve(sc, g)
        X, U, L, N = arrays(sc)
        front = res.certificate == "in_front" or res.status in ("behind_camera", "depth_near_zero")
        e = many_start_min(X, U, L, N, g, s, front=front)
        where = f"s={s} n={n} m={m} w={g.weight}: {res} {res.certificate}"
        tol = 1e-9 * res.cost_scale + 1e-6 * e
        assert res.lower_bound <= e + tol, where
        if res.certified:
            certified += 1
            assert res.cost <= e + tol, where
            assert res.certificate == "in_front" or abs(res.cost - e) <= tol, where
    print(f"certified {certified}/24")
    assert certified >= 20, certified


# ---- (c) a large weight pins the vertical; (d) weight 0 changes nothing -------------------------


@pytest.mark.parametrize("n,m", [(8, 0), (0, 6), (3, 3)])
def test_large_weight_pins_the_vertical(n, m):
    """With weight 1e6 (the points' E ~ 1e-3 here) R g_w = g_c to 1e-4 rad, so the rotation's
    vertical is the prior's: the true vertical within the prior's 2-degree noise, where the
    solve without the prior leaves it farther from g_c."""
    seed = O.stable_seed("pin", n, m)
    rng = np.random.default_rng(seed)
    sc = make_scene(rng, n, m, 1.0)
    g = gravity_of(sc, rng, 2.0, 1e6)
    res = solve(sc, g)
    free = solve(sc, None)
    assert res.certified, res
    assert angle(res.R @ g.world, g.camera) < 1e-4
    assert angle(res.R @ g.world, sc["R"] @ g.world) <= np.deg2rad(2.0) + 1e-4
    assert angle(free.R @ g.world, g.camera) > 100 * angle(res.R @ g.world, g.camera)


@pytest.mark.parametrize("n,m", [(6, 0), (0, 5), (2, 2), (4, 3)])
def test_weight_zero_is_the_solve_without_prior(n, m):
    rng = np.random.default_rng(O.stable_seed("zero", n, m))
    sc = make_scene(rng, n, m, 1.0)
    g = sospnp.GravityPrior(g_w := rng.normal(size=3), sc["R"] @ g_w, 0.0)
    a, b = solve(sc, g), solve(sc, None)
    for f in ("R", "t", "q"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    for f in ("cost", "lower_bound", "status", "iterations", "n_sdps"):
        assert getattr(a, f) == getattr(b, f), f


def test_prior_raises_the_cost_by_its_term():
    """The reported cost is E + E_g at the pose: the prior's term shows (noise 2 deg)."""
    rng = np.random.default_rng(O.stable_seed("term", 1))
    sc = make_scene(rng, 10, 0, 0.5)
    g = gravity_of(sc, rng, 2.0, 1.0)
    res, free = solve(sc, g), solve(sc, None)
    X, U, L, N = arrays(sc)
    e_points = energy(res.R, res.t, X, U, L, N, sospnp.GravityPrior(g.world, g.camera, 0.0))
    e_g = g.weight * float(np.sum((res.R @ g.world - g.camera) ** 2))
    assert e_g > 1e-4 and res.cost > free.cost
    assert res.cost == pytest.approx(e_points + e_g, rel=1e-9)


# ---- (e) the prior picks the pose that matches it -----------------------------------------------


def _ambiguous_p3p():
    """A noise-free three-point scene whose P3P has >= 2 poses in front (all at E = 0)."""
    for s in range(200):
        rng = np.random.default_rng(O.stable_seed("p3p", s))
        sc = make_scene(rng, 3, 0)
        res = sospnp.solve_pnp(sc["X"], sc["px"], K)
        front = [x for x in res.solutions if x.n_positive_depth == 3 and x.cost < 1e-9]
        if len(front) >= 2:
            return sc, res, front
    raise AssertionError("no ambiguous P3P scene in 200 seeds")


def test_prior_picks_the_pose_matching_gravity():
    sc, free, front = _ambiguous_p3p()
    assert free.status == "multiple_minima"
    gw = np.array([0.0, 0.0, 1.0])
    g = sospnp.GravityPrior(gw, sc["R"] @ gw, 1.0)
    res = solve(sc, g)
    assert res.certified and res.status == "certified", res
    assert O.rotation_angle_between(res.R, sc["R"]) < 1e-6
    # the other exact poses of P3P disagree with the vertical: the prior's term separates them
    others = [x for x in front if O.rotation_angle_between(x.R, sc["R"]) > 1e-3]
    assert others and all(angle(x.R @ gw, sc["R"] @ gw) > 1e-3 for x in others)


# ---- degeneracy: the prior fixes two of the six degrees of freedom -------------------------------


def test_two_points_with_prior():
    """Two points and the vertical: not degenerate (without the prior, solve_pnp refuses n = 2);
    noise-free, the true pose has E = 0 and is among the solutions."""
    rng = np.random.default_rng(O.stable_seed("two", 0))
    sc = make_scene(rng, 2, 0)
    g = gravity_of(sc, rng, 0.0, 1.0)
    with pytest.raises(ValueError, match="^points3d: need at least 3 points"):
        sospnp.solve_pnp(sc["X"], sc["px"], K)
    res = solve(sc, g)
    assert res.status in ("certified", "multiple_minima"), res
    assert any(O.rotation_angle_between(s.R, sc["R"]) < 1e-6 for s in res.solutions)
    no_lines = np.zeros((0, 2, 3)), np.zeros((0, 2, 2))
    r2 = sospnp.solve_pnpl(sc["X"], sc["px"], *no_lines, K, gravity=g)
    assert np.array_equal(r2.R, res.R)


def test_collinear_points_with_prior():
    """Points on one line leave the rotation about it free: degenerate without the prior; with
    it solved unless the line is parallel to g_w."""
    rng = np.random.default_rng(O.stable_seed("line", 0))
    R, t = O.quat_to_rotmat(rng.normal(size=4)), np.array([0.1, -0.2, 6.0])
    d = np.array([1.0, 0.3, 0.2])
    X = np.outer(np.linspace(-1, 1, 5), d)
    xc = X @ R.T + t
    px = xc[:, :2] / xc[:, 2:] * K[0, 0] + K[:2, 2]
    gw = np.array([0.0, 0.0, 1.0])
    assert sospnp.solve_pnp(X, px, K).status == "degenerate"
    res = sospnp.solve_pnp(X, px, K, gravity=sospnp.GravityPrior(gw, R @ gw, 1.0))
    assert res.status != "degenerate" and res.cost < 1e-12, res
    assert any(O.rotation_angle_between(s.R, R) < 1e-6 for s in res.solutions)
    g_par = sospnp.GravityPrior(d, R @ d, 1.0)
    assert sospnp.solve_pnp(X, px, K, gravity=g_par).status == "degenerate"


def test_point_and_line_with_prior():
    """One point and one line (four equations) with the vertical (two): not degenerate. Two
    lines alone stay degenerate: their plane equations leave t along n_1 x n_2 free."""
    rng = np.random.default_rng(O.stable_seed("pl", 0))
    sc = make_scene(rng, 1, 1)
    assert solve(sc, None).status == "degenerate"
    res = solve(sc, gravity_of(sc, rng, 0.0, 1.0))
    assert res.status != "degenerate", res
    assert any(O.rotation_angle_between(s.R, sc["R"]) < 1e-6 for s in res.solutions)
    sc2 = make_scene(rng, 0, 2)
    assert solve(sc2, gravity_of(sc2, rng, 0.0, 1.0)).status == "degenerate"


# ---- the argument's rule -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "g,exc,pattern",
    [
        ("up", TypeError, r"^gravity: expected a sospnp.GravityPrior"),
        (sospnp.GravityPrior([0, 0, 0], [0, 0, 1], 1.0), ValueError, r"^gravity: world must not"),
        (sospnp.GravityPrior([0, 0, 1], [0, np.nan, 1], 1.0), ValueError, r"^gravity: camera must"),
        (sospnp.GravityPrior([0, 1], [0, 0, 1], 1.0), ValueError, r"^gravity: world must have"),
        (sospnp.GravityPrior([0, 0, 1], [0, 0, 1], -1.0), ValueError, r"^gravity: weight"),
        (sospnp.GravityPrior([0, 0, 1], [0, 0, 1], np.inf), ValueError, r"^gravity: weight"),
    ],
)
def test_bad_gravity_names_itself(g, exc, pattern):
    sc = make_scene(np.random.default_rng(1), 5, 2)
    with pytest.raises(exc, match=pattern):
        solve(dict(sc, L=np.zeros((0, 2, 3)), l2=np.zeros((0, 2, 2))), g)
    with pytest.raises(exc, match=pattern):
        solve(sc, g)


def test_vectors_of_any_length():
    """world and camera are directions: scaled by any positive factor, the same result."""
    rng = np.random.default_rng(O.stable_seed("scale", 0))
    sc = make_scene(rng, 7, 2, 1.0)
    g = gravity_of(sc, rng, 1.0, 1.0)
    a = solve(sc, g)
    b = solve(sc, sospnp.GravityPrior(1e-3 * g.world, 250.0 * g.camera, g.weight))
    assert O.rotation_angle_between(a.R, b.R) < 1e-9 and b.cost == pytest.approx(a.cost, rel=1e-9)


# ---- the command line: sospnp solve --gravity ----------------------------------------------------


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "sospnp", *args], capture_output=True, text=True, timeout=120
    )


def test_cli_gravity(tmp_path):
    """``solve --gravity WX,WY,WZ:CX,CY,CZ:W`` gives the library's result with that prior (points,
    and points with lines); a bad prior is a usage error naming the flag or the rule."""
    rng = np.random.default_rng(O.stable_seed("cli", 0))
    sc = make_scene(rng, 6, 2, 1.0)
    g = gravity_of(sc, rng, 1.0, 0.5)
    flag = (
        ",".join(map(repr, g.world.tolist()))
        + ":"
        + ",".join(map(repr, g.camera.tolist()))
        + ":0.5"
    )
    points = {"points3d": sc["X"].tolist(), "points2d": sc["px"].tolist(), "K": K.tolist()}
    both = dict(points, lines3d=sc["L"].tolist(), lines2d=sc["l2"].tolist())
    for name, data in (("points", points), ("lines", both)):
        f = tmp_path / f"{name}.json"
        f.write_text(json.dumps(data))
        res = _cli("solve", str(f), "--json", "--gravity", flag)
        assert res.returncode == 0, res.stderr
        out = json.loads(res.stdout)
        ref = solve(sc if name == "lines" else dict(sc, L=np.zeros((0, 2, 3))), g)
        assert out["cost"] == pytest.approx(ref.cost, rel=1e-9) and out["certified"]
        assert np.allclose(out["R"], ref.R, atol=1e-9)
    f = tmp_path / "points.json"
    for bad, says in (("1,2:0,0,1:1", "--gravity"), ("0,0,0:0,0,1:1", "gravity: world")):
        res = _cli("solve", str(f), "--gravity", bad)
        assert res.returncode == 2 and says in res.stderr and "Traceback" not in res.stderr, bad
    res = _cli("solve", str(f), "--ransac", "--gravity", flag)
    assert res.returncode == 2 and "--gravity" in res.stderr
