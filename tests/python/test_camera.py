"""Camera models: undistortion against OpenCV over the whole image, round trips, the camera=
option of solve_pnp, validation."""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
cv2 = pytest.importorskip("cv2")

import oracles as O  # noqa: E402

W, H = 1280, 960
FX, FY, CX, CY = 900.0, 910.0, 645.3, 478.9

OPENCV_DISTS = {
    4: [-0.28, 0.09, 1.2e-3, -8e-4],
    5: [-0.28, 0.09, 1.2e-3, -8e-4, -0.012],
    8: [-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002],
    12: [-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002, 1.5e-3, -4e-4, -1.1e-3, 3e-4],
    14: [
        -0.25,
        0.08,
        6e-4,
        1.1e-3,
        -0.01,
        0.05,
        0.01,
        0.002,
        1.5e-3,
        -4e-4,
        -1.1e-3,
        3e-4,
        0.012,
        -0.008,
    ],
}
FISHEYE_DIST = [0.06, -0.015, 0.004, -0.0008]


def image_grid(step=20):
    u, v = np.meshgrid(
        np.arange(0, W + 1, step, dtype=float), np.arange(0, H + 1, step, dtype=float)
    )
    return np.column_stack([u.ravel(), v.ravel()])


def normalised(U):
    return U[:, :2] / U[:, 2:3]


def tight():
    return (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-16)


@pytest.mark.parametrize("nd", [4, 5, 8, 12, 14])
def test_opencv_undistort_matches_cv2_whole_image(nd):
    dist = np.array(OPENCV_DISTS[nd])
    K = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1.0]])
    cam = sospnp.Camera("opencv", fx=FX, fy=FY, cx=CX, cy=CY, dist=dist)
    px = image_grid()
    U = cam.pixels_to_bearings(px)
    assert np.all(np.isfinite(U))
    assert np.allclose(np.linalg.norm(U, axis=1), 1.0, atol=1e-15)
    ref = cv2.undistortPoints(px.reshape(-1, 1, 2), K, dist, criteria=tight()).reshape(-1, 2)
    err = np.abs(normalised(U) - ref).max()
    assert err < 1e-9, f"max |ours - cv2.undistortPoints| = {err:.3e} (normalised coordinates)"
    # and ours is the exact inverse of cv2.projectPoints (residual in pixels)
    P = np.column_stack([normalised(U), np.ones(len(U))])
    back, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K, dist)
    assert np.abs(back.reshape(-1, 2) - px).max() < 1e-9


def test_fisheye_undistort_matches_cv2_whole_image():
    K = np.array([[520.0, 0, 640.2], [0, 521.0, 480.7], [0, 0, 1.0]])
    D = np.array(FISHEYE_DIST)
    cam = sospnp.Camera("fisheye", fx=520.0, fy=521.0, cx=640.2, cy=480.7, dist=D)
    px = image_grid()
    U = cam.pixels_to_bearings(px)
    assert np.all(np.isfinite(U))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)  # 1e-16: cv2 gives up
    ref = cv2.fisheye.undistortPoints(px.reshape(-1, 1, 2), K, D, criteria=crit).reshape(-1, 2)
    # cv2 returns tan(theta) coordinates (only for theta < 90 deg), clamps theta_d to pi/2 and
    # marks points it gives up on with -1e6; the corners of this image lie beyond 90 degrees
    # (our bearings reach ~100 degrees). Compare where cv2's result is defined.
    rd = np.hypot((px[:, 0] - 640.2) / 520.0, (px[:, 1] - 480.7) / 521.0)
    front = (U[:, 2] > 0.05) & (ref[:, 0] > -1e5) & (rd < np.pi / 2)
    assert front.mean() > 0.99
    err = np.abs(normalised(U[front]) - ref[front]).max()
    assert err < 1e-9, f"max |ours - cv2.fisheye.undistortPoints| = {err:.3e}"
    back, _ = cv2.fisheye.projectPoints(U[front].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    assert np.abs(back.reshape(-1, 2) - px[front]).max() < 1e-9


@pytest.mark.parametrize(
    "model", ["pinhole", "opencv4", "opencv5", "opencv8", "opencv12", "opencv14", "fisheye"]
)
def test_project_matches_cv2_and_round_trips(model, rng):
    if model == "fisheye":
        cam = sospnp.Camera("fisheye", fx=FX, fy=FY, cx=CX, cy=CY, skew=0.0, dist=FISHEYE_DIST)
    elif model == "pinhole":
        cam = sospnp.Camera("pinhole", fx=FX, fy=FY, cx=CX, cy=CY)
    else:
        cam = sospnp.Camera("opencv", fx=FX, fy=FY, cx=CX, cy=CY, dist=OPENCV_DISTS[int(model[6:])])
    P = rng.uniform([-0.6, -0.45, 1.0], [0.6, 0.45, 1.0], size=(500, 3)) * rng.uniform(
        1, 20, (500, 1)
    )
    px = cam.project(P)
    if model.startswith("opencv") or model == "pinhole":
        K, dist = cam.K, (cam.dist if model != "pinhole" else np.zeros(4))
        ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K, dist)
    else:
        ref, _ = cv2.fisheye.projectPoints(
            P.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, np.array(FISHEYE_DIST)
        )
    assert np.abs(px - ref.reshape(-1, 2)).max() < 1e-9
    # project o unproject and unproject o project
    U = cam.pixels_to_bearings(px)
    Pn = P / np.linalg.norm(P, axis=1, keepdims=True)
    assert np.abs(U - Pn).max() < 1e-12
    assert np.abs(cam.project(U) - px).max() < 1e-9


