"""Multi-camera rigs (generalized PnP): against an independent many-start minimum of the rig cost
(numpy, vectorised Levenberg-Marquardt over (R, t) from random rotations), solve_pnp when all
origins coincide, gP3P on noise-free triples, PoseLib's generalized estimator on rigs with
outliers, LM refinement, batch, the rig file of the CLI, and argument checking."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sospnp
from sospnp.rig import Rig

F = 800.0


def _rot(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def make_rig(rng, n, noise_px=1.0, random_share=0.0, n_cams=None, outliers=0.0):
    """2-4 pinhole cameras (f = 800) within a 1 m cube, yawed up to +-60 deg; points 4-10 m in
    front of a random camera; pixel noise; a share of random rays (in the bearings only) and of
    gross pixel outliers (in the pixels only)."""
    n_cams = int(rng.integers(2, 5)) if n_cams is None else n_cams
    cam_from_rig = []
    for _ in range(n_cams):
        R = _rot_y(rng.uniform(-np.pi / 3, np.pi / 3))
        c = rng.uniform(-0.5, 0.5, 3)
        cam_from_rig.append((R, -R @ c))
    R = _rot(rng.standard_normal(4))
    t = rng.standard_normal(3)
    cam = np.concatenate([np.arange(min(n, n_cams)), rng.integers(0, n_cams, max(n - n_cams, 0))])
    X, px, U, C = [], [], [], []
    is_out = rng.uniform(size=n) < outliers
    for i in range(n):
        Rc, tc = cam_from_rig[cam[i]]
        z = rng.uniform(4, 10)
        xc = np.array([rng.uniform(-0.5, 0.5) * z, rng.uniform(-0.5, 0.5) * z, z])
        xr = Rc.T @ (xc - tc)
        X.append(R.T @ (xr - t))
        p = F * xc[:2] / xc[2] + noise_px * rng.standard_normal(2)
        if is_out[i]:
            p = rng.uniform(-400, 400, 2)
        px.append(p)
        u = np.array([p[0] / F, p[1] / F, 1.0])
        if rng.uniform() < random_share:
            u = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 1.0])
        U.append(Rc.T @ (u / np.linalg.norm(u)))
        C.append(-Rc.T @ tc)
    cams = [sospnp.Camera("pinhole", fx=F, fy=F, cx=0.0, cy=0.0)] * n_cams
    return dict(
        X=np.array(X),
        U=np.array(U),
        C=np.array(C),
        px=np.array(px),
        cam=cam,
        R=R,
        t=t,
        rig=Rig(cams, cam_from_rig),
        outlier=is_out,
    )


# ---- the oracle: many-start LM on the rig cost, vectorised over the starts ---------------------


def _skew(v):
    z = np.zeros(v.shape[:-1])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], -1),
            np.stack([v[..., 2], z, -v[..., 0]], -1),
            np.stack([-v[..., 1], v[..., 0], z], -1),
        ],
        -2,
    )


def _expm(w):
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    W = _skew(w)
    ths = np.where(th < 1e-12, 1.0, th)
    a = np.where(th < 1e-12, 1.0, np.sin(ths) / ths)
    b = np.where(th < 1e-12, 0.5, (1 - np.cos(ths)) / ths**2)
    return np.eye(3) + a * W + b * W @ W


def rig_cost_min(X, U, C, rng, starts=24, iters=60, extra=()):
    """min over (R, t) of sum |(I - u u^T)(R X + t - c)|^2 from `starts` random rotations (and
    the rotations in `extra`), by Levenberg-Marquardt on all starts at once."""
    u = U / np.linalg.norm(U, axis=1, keepdims=True)
    Q = np.eye(3) - u[:, :, None] * u[:, None, :]  # (n, 3, 3)
    Rs = [_rot(q) for q in rng.standard_normal((starts, 4))] + list(extra)
    R = np.array(Rs)  # (S, 3, 3)
    Qs_inv = np.linalg.inv(Q.sum(0))

    def best_t(R):
        RX = np.einsum("sab,nb->sna", R, X)
        return np.einsum("ab,sb->sa", Qs_inv, np.einsum("nab,snb->sa", Q, C[None] - RX))

    def cost(R, t):
        r = np.einsum("nab,snb->sna", Q, np.einsum("sab,nb->sna", R, X) + t[:, None] - C[None])
        return (r**2).sum((1, 2))

    t = best_t(R)
    f = cost(R, t)
    lam = np.full(len(R), 1e-3)
    for _ in range(iters):
        RX = np.einsum("sab,nb->sna", R, X)
        r = np.einsum("nab,snb->sna", Q, RX + t[:, None] - C[None])  # (S, n, 3)
        Jw = -np.einsum("nab,snbc->snac", Q, _skew(RX))  # (S, n, 3, 3)
        J = np.concatenate([Jw, np.broadcast_to(Q, Jw.shape)], -1)  # (S, n, 3, 6)
        H = np.einsum("snai,snaj->sij", J, J)
        g = np.einsum("snai,sna->si", J, r)
        for _ in range(8):
            dH = np.maximum(np.diagonal(H, 0, 1, 2), 1e-12)[:, None]
            A = H + lam[:, None, None] * np.eye(6) * dH
            d = -np.linalg.solve(A, g[..., None])[..., 0]
            Rn = _expm(d[:, :3]) @ R
            tn = t + d[:, 3:]
            fn = cost(Rn, tn)
            ok = fn <= f
            R = np.where(ok[:, None, None], Rn, R)
            t = np.where(ok[:, None], tn, t)
            f = np.where(ok, fn, f)
            lam = np.where(ok, np.maximum(lam * 0.3, 1e-12), lam * 10)
            if ok.all():
                break
    return float(f.min())


# ---- tests ---------------------------------------------------------------------------------


def test_against_many_start_minimum():
    rng = np.random.default_rng(11)
    n_rigs, certified, reached, bound_ok, behind = 100, 0, 0, 0, 0
    worst_bound = -np.inf
    for k in range(n_rigs):
        n = int(rng.integers(10, 51))
        s = make_rig(
            rng,
            n,
            noise_px=rng.uniform(0, 10),
            random_share=rng.uniform(0.2, 0.5) if k % 4 == 0 else 0.0,
        )
        res = sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"])
        fmin = rig_cost_min(s["X"], s["U"], s["C"], rng, extra=[s["R"], res.R])
        tol = 1e-6 * fmin + 1e-9 * res.cost_scale
        certified += res.certified
        if getattr(res, "certificate", None) == "in_front" or res.status in (
            "behind_camera",
            "depth_near_zero",
        ):
            # global minimum behind the cameras (random rays): the pose and its proof are over
            # the poses with every point in front, at or above the unconstrained minimum
            behind += 1
            assert res.cost >= fmin - tol and res.lower_bound <= res.cost + tol
            reached += 1
            bound_ok += 1
            continue
        reached += res.cost <= fmin + tol
        bound_ok += res.lower_bound <= fmin + 1e-9 * fmin + 1e-12 * res.cost_scale
        worst_bound = max(worst_bound, (res.lower_bound - fmin) / fmin)
    print(
        f"\n{n_rigs} rigs: certified {certified} ({100 * certified / n_rigs:.1f}%), {behind} "
        f"with the global minimum behind the cameras, global "
        f"minimum reached {reached}, bound <= minimum {bound_ok}, worst (bound - min)/min "
        f"{worst_bound:.2e}"
    )
    assert reached == n_rigs
    assert bound_ok == n_rigs
    assert certified >= 0.97 * n_rigs


def test_bound_can_fail():
    """Control: the check above flags a 'bound' above the minimum (it would fail a wrong sign)."""
    rng = np.random.default_rng(12)
    s = make_rig(rng, 20, noise_px=2.0)
    res = sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"])
    fmin = rig_cost_min(s["X"], s["U"], s["C"], rng, extra=[s["R"]])
    assert res.certified and abs(res.cost - fmin) <= 1e-6 * fmin
    fake = res.cost + 10 * res.gap + 1e-3 * fmin
    assert not fake <= fmin + 1e-9 * fmin + 1e-12 * res.cost_scale


@pytest.mark.parametrize("centre", [np.zeros(3), np.array([0.3, -0.2, 0.7])])
def test_central_equivalence(centre):
    rng = np.random.default_rng(13)
    for k in range(40):
        n = 4 + k % 15
        s = make_rig(rng, n, noise_px=2.0, n_cams=1)
        C = np.tile(centre, (n, 1))
        a = sospnp.solve_pnp(s["X"], bearings=s["U"])
        b = sospnp.solve_generalized_pnp(s["X"], s["U"], C)
        assert (a.status, a.certified) == (b.status, b.certified)
        np.testing.assert_allclose(b.R, a.R, atol=1e-12)
        np.testing.assert_allclose(b.t, a.t + centre, atol=1e-12 * (1 + np.linalg.norm(a.t)))
        assert b.cost == pytest.approx(a.cost, rel=1e-12, abs=1e-15 * a.cost_scale)
        assert b.lower_bound == pytest.approx(a.lower_bound, rel=1e-12, abs=1e-15 * a.cost_scale)


def test_gp3p_exact_on_noise_free_triples():
    rng = np.random.default_rng(14)
    found = 0
    for _ in range(300):
        s = make_rig(rng, 3, noise_px=0.0, n_cams=3)
        sols = sospnp.rig.gp3p(s["X"], s["U"], s["C"])
        assert 1 <= len(sols) <= 8
        for R, t in sols:
            x = s["X"] @ R.T + t - s["C"]
            along = np.einsum("ij,ij->i", x, s["U"])
            assert (along > 0).all()
            res = np.linalg.norm(x - along[:, None] * s["U"], axis=1) / np.linalg.norm(x, axis=1)
            assert res.max() < 1e-8
        found += any(np.abs(R - s["R"]).max() < 1e-7 for R, _ in sols)
    assert found >= 298


def test_degenerate_inputs():
    rng = np.random.default_rng(15)
    s = make_rig(rng, 10)
    par = np.tile(s["U"][0], (10, 1))
    assert sospnp.solve_generalized_pnp(s["X"], par, s["C"]).status == "degenerate"
    line = s["X"][0] + np.outer(np.arange(10) * 0.5, [0.2, 0.3, 1.0])
    assert sospnp.solve_generalized_pnp(line, s["U"], s["C"]).status == "degenerate"
    with pytest.raises(ValueError, match="points3d"):
        sospnp.solve_generalized_pnp(s["X"][:2], s["U"][:2], s["C"][:2])
    with pytest.raises(ValueError, match="origins"):
        sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"][:9])
    with pytest.raises(ValueError, match="origins"):
        sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"][:, :2])
    bad = s["C"].copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="origins"):
        sospnp.solve_generalized_pnp(s["X"], s["U"], bad)
    with pytest.raises(TypeError, match="bearings"):
        sospnp.solve_generalized_pnp(s["X"], s["U"].astype(str), s["C"])
    with pytest.raises(ValueError, match="method"):
        sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"], method="nope")
    with pytest.raises(ValueError, match="weights"):
        sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"], weights=-np.ones(10))
    zero = s["U"].copy()
    zero[2] = 0
    with pytest.raises(ValueError, match="bearings"):
        sospnp.solve_generalized_pnp(s["X"], zero, s["C"])


def test_rig_pixels_entry_point():
    rng = np.random.default_rng(16)
    s = make_rig(rng, 30, noise_px=1.0)
    rig = s["rig"]
    C, U = rig.rays(s["px"], s["cam"])
    np.testing.assert_allclose(C, s["C"], atol=1e-12)
    res = rig.solve(s["X"], s["px"], s["cam"])
    ref = sospnp.solve_generalized_pnp(s["X"], U, C)
    np.testing.assert_allclose(res.R, ref.R, atol=1e-12)
    assert res.certified
    ang = np.degrees(np.arccos(np.clip((np.trace(res.R.T @ s["R"]) - 1) / 2, -1, 1)))
    assert ang < 1.0
    proj = rig.project(s["X"], s["cam"], s["R"], s["t"])
    assert np.abs(proj - s["px"]).max() < 10  # 1 px noise
    with pytest.raises(ValueError, match="camera_index"):
        rig.solve(s["X"], s["px"], np.full(30, 7))
    with pytest.raises(TypeError, match="camera_index"):
        rig.solve(s["X"], s["px"], s["cam"].astype(float))
    with pytest.raises(ValueError, match="cam_from_rig"):
        Rig(rig.cameras, rig.cam_from_rig[:1])
    with pytest.raises(ValueError, match="rotation"):
        Rig(rig.cameras[:1], [(2 * np.eye(3), np.zeros(3))])


def test_single_camera_rig_equals_central():
    rng = np.random.default_rng(17)
    s = make_rig(rng, 20, noise_px=1.0, n_cams=1)
    cam = sospnp.Camera("pinhole", fx=F, fy=F, cx=0.0, cy=0.0)
    Rc, tc = s["rig"].cam_from_rig[0]
    rig = Rig([cam])  # identity cam_from_rig: the rig frame is the camera frame
    a = sospnp.solve_pnp(s["X"], s["px"], camera=cam, refine="lm")
    b = rig.solve(s["X"], s["px"], np.zeros(20, int), refine="lm")
    np.testing.assert_allclose(b.R, a.R, atol=1e-9)
    np.testing.assert_allclose(b.t, a.t, atol=1e-9)
    assert b.reprojection_rms == pytest.approx(a.reprojection_rms, rel=1e-9)
    np.testing.assert_allclose(b.covariance(1.0), a.covariance(1.0), rtol=1e-6, atol=1e-14)


def test_refine_lowers_reprojection_error():
    rng = np.random.default_rng(18)
    s = make_rig(rng, 40, noise_px=2.0)
    rig = s["rig"]
    hub = rig.solve(s["X"], s["px"], s["cam"], refine="lm", loss="huber", loss_scale=3.0)
    assert hub.reprojection_rms <= hub.initial_rms
    res = rig.solve(s["X"], s["px"], s["cam"], refine="lm")  # least squares: RMS minimal
    assert res.reprojection_rms <= res.initial_rms
    # LM's optimum: the gradient of the reprojection cost is zero (perturbing the pose raises it).
    base = rig.reprojection_rms(s["X"], s["px"], s["cam"], res.R, res.t)
    for d in np.eye(6) * 1e-5:
        R = _expm(d[:3]) @ res.R
        assert rig.reprojection_rms(s["X"], s["px"], s["cam"], R, res.t + d[3:]) >= base - 1e-9
    cov = res.covariance(2.0)
    assert cov.shape == (6, 6) and np.all(np.linalg.eigvalsh(cov) > 0)


def test_ransac_against_poselib():
    poselib = pytest.importorskip("poselib")
    rng = np.random.default_rng(19)
    agree_inliers, agree_pose, truth_ok, trials = 0, 0, 0, 20
    for k in range(trials):
        s = make_rig(rng, 80, noise_px=1.0, outliers=0.3, n_cams=3)
        rig = s["rig"]
        ours = sospnp.estimate_generalized_pose_ransac(
            s["X"], s["px"], s["cam"], rig, threshold_px=4.0, seed=k
        )
        p2d = [s["px"][s["cam"] == j] for j in range(3)]
        p3d = [s["X"][s["cam"] == j] for j in range(3)]
        ext = []
        for Rc, tc in rig.cam_from_rig:
            p = poselib.CameraPose()
            p.R, p.t = Rc, tc
            ext.append(p)
        cams = [{"model": "PINHOLE", "width": 800, "height": 800, "params": [F, F, 0.0, 0.0]}] * 3
        pose, info = poselib.estimate_generalized_absolute_pose(
            p2d, p3d, ext, cams, {"max_reproj_error": 4.0}, {}
        )
        theirs = np.zeros(80, bool)
        for j in range(3):
            theirs[np.flatnonzero(s["cam"] == j)] = np.asarray(info["inliers"][j], bool)
        assert ours.success and ours.certified
        agree_inliers += (ours.inliers != theirs).sum() <= 2
        ang = np.degrees(np.arccos(np.clip((np.trace(ours.R.T @ pose.R) - 1) / 2, -1, 1)))
        dt = np.linalg.norm(ours.t - pose.t)
        agree_pose += ang < 0.1 and dt < 0.01 * np.linalg.norm(pose.t) + 0.01
        truth_ok += (ours.inliers != ~s["outlier"]).sum() <= 3
    assert agree_inliers == trials
    assert agree_pose == trials
    assert truth_ok == trials


def test_ransac_arguments():
    rng = np.random.default_rng(20)
    s = make_rig(rng, 20)
    with pytest.raises(ValueError, match="threshold_px"):
        sospnp.estimate_generalized_pose_ransac(
            s["X"], s["px"], s["cam"], s["rig"], threshold_px=-1
        )
    with pytest.raises(TypeError, match="rig"):
        sospnp.estimate_generalized_pose_ransac(s["X"], s["px"], s["cam"], "rig")
    with pytest.raises(ValueError, match="points2d"):
        sospnp.estimate_generalized_pose_ransac(s["X"], s["px"][:5], s["cam"], s["rig"])


def test_batch_equals_single():
    rng = np.random.default_rng(21)
    scenes = [make_rig(rng, int(rng.integers(6, 30)), noise_px=2.0) for _ in range(12)]
    X = np.concatenate([s["X"] for s in scenes])
    U = np.concatenate([s["U"] for s in scenes])
    C = np.concatenate([s["C"] for s in scenes])
    offsets = np.concatenate([[0], np.cumsum([len(s["X"]) for s in scenes])])
    # a bad problem in the middle: 2 points only
    b = sospnp.solve_generalized_pnp_batch(X, U, C, offsets, num_threads=2)
    for i, s in enumerate(scenes):
        r = sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"])
        np.testing.assert_allclose(b.R[i], r.R, atol=1e-12)
        assert b.certified[i] == r.certified
    bad = np.array([0, 2, len(X)])
    out = sospnp.solve_generalized_pnp_batch(X, U, C, bad)
    assert out.status_names[0] == "invalid_input"


def test_rig_file_roundtrip_and_cli(tmp_path, capsys):
    rng = np.random.default_rng(22)
    s = make_rig(rng, 25, noise_px=1.0)
    rig = s["rig"]
    d = rig.to_dict()
    again = Rig.from_dict(json.loads(json.dumps(d)))
    np.testing.assert_allclose(again.centres, rig.centres, atol=1e-12)
    (tmp_path / "rig.json").write_text(json.dumps(d))
    problem = {
        "points3d": s["X"].tolist(),
        "points2d": s["px"].tolist(),
        "camera_index": s["cam"].tolist(),
    }
    (tmp_path / "obs.json").write_text(json.dumps(problem))
    from sospnp.cli import main

    assert (
        main(["solve", str(tmp_path / "obs.json"), "--rig", str(tmp_path / "rig.json"), "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    ref = rig.solve(s["X"], s["px"], s["cam"])
    np.testing.assert_allclose(out["R"], ref.R, atol=1e-12)
    assert out["certified"] == ref.certified
    with pytest.raises(ValueError, match="cam_from_rig"):
        Rig.from_dict(
            {
                "cameras": [
                    {
                        "model": "pinhole",
                        "fx": 1,
                        "fy": 1,
                        "cam_from_rig": {"R": np.eye(3).tolist(), "q": [1, 0, 0, 0]},
                    }
                ]
            }
        )


def test_in_front_proofs_against_constrained_oracle():
    """Rigs with 20-50% random rays whose global minimum puts most points behind the cameras:
    the claim of ``in_front`` (docs/in_front.md: no pose (R, t), the translation free, with every
    depth u_i^T (R X_i + t - c_i) >= 0 costs less than the bound) against the (q, t) oracle
    (in_front_oracle.py: SLSQP over rotation and translation with every depth >= 0, from the
    pose and random starts); otherwise ``behind_camera`` / ``depth_near_zero``, uncertified."""
    import in_front_oracle as F

    rng = np.random.default_rng(21)
    seen = 0
    for _ in range(300):
        n = int(rng.integers(10, 51))
        s = make_rig(rng, n, noise_px=rng.uniform(0, 10), random_share=rng.uniform(0.2, 0.5))
        res = sospnp.solve_generalized_pnp(s["X"], s["U"], s["C"])
        if res.certificate != "in_front" and res.status not in ("behind_camera", "depth_near_zero"):
            continue
        seen += 1
        v, *_ = F.constrained_min(
            s["X"], s["U"], s["C"], poses=[(res.R, res.t)], n_random=10, seed=seen
        )
        tol = 1e-9 * abs(res.lower_bound) + 1e-12 * res.cost_scale
        assert res.certificate in ("in_front", "none")
        if res.certificate == "in_front":
            assert res.certified and np.all(F.depths(res.R, res.t, s["X"], s["U"], s["C"]) >= 0)
            assert res.lower_bound <= v + tol, (res.lower_bound, v)
            assert res.cost - res.lower_bound <= 1e-9 * res.cost_scale + 1e-6 * res.cost
        else:
            assert not res.certified
            assert res.lower_bound <= min(v, res.cost) + tol
        if seen == 5:
            break
    assert seen >= 3
