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
    ok, rvec, tvec, inl = cv2.solvePnPRansac(X, x, K, None, iterationsCount=10000,
                                             reprojectionError=4.0, confidence=0.9999)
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
    cam = {"model": "PINHOLE", "width": 1200, "height": 900,
           "params": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]}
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
        good = (res.success and angle_deg(res.R, R) < 0.5
                and np.linalg.norm(res.t - t) < 0.05 * np.linalg.norm(t))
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
    out = subprocess.run([sys.executable, "-m", "sospnp", "solve", str(f), "--K", str(k),
                          "--ransac", "--threshold", "4", "--dist", "0,0,0,0", "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    res = sospnp.estimate_pose_ransac(real[0], real[1], sospnp.Camera.from_K(real[2], [0, 0, 0, 0]))
    assert d["n_inliers"] == res.n_inliers and d["certified"] is True
    assert np.allclose(d["R"], res.R, atol=1e-12)
    txt = subprocess.run([sys.executable, "-m", "sospnp", "solve", str(f), "--K", str(k),
                          "--ransac"],
                         capture_output=True, text=True)
    assert txt.returncode == 0 and "inliers: " in txt.stdout and "certified   = True" in txt.stdout