def test_pinhole_skew_is_K(rng):
    cam = sospnp.Camera("pinhole", fx=FX, fy=FY, cx=CX, cy=CY, skew=1.5)
    P = rng.uniform([-1, -1, 2], [1, 1, 5], size=(50, 3))
    h = P @ cam.K.T
    assert np.abs(cam.project(P) - h[:, :2] / h[:, 2:]).max() < 1e-10
    U = cam.pixels_to_bearings(cam.project(P))
    assert np.abs(U - P / np.linalg.norm(P, axis=1, keepdims=True)).max() < 1e-13


def test_fisheye_beyond_90_degrees_round_trip():
    cam = sospnp.Camera("fisheye", fx=300, fy=300, cx=500, cy=500, dist=[0.01, -0.002, 0.0, 0.0])
    th = np.linspace(0.0, np.radians(110), 50)
    ph = np.linspace(0, 2 * np.pi, 50)
    U = np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])
    px = cam.project(U)
    assert np.abs(cam.pixels_to_bearings(px) - U).max() < 1e-12


def test_bearing_camera_and_from_K():
    cam = sospnp.Camera("bearing")
    b = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 1.0]])
    assert np.allclose(cam.pixels_to_bearings(b), b / np.linalg.norm(b, axis=1, keepdims=True))
    assert np.allclose(cam.project(b), b / np.linalg.norm(b, axis=1, keepdims=True))
    K = np.array([[800.0, 0.5, 320], [0, 805, 240], [0, 0, 1]])
    c = sospnp.Camera.from_K(K)
    assert c.model == "pinhole" and np.array_equal(c.K, K)
    c2 = sospnp.Camera.from_K(K, dist=[0.1, 0, 0, 0])
    assert c2.model == "opencv" and c2.dist.tolist() == [0.1, 0, 0, 0]
    px = np.array([[100.0, 50.0], [320, 240]])
    ref = np.column_stack([px, np.ones(2)]) @ np.linalg.inv(K).T
    assert np.allclose(
        c.pixels_to_bearings(px), ref / np.linalg.norm(ref, axis=1, keepdims=True), atol=1e-15
    )


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        (dict(model="kannala"), "model"),
        (dict(model="opencv", fx=1, fy=1, dist=[0.1, 0.2, 0.3]), "4, 5, 8, 12 or 14"),
        (dict(model="fisheye", fx=1, fy=1, dist=[0.1]), "k1..k4"),
        (dict(model="pinhole", fx=1, fy=1, dist=[0.1, 0, 0, 0]), "pinhole"),
        (dict(model="pinhole", fx=0, fy=1), "non-zero"),
        (dict(model="pinhole", fx=np.nan, fy=1), "finite"),
    ],
)
def test_invalid_cameras(kwargs, msg):
    model = kwargs.pop("model")
    with pytest.raises(ValueError, match=msg):
        sospnp.Camera(model, **kwargs)


