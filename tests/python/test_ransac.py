"""LO-RANSAC: real data with outliers against cv2.solvePnPRansac and poselib, synthetic scenes
with 10-70% outliers, determinism, the bearing camera, validation.

Agreement on the SQPnP robust example shipped in the package, sospnp/data/sqpnp_32D.txt (891
matches, threshold 4 px, measured when this test was written): sospnp 716 inliers,
cv2.solvePnPRansac 719, poselib 717; inlier-set Jaccard 0.9958 (cv2) and 0.9986 (poselib);
rotation difference 0.018 deg (cv2) and 0.014 deg (poselib); translation difference 0.87 mm
(cv2) and 0.33 mm (poselib) with |t| = 1.94 m. With refine="lm" (reprojection error, like both
references): 0.016 / 0.012 deg and 0.78 / 0.34 mm. The remaining difference is the inlier sets
(cv2 and poselib differ from each other by as much).
"""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")

import oracles as O  # noqa: E402

# the SQPnP robust example as shipped in the package (a copy of ../shared/data/sqpnp-robust)
MATCHES, CAMERA = "sqpnp_32D.txt", "sqpnp_K.txt"


def jaccard(a, b):
    return (a & b).sum() / (a | b).sum()


def angle_deg(R1, R2):
    return np.degrees(O.rotation_angle_between(R1, R2))


@pytest.fixture(scope="module")
def real(data_dir):
    f, k = data_dir / MATCHES, data_dir / CAMERA
    d = np.loadtxt(f)
    return d[:, :3], d[:, 3:], np.loadtxt(k)


def test_real_data_agrees_with_cv2(real):
    cv2 = pytest.importorskip("cv2")
    X, x, K = real
    res = sospnp.estimate_pose_ransac(X, x, sospnp.Camera.from_K(K), threshold_px=4.0)
    assert res.success and res.certified and res.status == "certified"
    assert res.gap <= 1e-6 * res.cost + 1e-9 * res.certificate.cost_scale
    assert res.inliers.dtype == bool and res.inliers.sum() == res.n_inliers
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        X, x, K, None, iterationsCount=10000, reprojectionError=4.0, confidence=0.9999
    )
    assert ok
    mc = np.zeros(len(X), bool)
    mc[inl.ravel()] = True
    Rc = cv2.Rodrigues(rvec)[0]
    assert jaccard(res.inliers, mc) > 0.99
    assert angle_deg(res.R, Rc) < 0.05
    assert np.linalg.norm(res.t - tvec.ravel()) < 2e-3
    assert res.reprojection_rms < 1.0
    assert 1 <= res.n_local_optimisations <= res.iterations


def test_real_data_agrees_with_poselib(real):
    poselib = pytest.importorskip("poselib")
    X, x, K = real
    res = sospnp.estimate_pose_ransac(X, x, K, threshold_px=4.0)  # a K is accepted too
    cam = {
        "model": "PINHOLE",
        "width": 1200,
        "height": 900,
        "params": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]],
    }
    pose, info = poselib.estimate_absolute_pose(x, X, cam, {"max_reproj_error": 4.0}, {})
    mp = np.asarray(info["inliers"], bool)
    assert jaccard(res.inliers, mp) > 0.99
    assert angle_deg(res.R, pose.R) < 0.05
    assert np.linalg.norm(res.t - pose.t) < 2e-3
    ref = sospnp.estimate_pose_ransac(X, x, K, threshold_px=4.0, refine="lm")
    assert ref.refined and ref.certified  # the certificate of the final inlier-set solve
    assert angle_deg(ref.R, pose.R) < 0.05


def synthetic(rng, n, outlier_ratio, noise_px=0.5, cam=None):
    cam = cam or sospnp.Camera("opencv", fx=800, fy=800, cx=640, cy=480, dist=[-0.1, 0.02, 0, 0])
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.normal(size=3) * 0.5 + [0, 0, 8]
    Pc = np.column_stack([rng.uniform(-0.7, 0.7, (n, 2)), np.ones(n)]) * rng.uniform(4, 12, (n, 1))
    X = (Pc - t) @ R
    x = cam.project(Pc) + rng.normal(scale=noise_px, size=(n, 2))
    m = int(round(outlier_ratio * n))
    out = rng.choice(n, m, replace=False)
    x[out] = rng.uniform([0, 0], [1280, 960], (m, 2))
    truth = np.ones(n, bool)
    truth[out] = False
    return X, x, cam, R, t, truth


