"""COLMAP's camera-model tests (src/colmap/sensor/models_test.cc), ported to Python and run
against pycolmap (the control) and sospnp.Camera, for every COLMAP model sospnp supports and
with the parameter sets of models_test.cc.

Ported: TestCamToCamFromImg (camera points (u, v, w), u, v in -0.5..0.5 step 0.1, w in
{0.5, 1, 2}: the pixel's unprojection is (u / w, v / w) to 1e-6), TestCamFromImgToImg (pixels
0..800 step 50 and the principal point: unproject, project at depths 0.5, 1, 2, back to 1e-6),
TestCamRayFromImgToImg (the unit ray: norm 1 to 1e-12, projected back to 1e-6), the fisheye
models' pixel filter (theta < pi/2) and EUCMCamera.RejectsInvalidExtraParams. Not ported (no
sospnp counterpart): the parameter-index tables, InitializeParams, HasBogusParams of the focal
length and principal point, CamFromImgThreshold, Rescale and EQUIRECTANGULAR (not supported).

sospnp's "CamFromImg" is its unit bearing b divided by b_z; its "CamRayFromImg" is b.
"""

from __future__ import annotations

import numpy as np
import pytest

pycolmap = pytest.importorskip("pycolmap")
sospnp = pytest.importorskip("sospnp")

W = H = 800

PARAMS = {
    "SIMPLE_PINHOLE": [[655.123, 386.123, 511.123]],
    "PINHOLE": [[651.123, 655.123, 386.123, 511.123]],
    "SIMPLE_RADIAL": [[651.123, 386.123, 511.123, 0], [651.123, 386.123, 511.123, 0.1]],
    "RADIAL": [
        [651.123, 386.123, 511.123, 0, 0],
        [651.123, 386.123, 511.123, 0.1, 0],
        [651.123, 386.123, 511.12, 0, 0.05],
        [651.123, 386.123, 511.123, 0.05, 0.03],
    ],
    "OPENCV": [[651.123, 655.123, 386.123, 511.123, -0.471, 0.223, -0.001, 0.001]],
    "OPENCV_FISHEYE": [[651.123, 655.123, 386.123, 511.123, -0.471, 0.223, -0.001, 0.001]],
    "FULL_OPENCV": [
        [
            651.123,
            655.123,
            386.123,
            511.123,
            -0.471,
            0.223,
            -0.001,
            0.001,
            0.001,
            0.02,
            -0.02,
            0.001,
        ]
    ],
    "FOV": [
        [651.123, 655.123, 386.123, 511.123, 0],
        [651.123, 655.123, 386.123, 511.123, 0.9],
        [651.123, 655.123, 386.123, 511.123, 1e-6],
        [651.123, 655.123, 386.123, 511.123, 1e-2],
    ],
    "SIMPLE_RADIAL_FISHEYE": [[651.123, 386.123, 511.123, 0], [651.123, 386.123, 511.123, 0.1]],
    "RADIAL_FISHEYE": [
        [651.123, 386.123, 511.123, 0, 0],
        [651.123, 386.123, 511.123, 0, 0.1],
        [651.123, 386.123, 511.123, 0, 0.05],
        [651.123, 386.123, 511.123, 0, 0.03],
    ],
    "THIN_PRISM_FISHEYE": [
        [
            651.123,
            655.123,
            386.123,
            511.123,
            -0.471,
            0.223,
            -0.001,
            0.001,
            0.001,
            0.02,
            -0.02,
            0.001,
        ]
    ],
    "RAD_TAN_THIN_PRISM_FISHEYE": [
        [
            651.123,
            655.123,
            386.123,
            511.123,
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
        ]
    ],
    "SIMPLE_DIVISION": [
        [651.123, 386.123, 511.123, 0],
        [651.123, 386.123, 511.123, 0.1],
        [651.123, 386.123, 511.123, -0.1],
    ],
    "DIVISION": [
        [651.123, 655.123, 386.123, 511.123, 0],
        [651.123, 655.123, 386.123, 511.123, 0.1],
        [651.123, 655.123, 386.123, 511.123, -0.1],
    ],
    "SIMPLE_FISHEYE": [[651.123, 386.123, 511.123]],
    "FISHEYE": [[651.123, 655.123, 386.123, 511.123]],
    "EUCM": [
        [651.123, 655.123, 386.123, 511.123, 0.56, 0.87],
        [400, 400, 400, 400, 0.88, 0.64],
        [651.123, 655.123, 386.123, 511.123, 0.0, 1.0],
        [651.123, 655.123, 386.123, 511.123, 0.5, 1.0],
    ],
}
CASES = [(m, i) for m in PARAMS for i in range(len(PARAMS[m]))]
SINGLE = (
    "SIMPLE_PINHOLE",
    "SIMPLE_RADIAL",
    "RADIAL",
    "SIMPLE_RADIAL_FISHEYE",
    "RADIAL_FISHEYE",
    "SIMPLE_DIVISION",
    "SIMPLE_FISHEYE",
)


