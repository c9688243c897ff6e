"""COLMAP camera models and pycolmap interop.

Every model is checked against an independent numpy reimplementation of COLMAP's formulas
(sensor/models.h: ImgFromCam, always run) and, where pycolmap is installed, against pycolmap's
own img_from_cam / cam_from_img over the whole image (1e-9)."""

import os

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")

W, H = 640, 480

# model -> params (COLMAP order), moderately strong distortion over a 640 x 480 image
MODELS = {
    "SIMPLE_PINHOLE": [520.0, 321.5, 238.2],
    "PINHOLE": [520.0, 515.0, 321.5, 238.2],
    "SIMPLE_RADIAL": [520.0, 321.5, 238.2, -0.12],
    "RADIAL": [520.0, 321.5, 238.2, -0.15, 0.04],
    "OPENCV": [520.0, 515.0, 321.5, 238.2, -0.2, 0.05, 1.1e-3, -7e-4],
    "FULL_OPENCV": [
        520.0,
        515.0,
        321.5,
        238.2,
        -0.22,
        0.06,
        8e-4,
        1.2e-3,
        -0.01,
        0.04,
        0.01,
        0.002,
    ],
    "SIMPLE_FISHEYE": [290.0, 321.5, 238.2],
    "FISHEYE": [290.0, 293.0, 321.5, 238.2],
    "OPENCV_FISHEYE": [290.0, 293.0, 321.5, 238.2, 0.05, -0.012, 0.003, -6e-4],
    "SIMPLE_RADIAL_FISHEYE": [290.0, 321.5, 238.2, 0.04],
    "RADIAL_FISHEYE": [290.0, 321.5, 238.2, 0.04, -0.01],
    "THIN_PRISM_FISHEYE": [
        290.0,
        293.0,
        321.5,
        238.2,
        0.05,
        -0.012,
        6e-4,
        -4e-4,
        0.003,
        -6e-4,
        5e-4,
        -3e-4,
    ],
    "FOV": [520.0, 515.0, 321.5, 238.2, 0.9],
    "SIMPLE_DIVISION": [520.0, 321.5, 238.2, -0.15],
    "DIVISION": [520.0, 515.0, 321.5, 238.2, 0.1],
    "EUCM": [400.0, 405.0, 321.5, 238.2, 0.6, 1.1],
    "RAD_TAN_THIN_PRISM_FISHEYE": [
        290.0,
        293.0,
        321.5,
        238.2,
        0.05,
        -0.01,
        0.002,
        -1e-4,
        1e-5,
        -1e-6,
        6e-4,
        -4e-4,
        5e-4,
        -3e-4,
        2e-4,
        -1e-4,
    ],
}


# -- an independent numpy transcription of COLMAP's ImgFromCam ---------------------------------