@pytest.mark.parametrize("ratio", [0.1, 0.3, 0.5, 0.7])
def test_synthetic_outliers_recovered(ratio, rng):
    fails = 0
    for trial in range(10):
        X, x, cam, R, t, truth = synthetic(rng, 200, ratio)
        res = sospnp.estimate_pose_ransac(X, x, cam, threshold_px=3.0, seed=trial)
        good = (
            res.success
            and angle_deg(res.R, R) < 0.5
            and np.linalg.norm(res.t - t) < 0.05 * np.linalg.norm(t)
        )
        fails += not good
        if good:
            # nearly all true inliers found, few outliers accepted (some fall within 3 px)
            assert (res.inliers & truth).sum() >= 0.95 * truth.sum()
            assert (res.inliers & ~truth).sum() <= 0.02 * len(X) + 2
    assert fails == 0


def test_deterministic_and_seeded(rng):
    X, x, cam, *_ = synthetic(rng, 100, 0.5)
    a = sospnp.estimate_pose_ransac(X, x, cam, seed=3)
    b = sospnp.estimate_pose_ransac(X, x, cam, seed=3)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.inliers, b.inliers)
    assert a.iterations == b.iterations


def test_bearing_camera_angular_threshold(rng):
    X, x, cam, R, t, truth = synthetic(rng, 150, 0.4)
    U = cam.pixels_to_bearings(x)
    res = sospnp.estimate_pose_ransac(X, U, sospnp.Camera("bearing"), threshold_rad=3.0 / 800)
    assert res.success and angle_deg(res.R, R) < 0.5
    assert (res.inliers & truth).sum() >= 0.95 * truth.sum()


def test_max_iterations_and_validation(rng):
    X, x, cam, *_ = synthetic(rng, 60, 0.3)
    res = sospnp.estimate_pose_ransac(X, x, cam, max_iterations=1, confidence=0.5)
    assert res.iterations == 1
    with pytest.raises(ValueError, match="threshold"):
        sospnp.estimate_pose_ransac(X, x, cam, threshold_px=-1)
    with pytest.raises(ValueError, match="confidence"):
        sospnp.estimate_pose_ransac(X, x, cam, confidence=1.0)
    with pytest.raises(ValueError, match="points2d"):
        sospnp.estimate_pose_ransac(X, x[:-1], cam)
    with pytest.raises(ValueError, match="refine"):
        sospnp.estimate_pose_ransac(X, x, cam, refine="bundle")


def test_cli_solve_ransac(real, data_dir):
    import json
    import subprocess
    import sys

    f, k = data_dir / MATCHES, data_dir / CAMERA
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "sospnp",
            "solve",
            str(f),
            "--K",
            str(k),
            "--ransac",
            "--threshold",
            "4",
            "--dist",
            "0,0,0,0",
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    res = sospnp.estimate_pose_ransac(real[0], real[1], sospnp.Camera.from_K(real[2], [0, 0, 0, 0]))
    assert d["n_inliers"] == res.n_inliers and d["certified"] is True
    assert np.allclose(d["R"], res.R, atol=1e-12)
    txt = subprocess.run(
        [sys.executable, "-m", "sospnp", "solve", str(f), "--K", str(k), "--ransac"],
        capture_output=True,
        text=True,
    )
    assert txt.returncode == 0 and "inliers: " in txt.stdout and "certified   = True" in txt.stdout


# ---- success as users expect it (docs/ransac.md): min_inliers, reason, degenerate supports ----

W, H, F = 1280, 960, 800.0
K_PIN = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1.0]])


def pinhole_scene(rng, n, outlier_ratio, noise_px=0.5):
    """n points 4-12 m in front of a pinhole camera (f = 800, 1280 x 960), a given share of them
    replaced by uniformly random pixels; the truth: R, t and the inlier mask."""
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.normal(size=3) * 0.5 + [0, 0, 8]
    Pc = np.column_stack([rng.uniform(-0.7, 0.7, (n, 2)), np.ones(n)]) * rng.uniform(4, 12, (n, 1))
    X = (Pc - t) @ R
    x = Pc[:, :2] / Pc[:, 2:] * F + [W / 2, H / 2] + rng.normal(scale=noise_px, size=(n, 2))
    m = int(round(outlier_ratio * n))
    out = rng.choice(n, m, replace=False)
    x[out] = rng.uniform([0, 0], [W, H], (m, 2))
    truth = np.ones(n, bool)
    truth[out] = False
    return X, x, R, t, truth


