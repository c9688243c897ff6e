"""PoseLib's camera-model tests (tests/camera_models_test.cc with tests/example_cameras.h),
ported to Python and run against poselib (the control) and sospnp.Camera.

Ported: test_project_unproject (every example camera, pixels at 20 %..80 % of the image in
steps of 1 %: unproject then project back within 1e-6 px; the principal point +- 1e-6 px for
sospnp only: PoseLib's loop over it runs ``size_t i = -1 .. 1`` and so never executes, and
poselib's unproject is NaN at the exact principal point),
test_model_name / test_from_txt (the cameras.txt line -> model, size, params), and the two
implementations against each other on the same pixels (normalised coordinates to 1e-9).
Not ported for sospnp: test_jacobian (sospnp's 2x3 projection Jacobians are C++-only; they are
checked against central differences in tests/cpp and through the LM tests),
test_id_from_string / to_txt (PoseLib's own model ids and text writer), 1D_RADIAL (no sospnp
counterpart). poselib 2.0.5 (installed) has no FOV, SIMPLE_RADIAL_FISHEYE, RADIAL_FISHEYE,
THIN_PRISM_FISHEYE or DIVISION (its Camera becomes "NULL"): those example cameras (from a newer
PoseLib) run on sospnp only (they are checked against pycolmap in test_colmap_models.py).
PoseLib's Python binding works in normalised coordinates: ``unproject`` (m, 2)
pixels -> (x/z, y/z), ``project`` (x/z, y/z) -> pixels.
"""

from __future__ import annotations

import numpy as np
import pytest

poselib = pytest.importorskip("poselib")
sospnp = pytest.importorskip("sospnp")

EXAMPLES = [
    "0 SIMPLE_RADIAL 1936 1296 2425.85 932.383 628.265 -0.0397695",
    "1 PINHOLE 6214 4138 3425.62 3426.29 3118.41 2069.07",
    "2 SIMPLE_PINHOLE 6214 4138 3425.62 3118.41 2069.07",
    "3 RADIAL 1936 1296 2425.85 932.38 629.325 -0.04012 0.00123",
    "4 OPENCV_FISHEYE 4288 2848 1921.45 1922.76 2156.14 1446.19 -0.0447036 -0.00511989 "
    "-0.00034067 -6.773700000000001e-05",
    "5 OPENCV 3200 2400 2575.94 2608.29 1599.26 1257.13 0.141865 -0.465301 0 0",
    "6 OPENCV 1024 768 868.993378 866.063001 525.942323 420.042529 -0.399431 0.188924 0.000153 "
    "0.000571",
    "7 FULL_OPENCV 2048 1536 975.0780885651661 975.0780885651661 948.9138024627247 "
    "713.4183625458141 -0.3108865430058566 0.1015445969542265 0.0012 0.000013 "
    "-0.01305628265334396 0.0014 0.000012 0.0000013",
    "8 FOV 1024 1024 384.1 385.2 512 512 -0.012",
    "9 FOV 1024 1024 384.1 385.2 512 512 0.0",
    "10 SIMPLE_RADIAL_FISHEYE  4288 2848 1921.45 2156.14 1446.19 -0.0447036",
    "11 RADIAL_FISHEYE  4288 2848 1921.45 2156.14 1446.19 -0.0447036 -0.00511989",
    "12 THIN_PRISM_FISHEYE 6048 4032 3408.35 3408.8 3033.92 2019.32 0.21167 0.20864 0.00053 "
    "-0.00015 -0.16568 0.4075 0.00048 0.00028",
    "13 THIN_PRISM_FISHEYE 752 480 713.177 713.461 357.084 245.409 0.507481 0.391235 -0.0020782 "
    "0.00449456 -5.4533 11.1658 -0.00513268 0.00208362",
    "14 THIN_PRISM_FISHEYE 752 480 721.094 721.073 401.115 259.583 0.53325 -0.137724 -0.00199129 "
    "-0.00380773 -2.43356 5.10319 0.00535658 0.00141871",
    "15 THIN_PRISM_FISHEYE 752 480 540.715 541.069 369.138 235.317 -0.0829528 -0.00550879 "
    "0.000636439 0.00273958 -0.0174673 0.0109266 -0.0132617 -0.00932591",
    "16 THIN_PRISM_FISHEYE 752 480 545.334 545.679 389.666 223.311 -0.0811108 -0.00816016 "
    "0.000636755 0.0020227 -0.0137968 0.00782607 -0.00357899 -0.0043318",
    "17 DIVISION 2560 1152 1265.772 1262.546 1257.333 571.722 0.005963",
    "18 DIVISION 4032 3024 3032.384 3032.384 2026.282 508.856 -0.75688",
]