def colmap_img_from_cam(model, p, P):
    P = np.asarray(P, float)
    u, v = P[:, 0] / P[:, 2], P[:, 1] / P[:, 2]
    single = model in (
        "SIMPLE_PINHOLE",
        "SIMPLE_RADIAL",
        "RADIAL",
        "SIMPLE_FISHEYE",
        "SIMPLE_RADIAL_FISHEYE",
        "RADIAL_FISHEYE",
        "SIMPLE_DIVISION",
    )
    if single:
        fx = fy = p[0]
        cx, cy, e = p[1], p[2], p[3:]
    else:
        fx, fy, cx, cy, e = p[0], p[1], p[2], p[3], p[4:]
    if "FISHEYE" in model:
        r = np.hypot(u, v)
        th = np.arctan(r)
        g = np.where(r > 1e-15, th / np.where(r > 0, r, 1), 1.0)
        uu, vv = u * g, v * g
        t2 = th * th
        if model in ("SIMPLE_FISHEYE", "FISHEYE"):
            x, y = uu, vv
        elif model == "RAD_TAN_THIN_PRISM_FISHEYE":
            k, (p0, p1), (s0, s1, s2, s3) = e[:6], e[6:8], e[8:]
            t2 = uu * uu + vv * vv
            rad = 1 + sum(k[i] * t2 ** (i + 1) for i in range(6))
            a, b = rad * uu, rad * vv
            q2 = a * a + b * b
            x = a + 2 * p1 * a * b + p0 * (q2 + 2 * a * a) + s0 * q2 + s1 * q2 * q2
            y = b + 2 * p0 * a * b + p1 * (q2 + 2 * b * b) + s2 * q2 + s3 * q2 * q2
        elif model == "THIN_PRISM_FISHEYE":
            k1, k2, p1, p2, k3, k4, sx1, sy1 = e
            r2 = uu * uu + vv * vv
            radial = k1 * r2 + k2 * r2**2 + k3 * r2**3 + k4 * r2**4
            x = uu + uu * radial + 2 * p1 * uu * vv + p2 * (r2 + 2 * uu * uu) + sx1 * r2
            y = vv + vv * radial + 2 * p2 * uu * vv + p1 * (r2 + 2 * vv * vv) + sy1 * r2
        else:
            k = list(e) + [0.0] * (4 - len(e))
            thd = th * (1 + k[0] * t2 + k[1] * t2**2 + k[2] * t2**3 + k[3] * t2**4)
            s = np.where(r > 1e-15, thd / np.where(r > 0, r, 1), 1.0)
            x, y = u * s, v * s
    else:
        r2 = u * u + v * v
        if model in ("SIMPLE_PINHOLE", "PINHOLE"):
            x, y = u, v
        elif model == "SIMPLE_RADIAL":
            x, y = u * (1 + e[0] * r2), v * (1 + e[0] * r2)
        elif model == "RADIAL":
            rad = e[0] * r2 + e[1] * r2 * r2
            x, y = u + u * rad, v + v * rad
        elif model == "OPENCV":
            k1, k2, p1, p2 = e
            rad = k1 * r2 + k2 * r2 * r2
            x = u + u * rad + 2 * p1 * u * v + p2 * (r2 + 2 * u * u)
            y = v + v * rad + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)
        elif model == "FULL_OPENCV":
            k1, k2, p1, p2, k3, k4, k5, k6 = e
            rad = (1 + k1 * r2 + k2 * r2**2 + k3 * r2**3) / (1 + k4 * r2 + k5 * r2**2 + k6 * r2**3)
            x = u * rad + 2 * p1 * u * v + p2 * (r2 + 2 * u * u)
            y = v * rad + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)
        elif model == "FOV":
            om = e[0]
            if om * om < 1e-4:
                f = om * om * r2 / 3 - om * om / 12 + 1
            else:
                r = np.sqrt(r2)
                small = r2 < 1e-4
                th = np.tan(om / 2)
                f = np.where(
                    small,
                    -2 * th * (4 * r2 * th * th - 3) / (3 * om),
                    np.arctan(r * 2 * th) / (np.where(small, 1, r) * om),
                )
            x, y = u * f, v * f
        elif model in ("SIMPLE_DIVISION", "DIVISION"):
            rho2 = P[:, 0] ** 2 + P[:, 1] ** 2
            rr = 2 / (P[:, 2] + np.sqrt(P[:, 2] ** 2 - 4 * rho2 * e[0]))
            x, y = rr * P[:, 0], rr * P[:, 1]
        elif model == "EUCM":
            al, be = e
            den = (
                al * np.sqrt(be * (P[:, 0] ** 2 + P[:, 1] ** 2) + P[:, 2] ** 2) + (1 - al) * P[:, 2]
            )
            x, y = P[:, 0] / den, P[:, 1] / den
        else:
            raise AssertionError(model)
    return np.column_stack([fx * x + cx, fy * y + cy])


def image_grid(step=16):
    u, v = np.meshgrid(np.arange(0.5, W, step), np.arange(0.5, H, step))
    return np.column_stack([u.ravel(), v.ravel()])


def points_in_view(cam, rng, n=400):
    """Camera-frame points whose pixels lie in the image (from random pixels and depths)."""
    px = rng.uniform([0, 0], [W, H], size=(n, 2))
    U = cam.pixels_to_bearings(px)
    return U * rng.uniform(0.5, 30.0, (n, 1)), px