def test_solve_pnp_with_camera_distortion(rng):
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = np.array([0.1, -0.2, 6.0])
    X = rng.uniform(-1, 1, (30, 3))
    cam = sospnp.Camera("opencv", fx=FX, fy=FY, cx=CX, cy=CY, dist=OPENCV_DISTS[5])
    px = cam.project(X @ R.T + t)
    res = sospnp.solve_pnp(X, px, camera=cam)
    assert res.certified
    assert O.rotation_angle_between(res.R, R) < 1e-9
    assert np.abs(res.t - t).max() < 1e-8
    with pytest.raises(ValueError, match="camera"):
        sospnp.solve_pnp(X, px, cam.K, camera=cam)


# -- the fast inversion: every model, high-iteration OpenCV references, no-inverse cases -------


def tight_fisheye():
    return (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)


@pytest.mark.parametrize("nd", [4, 5, 8, 12, 14])
def test_opencv_undistort_random_pixels_many_points(nd, rng):
    """Random pixels (the blocked path in blocks of 16 and a ragged tail) against
    cv2.undistortPoints with 1000 iterations; bearings of unit norm."""
    dist = np.array(OPENCV_DISTS[nd])
    cam = sospnp.Camera("opencv", fx=FX, fy=FY, cx=CX, cy=CY, skew=0.0, dist=dist)
    px = rng.uniform([0, 0], [W, H], size=(1013, 2))
    U = cam.pixels_to_bearings(px)
    assert U.shape == (1013, 3) and U.dtype == np.float64
    assert np.abs(np.linalg.norm(U, axis=1) - 1).max() < 1e-15
    ref = cv2.undistortPoints(px.reshape(-1, 1, 2), cam.K, dist, criteria=tight()).reshape(-1, 2)
    assert np.abs(normalised(U) - ref).max() < 1e-9
    # each point alone (no block neighbours) gives the same bearing
    one = np.array([cam.pixels_to_bearings(px[i : i + 1])[0] for i in range(0, 1013, 97)])
    assert np.abs(one - U[::97]).max() < 1e-15


def test_fisheye_undistort_random_pixels_against_cv2(rng):
    K = np.array([[420.0, 0, 640.2], [0, 421.0, 480.7], [0, 0, 1.0]])
    D = np.array(FISHEYE_DIST)
    cam = sospnp.Camera("fisheye", fx=420.0, fy=421.0, cx=640.2, cy=480.7, dist=D)
    px = rng.uniform([200, 150], [1080, 810], size=(999, 2))  # theta < 90 deg
    U = cam.pixels_to_bearings(px)
    assert (U[:, 2] > 0).all()
    assert np.abs(np.linalg.norm(U, axis=1) - 1).max() < 1e-15
    ref = cv2.fisheye.undistortPoints(px.reshape(-1, 1, 2), K, D, criteria=tight_fisheye()).reshape(
        -1, 2
    )
    assert np.abs(normalised(U) - ref).max() < 1e-9


def test_undistort_gives_nan_beyond_the_fold():
    """k1 = -0.5: r (1 - 0.5 r^2) increases only up to r = 1/sqrt(1.5), where r_d = 0.544; a
    pixel beyond has no undistorted point on the camera's branch: NaN, not a wrong answer."""
    cam = sospnp.Camera("opencv", fx=500, fy=500, cx=0, cy=0, dist=[-0.5, 0, 0, 0])
    r_fold = 1 / np.sqrt(1.5)
    rd_max = r_fold * (1 - 0.5 * r_fold**2)
    inside = np.array([[500 * 0.99 * rd_max, 0.0], [0.0, -500 * 0.5 * rd_max]])
    U = cam.pixels_to_bearings(inside)
    assert np.isfinite(U).all()
    assert np.abs(cam.project(U) - inside).max() < 1e-9
    assert normalised(U)[:, 0].max() < r_fold
    outside = np.array([[500 * 1.05 * rd_max, 0.0], [300.0, 300.0]])
    assert np.isnan(cam.pixels_to_bearings(outside)).all()


