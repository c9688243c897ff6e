"""COLMAP's absolute-pose tests, ported to Python and run against pycolmap (the control) and
sospnp.colmap (its drop-ins), for every COLMAP camera model sospnp supports.

Ported from colmap/colmap:

* src/colmap/estimators/pose_test.cc: EstimateAbsolutePose.Nominal and
  RefineAbsolutePose.Nominal on CreateAbsolutePoseTestData (pycolmap.synthesize_dataset: one
  rig, one camera, two frames, 100 points; here with each camera model, COLMAP's own test uses
  SIMPLE_RADIAL): the pose within rtol = ttol = 1e-6 (Rigid3dNear), every point an inlier, the
  camera unchanged; the refinement from a pose perturbed by 0.1 rad / 0.1 converges back, with a
  non-zero covariance;
* src/colmap/estimators/solvers/absolute_pose_test.cc: AbsolutePose.P3P, the RANSAC of exact
  points at max_error 1e-3 (pose within 1e-5 in the Frobenius norm of [R | t]; residuals of the
  exact points below 1e-3, of the faulty ones (x = 20) above 0.1), through the estimate API with
  the pinhole camera (f = 12, c = (34, 56)) of the test.

Rigid3dNear(rtol, ttol): the rotation angle between the two poses below rtol and
|t1 - t2| below ttol.
"""

from __future__ import annotations

import numpy as np
import pytest

pycolmap = pytest.importorskip("pycolmap")
sc = pytest.importorskip("sospnp.colmap")

PARAMS = {
    "SIMPLE_PINHOLE": [1280.0, 512.0, 384.0],
    "PINHOLE": [1280.0, 1275.0, 512.0, 384.0],
    "SIMPLE_RADIAL": [1280.0, 512.0, 384.0, 0.05],
    "RADIAL": [1280.0, 512.0, 384.0, 0.05, 0.01],
    "OPENCV": [1280.0, 1275.0, 512.0, 384.0, -0.05, 0.01, 1e-3, -1e-3],
    "FULL_OPENCV": [
        1280.0,
        1275.0,
        512.0,
        384.0,
        -0.05,
        0.01,
        1e-3,
        -1e-3,
        0.001,
        0.02,
        -0.02,
        0.001,
    ],
    "SIMPLE_FISHEYE": [900.0, 512.0, 384.0],
    "FISHEYE": [900.0, 905.0, 512.0, 384.0],
    "OPENCV_FISHEYE": [900.0, 905.0, 512.0, 384.0, 0.05, -0.01, 0.002, -1e-4],
    "SIMPLE_RADIAL_FISHEYE": [900.0, 512.0, 384.0, 0.05],
    "RADIAL_FISHEYE": [900.0, 512.0, 384.0, 0.05, 0.01],
    "THIN_PRISM_FISHEYE": [
        900.0,
        905.0,
        512.0,
        384.0,
        0.05,
        -0.01,
        6e-4,
        -4e-4,
        0.002,
        -1e-4,
        5e-4,
        -3e-4,
    ],
    "FOV": [1280.0, 1275.0, 512.0, 384.0, 0.9],
    "SIMPLE_DIVISION": [1280.0, 512.0, 384.0, -0.1],
    "DIVISION": [1280.0, 1275.0, 512.0, 384.0, 0.1],
    "EUCM": [900.0, 905.0, 512.0, 384.0, 0.56, 0.87],
    "RAD_TAN_THIN_PRISM_FISHEYE": [
        900.0,
        905.0,
        512.0,
        384.0,
        -0.0232,
        0.0924,
        -0.0591,
        0.003,
        0.0048,
        -0.0009,
        0.0002,
        0.0005,
        -0.0009,
        -0.0001,
        0.00007,
        -0.00017,
    ],
}
LIBS = {"pycolmap": pycolmap, "sospnp": sc}


@pytest.fixture(params=list(LIBS))
def lib(request):
    return LIBS[request.param]