@pytest.mark.parametrize("model", sorted(MODELS))
def test_model_matches_numpy_colmap_formulas(model, rng):
    p = MODELS[model]
    cam = sospnp.Camera.from_colmap(model, W, H, p)
    P, px = points_in_view(cam, rng)
    assert np.isfinite(P).all()
    ref = colmap_img_from_cam(model, p, P)
    assert np.abs(cam.project(P) - ref).max() < 1e-9
    # the bearings of the pixels are the exact inverse of COLMAP's projection
    assert np.abs(ref - px).max() < 1e-9
    # and over the whole image grid
    g = image_grid()
    U = cam.pixels_to_bearings(g)
    assert np.isfinite(U).all()
    assert np.abs(colmap_img_from_cam(model, p, U) - g).max() < 1e-9


def test_model_mapping_and_errors():
    c = sospnp.Camera.from_colmap("SIMPLE_RADIAL", W, H, [500, 320, 240, 0.1])
    assert c.model == "opencv" and c.fx == c.fy == 500 and c.dist.tolist() == [0.1, 0, 0, 0]
    c = sospnp.Camera.from_colmap("radial_fisheye", W, H, [300, 320, 240, 0.1, 0.2])
    assert c.model == "fisheye" and c.dist.tolist() == [0.1, 0.2, 0, 0]
    c = sospnp.Camera.from_colmap("THIN_PRISM_FISHEYE", W, H, MODELS["THIN_PRISM_FISHEYE"])
    assert c.model == "thin_prism_fisheye" and len(c.dist) == 8
    with pytest.raises(ValueError, match="EQUIRECTANGULAR.*not supported"):
        sospnp.Camera.from_colmap("EQUIRECTANGULAR", W, H, [W, H])
    for model, name in (
        ("FOV", "fov"),
        ("SIMPLE_DIVISION", "division"),
        ("DIVISION", "division"),
        ("EUCM", "eucm"),
        ("RAD_TAN_THIN_PRISM_FISHEYE", "rad_tan_thin_prism_fisheye"),
    ):
        c = sospnp.Camera.from_colmap(model, W, H, MODELS[model])
        assert c.model == name
    with pytest.raises(ValueError, match="eucm.*alpha in"):
        sospnp.Camera.from_colmap("EUCM", W, H, [400, 400, 320, 240, 1.5, 1.0])
    with pytest.raises(ValueError, match="takes 16 params"):
        sospnp.Camera.from_colmap("RAD_TAN_THIN_PRISM_FISHEYE", W, H, [400, 400, 320, 240])
    with pytest.raises(ValueError, match="takes 4 params"):
        sospnp.Camera.from_colmap("SIMPLE_RADIAL", W, H, [500, 320, 240])
    with pytest.raises(ValueError, match="width and height"):
        sospnp.Camera.from_colmap("PINHOLE", 0, H, [500, 500, 320, 240])
    with pytest.raises(ValueError, match="width"):
        sospnp.Camera.from_colmap("PINHOLE", 640.5, H, [500, 500, 320, 240])


# -- against pycolmap ---------------------------------------------------------------------------


@pytest.mark.parametrize("model", sorted(MODELS))
def test_model_matches_pycolmap_over_the_image(model, rng):
    pycolmap = pytest.importorskip("pycolmap")
    p = MODELS[model]
    pc = pycolmap.Camera(model=model, width=W, height=H, params=p)
    cam = sospnp.Camera.from_pycolmap(pc)
    assert cam == sospnp.Camera.from_colmap(model, W, H, p)
    P, _ = points_in_view(cam, rng)
    assert np.abs(cam.project(P) - pc.img_from_cam(P)).max() < 1e-9
    g = image_grid()
    U = cam.pixels_to_bearings(g)
    ref = pc.cam_from_img(g)  # normalised (x/z, y/z)
    assert np.isfinite(ref).all() and (U[:, 2] > 0).all()
    err = np.abs(U[:, :2] / U[:, 2:] - ref).max()
    assert err < 1e-9, f"{model}: max |ours - pycolmap.cam_from_img| = {err:.2e}"