def test_rational_pole_and_fisheye_beyond_pi_give_nan():
    # radial = 1 / (1 - r2): a pole at r = 1; the inverse comes from r < 1 (den > 0)
    cam = sospnp.Camera("opencv", fx=100, fy=100, cx=0, cy=0, dist=[0, 0, 0, 0, 0, -1.0, 0, 0])
    px = np.array([[50.0, 0.0], [0.0, 80.0]])
    U = cam.pixels_to_bearings(px)
    assert np.isfinite(U).all()
    assert np.abs(normalised(U)).max() < 1
    assert np.abs(cam.project(U) - px).max() < 1e-9
    # fisheye: theta_d = theta on [0, pi]; r_d > pi has no inverse
    fe = sospnp.Camera("fisheye", fx=100, fy=100, cx=0, cy=0, dist=[0, 0, 0, 0])
    U = fe.pixels_to_bearings(np.array([[100 * 3.0, 0.0], [100 * 3.3, 0.0]]))
    assert np.abs(U[0] - [np.sin(3.0), 0, np.cos(3.0)]).max() < 1e-15
    assert np.isnan(U[1]).all()


def test_thin_prism_fisheye_round_trip(rng):
    cam = sospnp.Camera(
        "thin_prism_fisheye",
        fx=300,
        fy=302,
        cx=320,
        cy=240,
        dist=[0.05, -0.012, 6e-4, -4e-4, 0.003, -6e-4, 5e-4, -3e-4],
    )
    th = rng.uniform(0, np.radians(100), 500)
    ph = rng.uniform(0, 2 * np.pi, 500)
    U = np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])
    px = cam.project(U)
    assert np.abs(cam.pixels_to_bearings(px) - U).max() < 1e-12


def test_tilt_is_cv2s_and_validated(rng):
    with pytest.raises(ValueError, match="tilt"):
        sospnp.Camera("opencv", fx=FX, fy=FY, dist=[0] * 12 + [2.0, 0.0])
    dist = np.array([0.0] * 12 + [0.05, -0.03])
    cam = sospnp.Camera("opencv", fx=FX, fy=FY, cx=CX, cy=CY, dist=dist)
    P = rng.uniform([-1, -1, 2], [1, 1, 5], size=(100, 3))
    ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), cam.K, dist)
    assert np.abs(cam.project(P) - ref.reshape(-1, 2)).max() < 1e-9


# -- the fixed-step vectorised inversion: round trips over and beyond the image, folds --------

ALL_MODELS = {
    "opencv k1": ("opencv", 900.0, [-0.28, 0, 0, 0]),
    "opencv k1 k2": ("opencv", 900.0, [-0.12, 0.03, 0, 0]),
    **{f"opencv {nd}": ("opencv", 900.0, OPENCV_DISTS[nd]) for nd in OPENCV_DISTS},
    "fisheye": ("fisheye", 420.0, FISHEYE_DIST),
    "thin_prism_fisheye": (
        "thin_prism_fisheye",
        420.0,
        [0.05, -0.012, 6e-4, -4e-4, 0.003, -6e-4, 5e-4, -3e-4],
    ),
}