def poselib_inliers(poselib, X, x, threshold):
    cam = {"model": "PINHOLE", "width": W, "height": H, "params": [F, F, W / 2, H / 2]}
    _, info = poselib.estimate_absolute_pose(x, X, cam, {"max_reproj_error": threshold}, {})
    return np.asarray(info["inliers"], bool)


def test_pure_noise_fails_in_both_apis_like_cv2():
    # Uniformly random pixels for random 3D points: no pose explains them. The control, OpenCV,
    # finds none either; neither may sospnp (issue 24: it used to return the minimal sample).
    cv2 = pytest.importorskip("cv2")
    import sospnp.cv as scv

    rng = np.random.default_rng(2401)
    ours = drop_in = control = 0
    for seed in range(80):
        n = int(rng.integers(6, 120))
        X = rng.uniform(-1, 1, (n, 3)) + [0, 0, 6]
        x = rng.uniform([0, 0], [W, H], (n, 2))
        r = sospnp.estimate_pose_ransac(X, x, K_PIN, seed=seed)  # defaults: 10000 samples
        ours += r.success
        assert r.reason == "too_few_inliers" and r.n_inliers == 0 and not r.inliers.any()
        assert r.best_support < r.min_inliers == (5 if n == 6 else 6) and np.isnan(r.R).all()
        assert not r.certified and r.certificate.status == "degenerate"
        ok, _, _, inl = scv.solvePnPRansac(X, x, K_PIN, None, seed=seed)
        drop_in += ok
        assert inl is None
        control += cv2.solvePnPRansac(X, x, K_PIN, None)[0]
    assert (ours, drop_in, control) == (0, 0, 0)


def test_70_percent_outliers_on_20_points_never_a_wrong_success():
    # 6 true inliers among 20: a success must be the true pose (against the ground truth); the
    # spurious 3-4 point supports of issue 24 (poses 39-80 deg off) are failures now.
    rng = np.random.default_rng(2402)
    successes = 0
    for seed in range(50):
        X, x, R, t, truth = pinhole_scene(rng, 20, 0.7)
        r = sospnp.estimate_pose_ransac(X, x, K_PIN, threshold_px=3.0, seed=seed)
        if r.success:
            successes += 1
            assert angle_deg(r.R, R) < 5.0
            assert r.n_inliers >= 6
        else:
            assert r.reason == "too_few_inliers"
    assert successes >= 40  # and the rule does not refuse the true pose (measured: 50 of 50)


@pytest.mark.parametrize("ratio", [0.3, 0.5, 0.6])
def test_true_pose_succeeds_with_the_true_inliers_and_poselibs(ratio):
    poselib = pytest.importorskip("poselib")
    rng = np.random.default_rng(int(2403 + 100 * ratio))
    scenes, truth_ok, peer_ok = 20, 0, 0
    for seed in range(scenes):
        n = int(rng.integers(50, 201))
        X, x, R, t, truth = pinhole_scene(rng, n, ratio)
        r = sospnp.estimate_pose_ransac(X, x, K_PIN, threshold_px=3.0, seed=seed)
        assert r.success and r.reason == "ok" and angle_deg(r.R, R) < 0.5
        truth_ok += np.array_equal(r.inliers, truth)
        peer_ok += np.array_equal(r.inliers, poselib_inliers(poselib, X, x, 3.0))
    assert truth_ok >= 0.95 * scenes and peer_ok >= 0.95 * scenes


def test_inliers_are_those_of_the_returned_pose():
    # Recomputed independently by cv2.projectPoints at the returned pose (with and without LM).
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(2404)
    for refine in (None, "lm"):
        X, x, *_ = pinhole_scene(rng, 120, 0.4, noise_px=1.2)
        r = sospnp.estimate_pose_ransac(X, x, K_PIN, threshold_px=2.0, refine=refine)
        proj = cv2.projectPoints(X, cv2.Rodrigues(r.R)[0], r.t, K_PIN, None)[0].reshape(-1, 2)
        depth = (X @ r.R.T + r.t)[:, 2]
        mine = (np.linalg.norm(proj - x, axis=1) <= 2.0) & (depth > 0)
        assert np.array_equal(r.inliers, mine) and r.n_inliers == mine.sum()