def _tiny_model(rng):
    """A small scene seen by two images of one SIMPLE_RADIAL camera, with an unobserved 2D point
    and outlier-free observations (exact projections + 0.3 px noise)."""
    cam = sospnp.Camera.from_colmap("SIMPLE_RADIAL", W, H, [510.0, 320.0, 240.0, -0.08])
    X = rng.uniform([-2, -1.5, 4], [2, 1.5, 8], size=(40, 3))
    poses = []
    for k in range(2):
        ang = rng.normal(size=3) * 0.1
        th = np.linalg.norm(ang)
        a = ang / th
        Kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        R = np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx
        t = np.array([0.2 * k, -0.1, 0.3]) - R @ np.array([0, 0, 0.0])
        px = cam.project(X @ R.T + t) + rng.normal(0, 0.3, (len(X), 2))
        poses.append((R, t, px))
    return cam, X, poses


def _R_to_quat(R):
    from sospnp.cv import rodrigues

    r = rodrigues(R).ravel()
    th = np.linalg.norm(r)
    a = r / th
    return np.concatenate([[np.cos(th / 2)], np.sin(th / 2) * a])


def _write_text_model(path, cam, X, poses, observed):
    os.makedirs(path, exist_ok=True)
    with open(os.path.join(path, "cameras.txt"), "w") as f:
        f.write(
            "# Camera list\n1 SIMPLE_RADIAL %d %d %.17g %.17g %.17g %.17g\n"
            % (W, H, cam.fx, cam.cx, cam.cy, cam.dist[0])
        )
    with open(os.path.join(path, "images.txt"), "w") as f:
        f.write("# Image list\n")
        for k, (R, t, px) in enumerate(poses):
            q = _R_to_quat(R)
            f.write(
                "%d %s %s 1 img%d.png\n"
                % (k + 1, " ".join("%.17g" % v for v in q), " ".join("%.17g" % v for v in t), k)
            )
            row = []
            for i in range(len(X)):
                pid = i + 1 if observed[k][i] else -1
                row.append("%.17g %.17g %d" % (px[i, 0], px[i, 1], pid))
            f.write(" ".join(row) + "\n")
    with open(os.path.join(path, "points3D.txt"), "w") as f:
        f.write("# 3D point list\n")
        for i, P in enumerate(X):
            track = " ".join("%d %d" % (k + 1, i) for k in range(len(poses)) if observed[k][i])
            f.write("%d %.17g %.17g %.17g 128 128 128 0.5 %s\n" % (i + 1, *P, track))


def test_text_model_observations_solve(tmp_path, rng):
    cam, X, poses = _tiny_model(rng)
    observed = [np.ones(len(X), bool) for _ in poses]
    observed[1][[3, 7, 11]] = False
    _write_text_model(tmp_path, cam, X, poses, observed)
    from sospnp.colmap import read_text_correspondences

    c = read_text_correspondences(tmp_path, "img1.png")
    assert c.points3d.shape == (37, 3) and c.points2d.shape == (37, 2)
    assert c.camera == cam
    assert np.array_equal(c.point2D_idxs, np.flatnonzero(observed[1]))
    assert np.allclose(c.R, poses[1][0], atol=1e-12) and np.allclose(c.t, poses[1][1])
    res = sospnp.solve_pnp(c.points3d, c.points2d, camera=c.camera, refine="lm")
    assert res.certified
    assert np.abs(res.R - poses[1][0]).max() < 2e-3 and np.abs(res.t - poses[1][1]).max() < 2e-2
    c0 = read_text_correspondences(tmp_path, 1)
    assert len(c0.points3d) == 40


def test_pycolmap_model_and_rigid3d(tmp_path, rng):
    pycolmap = pytest.importorskip("pycolmap")
    from sospnp.colmap import image_correspondences, read_text_correspondences, to_rigid3d

    cam, X, poses = _tiny_model(rng)
    observed = [np.ones(len(X), bool) for _ in poses]
    observed[0][[0, 5]] = False
    _write_text_model(tmp_path, cam, X, poses, observed)
    rec = pycolmap.Reconstruction(str(tmp_path))
    for name in ("img0.png", "img1.png"):
        a = image_correspondences(rec, name)
        b = read_text_correspondences(tmp_path, name)
        assert np.array_equal(a.points3d, b.points3d) and np.array_equal(a.points2d, b.points2d)
        assert np.array_equal(a.point3D_ids, b.point3D_ids) and a.camera == b.camera
        assert np.allclose(a.R, b.R, atol=1e-12) and np.allclose(a.t, b.t, atol=1e-12)
        res = sospnp.solve_pnp(a.points3d, a.points2d, camera=a.camera, refine="lm")
        rigid = to_rigid3d(res)
        M = np.asarray(rigid.matrix())
        assert np.allclose(M[:, :3], res.R, atol=1e-12) and np.allclose(M[:, 3], res.t)
        # pycolmap's reprojection through the sospnp pose equals sospnp's own
        pc = rec.camera(1)
        Xc = a.points3d @ M[:, :3].T + M[:, 3]
        assert np.abs(pc.img_from_cam(Xc) - a.camera.project(Xc)).max() < 1e-9
        assert np.abs(M[:, :3] - a.R).max() < 2e-3
    assert len(image_correspondences(str(tmp_path), 1).points3d) == 38
    with pytest.raises(ValueError, match="image"):
        image_correspondences(rec, "nope.png")