def problem(model):
    """CreateAbsolutePoseTestData with ``model``: image 1 of a synthetic dataset."""
    o = pycolmap.SyntheticDatasetOptions()
    o.num_rigs, o.num_cameras_per_rig, o.num_frames_per_rig, o.num_points3D = 1, 1, 2, 100
    o.camera_model_id = getattr(pycolmap.CameraModelId, model)
    o.camera_params = PARAMS[model]
    pycolmap.set_random_seed(0)
    rec = pycolmap.synthesize_dataset(o)
    im = rec.image(1)
    cam = rec.camera(im.camera_id)
    x, X = [], []
    for p in im.points2D:
        if p.has_point3D():
            x.append(p.xy)
            X.append(rec.point3D(p.point3D_id).xyz)
    return cam, np.array(x), np.array(X), im.cam_from_world()


def near(a, b, rtol, ttol):
    Ra, ta = sc.from_rigid3d(a)
    Rb, tb = sc.from_rigid3d(b)
    ang = np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1))
    return ang < rtol and np.linalg.norm(ta - tb) < ttol


@pytest.mark.parametrize("model", sorted(PARAMS))
def test_estimate_absolute_pose_nominal(lib, model):
    cam, x, X, truth = problem(model)
    params = np.array(cam.params)
    out = lib.estimate_absolute_pose(x, X, cam, pycolmap.AbsolutePoseEstimationOptions())
    assert out is not None
    assert near(out["cam_from_world"], truth, 1e-6, 1e-6)
    assert np.array_equal(np.array(cam.params), params)
    assert out["num_inliers"] == len(x) and out["inlier_mask"].all()


@pytest.mark.parametrize("model", sorted(PARAMS))
def test_refine_absolute_pose_nominal(lib, model):
    cam, x, X, truth = problem(model)
    rng = np.random.default_rng(1)
    axis = rng.uniform(-1, 1, 3)
    delta = pycolmap.Rigid3d(
        pycolmap.Rotation3d(0.1 * axis / np.linalg.norm(axis)), 0.1 * rng.uniform(-1, 1, 3)
    )
    start = truth * delta
    out = lib.refine_absolute_pose(
        start,
        x,
        X,
        np.ones(len(x), bool),
        cam,
        pycolmap.AbsolutePoseRefinementOptions(),
        return_covariance=True,
    )
    assert out is not None
    assert near(out["cam_from_world"], truth, 1e-6, 1e-6)
    assert np.abs(np.linalg.norm(out["cam_from_world"].rotation.quat) - 1) < 1e-6
    assert np.any(out["covariance"] != 0)


def test_p3p_ransac_exact_points(lib):
    """AbsolutePose.P3P through the estimate API: the pinhole camera (f = 12, c = (34, 56))."""
    X = np.array(
        [
            [1, 1, 1],
            [0, 1, 1],
            [3, 1.0, 4],
            [3, 1.1, 4],
            [3, 1.2, 4],
            [3, 1.3, 4],
            [3, 1.4, 4],
            [2, 1, 7],
        ]
    )
    faulty = X.copy()
    faulty[:, 0] = 20
    cam = pycolmap.Camera(model="SIMPLE_PINHOLE", width=100, height=100, params=[12, 34, 56])
    opts = pycolmap.AbsolutePoseEstimationOptions()
    opts.ransac.max_error = 1e-3
    for qx in np.arange(0, 1, 0.2):
        for tx in np.arange(0, 1, 0.1):
            q = np.array([qx, 0, 0, 1.0])
            q /= np.linalg.norm(q)
            T = pycolmap.Rigid3d(pycolmap.Rotation3d(q), [tx, 0, 0])
            Xc = np.array([T * p for p in X])
            x = np.asarray(cam.img_from_cam(Xc))
            out = lib.estimate_absolute_pose(x, X, cam, opts)
            assert out is not None
            assert np.linalg.norm(out["cam_from_world"].matrix() - T.matrix()) < 1e-5
            P = out["cam_from_world"]
            res = np.linalg.norm(
                np.asarray(cam.img_from_cam(np.array([P * p for p in X]))) - x, axis=1
            )
            assert (res < 1e-3).all()
            bad = np.asarray(cam.img_from_cam(np.array([P * p for p in faulty])))
            assert (np.linalg.norm(bad - x, axis=1) > 0.1).all()