SINGLE = ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE")


def parse(txt):
    f = txt.split()
    return f[1], int(f[2]), int(f[3]), [float(v) for v in f[4:]]


def principal_point(txt):
    """(cx, cy) from the params (PoseLib's Python principal_point() is not used: it returns
    uninitialised values in poselib 2.0.5's binding)."""
    model, _, _, p = parse(txt)
    return np.array(p[1:3] if model in SINGLE else p[2:4])


class Poselib:
    def __init__(self, txt):
        self.c = poselib.Camera()
        self.c.initialize_from_txt(txt)
        self.pp = principal_point(txt)

    def unproject(self, px):
        return np.asarray(self.c.unproject(px))

    def project(self, xy):
        return np.asarray(self.c.project(xy))


class Sospnp:
    def __init__(self, txt):
        model, w, h, p = parse(txt)
        self.c = sospnp.Camera.from_colmap(model, w, h, p)
        self.pp = principal_point(txt)

    def unproject(self, px):
        b = self.c.pixels_to_bearings(px)
        return b[:, :2] / b[:, 2:]

    def project(self, xy):
        return self.c.project(np.column_stack([xy, np.ones(len(xy))]))


LIBS = {"poselib": Poselib, "sospnp": Sospnp}
MISSING = {
    m
    for m in ("FOV", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "THIN_PRISM_FISHEYE", "DIVISION")
    if Poselib(next(t for t in EXAMPLES if t.split()[1] == m)).c.model_name() == "NULL"
}


@pytest.fixture(params=list(LIBS))
def lib(request):
    return LIBS[request.param]


def grid(w, h):
    i = np.arange(20, 81) / 100.0
    u, v = np.meshgrid(i * w, i * h)
    return np.column_stack([u.ravel(), v.ravel()])


@pytest.mark.parametrize("txt", EXAMPLES, ids=[t.split()[0] + "-" + t.split()[1] for t in EXAMPLES])
def test_project_unproject(lib, txt):
    model, w, h, _ = parse(txt)
    if lib is Poselib and model in MISSING:
        pytest.skip(f"poselib {poselib.__version__} has no {model} model")
    cam = lib(txt)
    px = grid(w, h)
    if lib is Sospnp:
        d = np.array([[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1)]) * 1e-6
        px = np.vstack([px, cam.pp + d])
    back = cam.project(cam.unproject(px))
    err = np.linalg.norm(back - px, axis=1)
    assert np.isfinite(err).all(), px[~np.isfinite(err)][:3]
    assert err.max() <= 1e-6, px[np.argmax(err)]


def test_from_txt_and_model_name():
    for txt in EXAMPLES:
        model, w, h, p = parse(txt)
        sospnp.Camera.from_colmap(model, w, h, p)  # every example camera is a sospnp camera
        if model in MISSING:
            continue
        pc = Poselib(txt).c
        assert pc.model_name() == model and (pc.width, pc.height) == (w, h)
        assert np.array_equal(np.asarray(pc.params), p)


@pytest.mark.parametrize("txt", EXAMPLES, ids=[t.split()[0] + "-" + t.split()[1] for t in EXAMPLES])
def test_sospnp_agrees_with_poselib(txt):
    model, w, h, _ = parse(txt)
    if model in MISSING:
        pytest.skip(f"poselib {poselib.__version__} has no {model} model")
    a, b = Poselib(txt), Sospnp(txt)
    px = grid(w, h)[::7]
    xa, xb = a.unproject(px), b.unproject(px)
    assert np.abs(xa - xb).max() < 1e-9
    # (PoseLib's unprojection stops at its own tolerance: 2e-12 .. 2e-10 here)
    assert np.abs(a.project(xa) - b.project(xa)).max() < 1e-9