# -- pycolmap's absolute-pose API: sospnp.colmap against pycolmap on the same scenes -------------


def pose_scene(rng, model, n=80, n_out=12, noise=0.4):
    """Points in front of a pycolmap camera of ``model``; the first ``n_out`` pixels moved by
    40-90 px (outliers far beyond the 12 px threshold), the others with ``noise`` px noise."""
    pycolmap = pytest.importorskip("pycolmap")
    cam = pycolmap.Camera(model=model, width=W, height=H, params=MODELS[model])
    uv = rng.uniform([40, 40], [W - 40, H - 40], (n, 2))
    z = rng.uniform(3, 9, n)
    rays = np.asarray(cam.cam_from_img(uv))
    Xc = np.column_stack([rays[:, :2], np.ones(n)]) * z[:, None]
    ang = rng.normal(size=3) * 0.3
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec(ang).as_matrix()
    t = rng.normal(size=3)
    X = (Xc - t) @ R
    px = uv + rng.normal(0, noise, (n, 2))
    px[:n_out] += rng.choice([-1, 1], (n_out, 2)) * rng.uniform(40, 90, (n_out, 2))
    return cam, X, px, R, t


def cauchy_cost(cam, X, px, R, t, scale=1.0):
    """COLMAP's refinement cost: sum of Ceres' CauchyLoss b log(1 + s / b), b = scale^2, of the
    squared pixel residuals s."""
    r = np.asarray(cam.img_from_cam(X @ R.T + t)) - px
    s = np.sum(r * r, axis=1)
    return float(np.sum(scale**2 * np.log1p(s / scale**2)))


def rot_angle(R1, R2):
    c = (np.trace(R1.T @ R2) - 1) / 2
    return float(np.arccos(np.clip(c, -1, 1)))


@pytest.mark.parametrize(
    "model",
    [
        "SIMPLE_PINHOLE",
        "SIMPLE_RADIAL",
        "OPENCV",
        "OPENCV_FISHEYE",
        "THIN_PRISM_FISHEYE",
        "FOV",
        "DIVISION",
        "EUCM",
        "RAD_TAN_THIN_PRISM_FISHEYE",
    ],
)
def test_estimate_and_refine_absolute_pose_matches_pycolmap(model, rng):
    pycolmap = pytest.importorskip("pycolmap")
    import sospnp.colmap as sc

    cam, X, px, R, t = pose_scene(rng, model)
    ref = pycolmap.estimate_and_refine_absolute_pose(px, X, cam, return_covariance=True)
    ours = sc.estimate_and_refine_absolute_pose(px, X, cam, return_covariance=True)
    assert set(ours) == set(ref)
    assert ours["num_inliers"] == ref["num_inliers"] == len(X) - 12
    assert np.array_equal(ours["inlier_mask"], ref["inlier_mask"])
    assert ours["inlier_mask"].dtype == ref["inlier_mask"].dtype
    Ro, to = sc.from_rigid3d(ours["cam_from_world"])
    Rr, tr = sc.from_rigid3d(ref["cam_from_world"])
    # the same Cauchy-loss optimum on the same inliers, up to the solvers' tolerances (COLMAP's
    # gradient_tolerance is 1.0): sospnp's cost no higher
    assert rot_angle(Ro, Rr) < 1e-5 and np.linalg.norm(to - tr) < 1e-4 * (1 + np.linalg.norm(tr))
    m = ref["inlier_mask"]
    assert cauchy_cost(cam, X[m], px[m], Ro, to) <= cauchy_cost(cam, X[m], px[m], Rr, tr) * (
        1 + 1e-9
    )
    assert rot_angle(Ro, R) < 1e-2  # and near the truth
    C, Cr = ours["covariance"], ref["covariance"]
    assert C.shape == Cr.shape == (6, 6)
    # COLMAP's covariance carries its Cauchy weights (sospnp's: unit weights): within a factor
    # ~1.5 on 0.4 px noise at scale 1 px (equal on exact data: the next test)
    assert np.allclose(np.diag(C), np.diag(Cr), rtol=0.5)


