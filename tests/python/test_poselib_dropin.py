"""sospnp.poselib.estimate_absolute_pose against PoseLib's own on the same scenes: the same
return types, the same inliers, the pose within tolerance (both refine PoseLib's Cauchy loss on
the inliers; sospnp's cost no higher), and bad input named."""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
poselib = pytest.importorskip("poselib")
sp = pytest.importorskip("sospnp.poselib")
scv = pytest.importorskip("sospnp.cv")

W, H = 640, 480
CAMS = {
    "PINHOLE": [520.0, 515.0, 321.5, 238.2],
    "SIMPLE_RADIAL": [520.0, 321.5, 238.2, -0.12],
    "OPENCV": [520.0, 515.0, 321.5, 238.2, -0.2, 0.05, 1.1e-3, -7e-4],
    "OPENCV_FISHEYE": [290.0, 293.0, 321.5, 238.2, 0.05, -0.012, 0.003, -6e-4],
}


def scene(rng, model, n=80, n_out=12, noise=0.4):
    cam = {"model": model, "width": W, "height": H, "params": CAMS[model]}
    pc = poselib.Camera(model, CAMS[model], W, H)
    uv = rng.uniform([40, 40], [W - 40, H - 40], (n, 2))
    z = rng.uniform(3, 9, n)
    xy = np.asarray(pc.unproject(uv))  # normalised (x/z, y/z)
    Xc = np.column_stack([xy, np.ones(n)]) * z[:, None]
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec(rng.normal(size=3) * 0.3).as_matrix()
    t = rng.normal(size=3)
    X = (Xc - t) @ R
    px = uv + rng.normal(0, noise, (n, 2))
    px[:n_out] += rng.choice([-1, 1], (n_out, 2)) * rng.uniform(40, 90, (n_out, 2))
    return cam, pc, X, px, R, t


def cauchy(pc, X, px, R, t, scale):
    Xc = X @ R.T + t
    r = np.asarray(pc.project(Xc[:, :2] / Xc[:, 2:])) - px
    s = np.sum(r * r, axis=1)
    return float(np.sum(scale**2 * np.log1p(s / scale**2)))


def angle(R1, R2):
    return float(np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("model", sorted(CAMS))
@pytest.mark.parametrize("as_object", [False, True], ids=["dict", "Camera"])
def test_matches_poselib(model, as_object, rng):
    cam, pc, X, px, R, t = scene(rng, model)
    camera = pc if as_object else cam
    ro, bo = {"max_reproj_error": 8.0}, {"loss_scale": 2.0}
    p_ref, i_ref = poselib.estimate_absolute_pose(px, X, camera, ro, bo)
    p, info = sp.estimate_absolute_pose(px, X, camera, ro, bo)
    assert type(p) is type(p_ref) and set(info) == set(i_ref)
    assert info["inliers"] == i_ref["inliers"] and info["num_inliers"] == len(X) - 12
    assert info["inlier_ratio"] == pytest.approx(i_ref["inlier_ratio"])
    assert angle(p.R, p_ref.R) < 1e-5 and np.linalg.norm(p.t - p_ref.t) < 1e-4
    assert np.allclose(p.R, scv._rotation(scv.rodrigues(p.R)))
    m = np.asarray(i_ref["inliers"])
    scale = bo["loss_scale"]
    assert cauchy(pc, X[m], px[m], p.R, p.t, scale) <= cauchy(
        pc, X[m], px[m], p_ref.R, p_ref.t, scale
    ) * (1 + 1e-9)
    assert angle(p.R, R) < 1e-2


def test_initial_pose_and_loss_types(rng):
    cam, pc, X, px, R, t = scene(rng, "SIMPLE_RADIAL")
    init = poselib.CameraPose()
    init.q = sp._quat(R)
    init.t = t
    for loss in ("TRIVIAL", "HUBER", "CAUCHY"):
        p, info = sp.estimate_absolute_pose(px, X, cam, {}, {"loss_type": loss}, init)
        q, iq = poselib.estimate_absolute_pose(px, X, cam, {}, {"loss_type": loss}, init)
        assert info["inliers"] == iq["inliers"] and angle(p.R, q.R) < 1e-5


def test_errors_name_the_argument(rng):
    cam, pc, X, px, R, t = scene(rng, "PINHOLE", n=20, n_out=0)
    with pytest.raises(ValueError, match="points2D: expected 20 rows"):
        sp.estimate_absolute_pose(px[:5], X, cam)
    with pytest.raises(ValueError, match="bundle_opt: loss_type"):
        sp.estimate_absolute_pose(px, X, cam, {}, {"loss_type": "TRUNCATED"})
    with pytest.raises(ValueError, match="camera: the dict needs"):
        sp.estimate_absolute_pose(px, X, {"params": [1, 1, 0, 0]})
    with pytest.raises(TypeError, match="camera"):
        sp.estimate_absolute_pose(px, X, 5)
    with pytest.raises(TypeError, match="ransac_opt"):
        sp.estimate_absolute_pose(px, X, cam, [1])