class Pycolmap:
    def __init__(self, model, p):
        self.c = pycolmap.Camera(model=model, width=W, height=H, params=p)

    def img_from_cam(self, P):
        return np.asarray(self.c.img_from_cam(np.asarray(P, float)))

    def cam_from_img(self, x):
        return np.asarray(self.c.cam_from_img(np.asarray(x, float)))

    def ray(self, x):
        return np.asarray(self.c.cam_ray_from_img(np.asarray(x, float)))


class Sospnp:
    def __init__(self, model, p):
        self.c = sospnp.Camera.from_colmap(model, W, H, p)

    def img_from_cam(self, P):
        return self.c.project(np.asarray(P, float))

    def cam_from_img(self, x):
        b = self.c.pixels_to_bearings(np.asarray(x, float))
        return b[:, :2] / b[:, 2:]

    def ray(self, x):
        return self.c.pixels_to_bearings(np.asarray(x, float))


LIBS = {"pycolmap": Pycolmap, "sospnp": Sospnp}


@pytest.fixture(params=list(LIBS))
def lib(request):
    return LIBS[request.param]


def principal_point(model, p):
    return (p[1], p[2]) if model in SINGLE else (p[2], p[3])


def fisheye_valid(model, p, xy):
    """models_test.cc FisheyeCameraModelIsValidPixel: theta = |FisheyeFromImg(x, y)| < pi / 2."""
    fx, fy = (p[0], p[0]) if model in SINGLE else (p[0], p[1])
    cx, cy = principal_point(model, p)
    uu, vv = (xy[:, 0] - cx) / fx, (xy[:, 1] - cy) / fy
    return np.hypot(uu, vv) < np.pi / 2


@pytest.mark.parametrize("model,i", CASES, ids=[f"{m}-{i}" for m, i in CASES])
def test_model(lib, model, i):
    p = PARAMS[model][i]
    cam = lib(model, p)
    # TestCamToCamFromImg
    g = np.round(np.arange(-0.5, 0.5 + 1e-9, 0.1), 12)
    u, v = np.meshgrid(g, g)
    for w in (0.5, 1.0, 2.0):
        P = np.column_stack([u.ravel(), v.ravel(), np.full(u.size, w)])
        xy = cam.img_from_cam(P)
        assert np.isfinite(xy).all()
        back = cam.cam_from_img(xy)
        assert np.abs(back - P[:, :2] / w).max() <= 1e-6
    # TestCamFromImgToImg and TestCamRayFromImgToImg over the pixel grid and the principal point
    xs = np.arange(0, 801, 50.0)
    x, y = np.meshgrid(xs, xs)
    px = np.vstack([np.column_stack([x.ravel(), y.ravel()]), [principal_point(model, p)]])
    if "FISHEYE" in model:
        px = px[fisheye_valid(model, p, px)]
    uv = cam.cam_from_img(px)
    assert np.isfinite(uv).all()
    for w in (0.5, 1.0, 2.0):
        xy = cam.img_from_cam(np.column_stack([w * uv, np.full(len(uv), w)]))
        assert np.abs(xy - px).max() <= 1e-6
    ray = cam.ray(px)
    assert np.abs(np.linalg.norm(ray, axis=1) - 1).max() <= 1e-12
    assert np.abs(cam.img_from_cam(ray) - px).max() <= 1e-6


@pytest.mark.parametrize("alpha,beta", [(-0.01, 0.87), (1.01, 0.87), (0.56, 0.0), (0.56, -0.3)])
def test_eucm_rejects_invalid_extra_params(alpha, beta):
    p = [651.123, 655.123, 386.123, 511.123, alpha, beta]
    assert pycolmap.Camera(model="EUCM", width=1000, height=1000, params=p).has_bogus_params(
        0.1, 2.0, 1.0
    )
    with pytest.raises(ValueError, match="eucm.*alpha in"):
        sospnp.Camera.from_colmap("EUCM", 1000, 1000, p)


def test_sospnp_agrees_with_pycolmap_on_every_case():
    """The two implementations against each other on the same grids (1e-9 px / 1e-12)."""
    rng = np.random.default_rng(0)
    for model, i in CASES:
        p = PARAMS[model][i]
        a, b = Pycolmap(model, p), Sospnp(model, p)
        P = np.column_stack([rng.uniform(-0.5, 0.5, (200, 2)), rng.uniform(0.5, 2, 200)])
        assert np.abs(a.img_from_cam(P) - b.img_from_cam(P)).max() < 1e-9, model
        px = rng.uniform(0, 800, (200, 2))
        if "FISHEYE" in model:
            px = px[fisheye_valid(model, p, px)]
        assert np.abs(a.cam_from_img(px) - b.cam_from_img(px)).max() < 1e-9, model