def test_estimate_and_refine_matches_pycolmap_covariance_on_exact_data(rng):
    pycolmap = pytest.importorskip("pycolmap")
    import sospnp.colmap as sc

    cam, X, px, _, _ = pose_scene(rng, "SIMPLE_RADIAL", n=40, n_out=0, noise=0.0)
    ref = pycolmap.estimate_and_refine_absolute_pose(px, X, cam, return_covariance=True)
    ours = sc.estimate_and_refine_absolute_pose(px, X, cam, return_covariance=True)
    assert np.allclose(ours["covariance"], ref["covariance"], rtol=1e-4, atol=1e-12)


def test_estimate_absolute_pose_and_refine_separately(rng):
    pycolmap = pytest.importorskip("pycolmap")
    import sospnp.colmap as sc

    cam, X, px, R, t = pose_scene(rng, "OPENCV")
    opts = pycolmap.AbsolutePoseEstimationOptions()
    opts.ransac.max_error = 8.0
    est_o = sc.estimate_absolute_pose(px, X, cam, opts)
    est_r = pycolmap.estimate_absolute_pose(px, X, cam, opts)
    assert set(est_o) == set(est_r)
    assert np.array_equal(est_o["inlier_mask"], est_r["inlier_mask"])
    # refine pycolmap's RANSAC pose with each refiner: the same optimum
    ro = sc.refine_absolute_pose(est_r["cam_from_world"], px, X, est_r["inlier_mask"], cam)
    rr = pycolmap.refine_absolute_pose(est_r["cam_from_world"], px, X, est_r["inlier_mask"], cam)
    assert set(ro) == set(rr) == {"cam_from_world"}
    Ro, to = sc.from_rigid3d(ro["cam_from_world"])
    Rr, tr = sc.from_rigid3d(rr["cam_from_world"])
    assert rot_angle(Ro, Rr) < 1e-5 and np.linalg.norm(to - tr) < 1e-4 * (1 + np.linalg.norm(tr))
    m = est_r["inlier_mask"]
    assert cauchy_cost(cam, X[m], px[m], Ro, to) <= cauchy_cost(cam, X[m], px[m], Rr, tr) * (
        1 + 1e-9
    )


def test_absolute_pose_api_errors(rng):
    pycolmap = pytest.importorskip("pycolmap")
    import sospnp.colmap as sc

    cam, X, px, _, _ = pose_scene(rng, "SIMPLE_RADIAL", n=20, n_out=0)
    with pytest.raises(ValueError, match="points2D: expected 20 rows"):
        sc.estimate_absolute_pose(px[:10], X, cam)
    opts = pycolmap.AbsolutePoseEstimationOptions()
    opts.estimate_focal_length = True
    with pytest.raises(ValueError, match="estimation_options: estimate_focal_length"):
        sc.estimate_absolute_pose(px, X, cam, opts)
    with pytest.raises(ValueError, match="inlier_mask: expected 20"):
        sc.refine_absolute_pose(pycolmap.Rigid3d(), px, X, np.ones(5, bool), cam)
    with pytest.raises(TypeError, match="estimation_options"):
        sc.estimate_absolute_pose(px, X, cam, 3)
    # 3 points: a pose with 3 inliers, as pycolmap; 2: None
    for f in (sc, pycolmap):
        r = f.estimate_absolute_pose(px[:3], X[:3], cam)
        assert r is not None and r["num_inliers"] == 3
    assert sc.estimate_absolute_pose(px[:2], X[:2], cam) is None