def test_min_inliers_option():
    rng = np.random.default_rng(2405)
    X, x, R, t, truth = pinhole_scene(rng, 40, 0.5)
    k = int(truth.sum())
    r = sospnp.estimate_pose_ransac(X, x, K_PIN, threshold_px=3.0, min_inliers=k)
    assert r.success and r.min_inliers == k and np.array_equal(r.inliers, truth)
    r = sospnp.estimate_pose_ransac(X, x, K_PIN, threshold_px=3.0, min_inliers=k + 1)
    assert not r.success and r.reason == "too_few_inliers" and r.best_support == k
    # the default for few points: all of them (4 or 5 exact points succeed, as cv2's P3P/EPnP)
    for n in (4, 5):
        Xs, xs, Rs, *_ = pinhole_scene(rng, n, 0.0, noise_px=0.0)
        r = sospnp.estimate_pose_ransac(Xs, xs, K_PIN)
        assert r.success and r.min_inliers == n and angle_deg(r.R, Rs) < 1e-6
    r = sospnp.estimate_pose_ransac(*pinhole_scene(rng, 3, 0.0, noise_px=0.0)[:2], K_PIN)
    assert not r.success and r.min_inliers == 4  # every P3P pose explains 3 points


def test_points_on_a_line_plus_one_are_degenerate():
    # 30 points on a 3D line leave the rotation about it free; one more point (here with a
    # random observation) fixes it exactly whatever it is observed at: no support. Three more
    # points observed correctly do determine the pose (checked against the truth).
    s = np.linspace(-1, 1, 30)
    line = np.column_stack([s, 0.5 * s, 0.3 * s]) + [0, 0, 6]
    rng = np.random.default_rng(2406)
    for extra, observed in ((1, False), (1, True), (3, True)):
        X = np.vstack([line, rng.uniform(-1, 1, (extra, 3)) + [0, 0, 6]])
        x = X[:, :2] / X[:, 2:] * F + [W / 2, H / 2]
        if not observed:
            x[-extra:] = rng.uniform([0, 0], [W, H], (extra, 2))
        r = sospnp.estimate_pose_ransac(X, x, K_PIN)
        if extra == 1:
            assert not r.success and r.reason == "degenerate_inliers" and not r.certified
        else:
            assert r.success and r.n_inliers == 33 and angle_deg(r.R, np.eye(3)) < 1e-6


# ---- rigs: the same loop, the same rule ----


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rig_scene(rng, n, outlier_ratio, n_cams=3, noise_px=0.5):
    """n_cams pinhole cameras (f = 800, 1280 x 960) yawed +-60 deg within a 1 m cube; n points
    4-12 m in front of a random camera; a share of the pixels uniformly random."""
    cam_from_rig = []
    for _ in range(n_cams):
        Rc = _rot_y(rng.uniform(-np.pi / 3, np.pi / 3))
        cam_from_rig.append((Rc, -Rc @ rng.uniform(-0.5, 0.5, 3)))
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.normal(size=3)
    cam = rng.integers(0, n_cams, n)
    cam[:n_cams] = np.arange(n_cams)
    X, x = np.zeros((n, 3)), np.zeros((n, 2))
    for i in range(n):
        Rc, tc = cam_from_rig[cam[i]]
        xc = np.array([rng.uniform(-0.7, 0.7), rng.uniform(-0.5, 0.5), 1.0]) * rng.uniform(4, 12)
        X[i] = R.T @ (Rc.T @ (xc - tc) - t)
        x[i] = xc[:2] / xc[2] * F + [W / 2, H / 2] + rng.normal(scale=noise_px, size=2)
    m = int(round(outlier_ratio * n))
    out = rng.choice(n, m, replace=False)
    x[out] = rng.uniform([0, 0], [W, H], (m, 2))
    truth = np.ones(n, bool)
    truth[out] = False
    rig = sospnp.Rig([sospnp.Camera.from_K(K_PIN)] * n_cams, cam_from_rig)
    return X, x, cam, rig, R, t, truth


def poselib_rig_inliers(poselib, X, x, cam, rig, threshold):
    n_cams = len(rig)
    ext = []
    for Rc, tc in rig.cam_from_rig:
        p = poselib.CameraPose()
        p.R, p.t = Rc, tc
        ext.append(p)
    cams = [{"model": "PINHOLE", "width": W, "height": H, "params": [F, F, W / 2, H / 2]}] * n_cams
    _, info = poselib.estimate_generalized_absolute_pose(
        [x[cam == j] for j in range(n_cams)],
        [X[cam == j] for j in range(n_cams)],
        ext,
        cams,
        {"max_reproj_error": threshold},
        {},
    )
    mask = np.zeros(len(X), bool)
    for j in range(n_cams):
        mask[np.flatnonzero(cam == j)] = np.asarray(info["inliers"][j], bool)
    return mask