@pytest.mark.parametrize("name", list(ALL_MODELS))
def test_round_trip_over_and_beyond_the_image(name):
    """project(pixels_to_bearings(px)) = px to ~1e-12 px on a 4 px grid over the image and a
    300 px margin beyond it, wherever a bearing exists (every pixel of the image itself but the
    k1-only camera's corners, which lie beyond its fold); against cv2 with 1000 iterations."""
    model, f, dist = ALL_MODELS[name]
    cam = sospnp.Camera(model, fx=f, fy=f * 1.01, cx=CX, cy=CY, dist=dist)
    u, v = np.meshgrid(np.arange(-300, W + 301, 4.0), np.arange(-300, H + 301, 4.0))
    px = np.column_stack([u.ravel(), v.ravel()])
    U = cam.pixels_to_bearings(px)
    ok = np.isfinite(U).all(axis=1)
    inside = (px[:, 0] >= 0) & (px[:, 0] <= W) & (px[:, 1] >= 0) & (px[:, 1] <= H)
    assert ok[inside].mean() > 0.9
    if name != "opencv k1":
        assert ok[inside].all()
    assert np.abs(np.linalg.norm(U[ok], axis=1) - 1).max() < 1e-15
    err = np.abs(cam.project(U[ok]) - px[ok]).max()
    assert err < 3e-12, f"round trip {err:.2e} px"
    if model == "opencv" and name != "opencv k1":  # cv2's fixed point stalls near a fold
        sel = ok & inside
        ref = cv2.undistortPoints(
            px[sel].reshape(-1, 1, 2), cam.K, np.array(dist), criteria=tight()
        ).reshape(-1, 2)
        assert np.abs(normalised(U[sel]) - ref).max() < 1e-9


@pytest.mark.parametrize("model, k1", [("opencv", -0.28), ("fisheye", -0.1)])
def test_nan_exactly_beyond_the_fold(model, k1):
    """r_d = r (1 + k1 r^2), k1 < 0, folds at r = 1 / sqrt(-3 k1) (for the fisheye model r is
    theta): every pixel with r_d below the fold's r_d gets the bearing on the camera's branch
    (r < r_fold, same direction as the pixel), every pixel beyond gets NaN."""
    rf = 1 / np.sqrt(-3 * k1)
    rdmax = rf * (1 + k1 * rf**2)
    cam = sospnp.Camera(model, fx=500, fy=500, cx=0, cy=0, dist=[k1, 0, 0, 0])
    rng = np.random.default_rng(3)
    rd = rng.uniform(0, 1.5 * rdmax, 4000)
    rd = rd[np.abs(rd - rdmax) > 1e-6]
    phi = rng.uniform(0, 2 * np.pi, len(rd))
    px = 500 * rd[:, None] * np.column_stack([np.cos(phi), np.sin(phi)])
    U = cam.pixels_to_bearings(px)
    beyond = rd > rdmax
    assert np.isnan(U[beyond]).all()
    assert np.isfinite(U[~beyond]).all()
    rho = np.hypot(U[~beyond, 0], U[~beyond, 1])
    r = np.arctan2(rho, U[~beyond, 2]) if model == "fisheye" else rho / U[~beyond, 2]
    assert (r < rf).all()
    assert np.abs(r * (1 + k1 * r**2) - rd[~beyond]).max() < 1e-14
    assert ((U[~beyond, :2] * px[~beyond]).sum(axis=1) >= 0).all()


@pytest.mark.parametrize("nd", [5, 14])
def test_pixels_as_they_are_and_converted_agree(nd, rng):
    # C-contiguous float64 (n, 2) pixels go to C++ as they are; anything else through _rows: the
    # same bits, the same order; a row of NaN is refused either way
    cam = sospnp.Camera("opencv", fx=FX, fy=FY, cx=CX, cy=CY, dist=OPENCV_DISTS[nd])
    px = rng.uniform([0, 0], [W, H], size=(301, 2))
    fast = cam.pixels_to_bearings(px)
    assert fast.shape == (301, 3) and fast.dtype == np.float64 and fast.flags.c_contiguous
    assert np.isfinite(fast).all()
    for other in (
        np.asfortranarray(px),
        px.tolist(),
        np.ascontiguousarray(px.T).T,
        np.repeat(px, 2, axis=0)[::2],
    ):
        assert np.array_equal(cam.pixels_to_bearings(other), fast)
    one = cam.pixels_to_bearings(px[7])
    assert one.shape == (1, 3) and np.array_equal(one[0], fast[7])
    bad = px.copy()
    bad[3, 1] = np.nan
    for arr in (bad, bad.tolist()):
        with pytest.raises(ValueError, match="points2d"):
            cam.pixels_to_bearings(arr)
    with pytest.raises(ValueError, match="points2d"):
        sospnp.Camera("bearing").pixels_to_bearings(px)