def test_rig_pure_noise_fails():
    rng = np.random.default_rng(2407)
    for seed in range(20):
        X, x, cam, rig, *_ = rig_scene(rng, int(rng.integers(10, 60)), 1.0)
        r = sospnp.estimate_generalized_pose_ransac(X, x, cam, rig, seed=seed, max_iterations=500)
        assert not r.success and r.reason == "too_few_inliers" and not r.inliers.any()
        assert np.isnan(r.R).all() and not r.certified


@pytest.mark.parametrize("ratio", [0.3, 0.6])
def test_rig_true_pose_succeeds_with_the_true_inliers_and_poselibs(ratio):
    poselib = pytest.importorskip("poselib")
    rng = np.random.default_rng(int(2408 + 100 * ratio))
    scenes, truth_ok, peer_ok = 10, 0, 0
    for seed in range(scenes):
        X, x, cam, rig, R, t, truth = rig_scene(rng, int(rng.integers(50, 151)), ratio)
        r = sospnp.estimate_generalized_pose_ransac(X, x, cam, rig, threshold_px=3.0, seed=seed)
        assert r.success and r.reason == "ok" and angle_deg(r.R, R) < 0.5
        truth_ok += np.array_equal(r.inliers, truth)
        peer_ok += np.array_equal(r.inliers, poselib_rig_inliers(poselib, X, x, cam, rig, 3.0))
    assert truth_ok >= 0.95 * scenes and peer_ok >= 0.95 * scenes


def test_rig_70_percent_outliers_on_20_points_never_a_wrong_success():
    rng = np.random.default_rng(2409)
    successes = 0
    for seed in range(20):
        X, x, cam, rig, R, t, truth = rig_scene(rng, 20, 0.7)
        r = sospnp.estimate_generalized_pose_ransac(X, x, cam, rig, threshold_px=3.0, seed=seed)
        if r.success:
            successes += 1
            assert angle_deg(r.R, R) < 5.0
    assert successes >= 15


# ---- one rule per argument, the same for the central and the rig entry points ----

BAD_ARGUMENTS = [
    ("max_iterations", 2.5),
    ("max_iterations", 0),
    ("max_iterations", True),
    ("min_iterations", -1),
    ("min_iterations", 1.5),
    ("seed", "5"),
    ("seed", -1),
    ("seed", 2**64),
    ("seed", 1.0),
    ("confidence", 1.0),
    ("confidence", "0.9"),
    ("threshold_px", -1.0),
    ("threshold_px", float("nan")),
    ("threshold_rad", 0.01),
    ("min_inliers", 2),
    ("min_inliers", 6.0),
    ("method", "sdp"),
    ("refine", "bundle"),
    ("loss", "huber"),
]


@pytest.mark.parametrize("name,value", BAD_ARGUMENTS, ids=[f"{a}={b!r}" for a, b in BAD_ARGUMENTS])
def test_arguments_refused_alike_central_and_rig(name, value):
    rng = np.random.default_rng(2410)
    X, x, cam, rig, *_ = rig_scene(rng, 30, 0.2, n_cams=1)
    errors = []
    for call in (
        lambda **kw: sospnp.estimate_pose_ransac(X, x, K_PIN, **kw),
        lambda **kw: sospnp.estimate_generalized_pose_ransac(X, x, cam, rig, **kw),
    ):
        with pytest.raises((TypeError, ValueError)) as e:
            call(**{name: value})
        errors.append((type(e.value), str(e.value)))
    assert errors[0] == errors[1] and name in errors[0][1]


def test_central_and_single_camera_rig_agree():
    # the same loop over two estimators: one camera with the identity pose is the central case
    rng = np.random.default_rng(2411)
    X, x, R, t, truth = pinhole_scene(rng, 80, 0.5)
    rig = sospnp.Rig([sospnp.Camera.from_K(K_PIN)], [(np.eye(3), np.zeros(3))])
    a = sospnp.estimate_pose_ransac(X, x, K_PIN, threshold_px=3.0, seed=4)
    b = sospnp.estimate_generalized_pose_ransac(
        X, x, np.zeros(80, np.int32), rig, threshold_px=3.0, seed=4
    )
    assert a.success and b.success and np.array_equal(a.inliers, b.inliers)
    assert np.array_equal(a.inliers, truth) and angle_deg(a.R, b.R) < 1e-6
