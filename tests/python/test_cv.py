"""sospnp.cv: the OpenCV drop-ins against cv2 itself: same shapes and dtypes returned for every
input layout and distCoeffs length, poses within tolerance of OpenCV's on well-posed input
(random and planar scenes), and the documented case where sospnp is better (a certified
optimum where OpenCV's ITERATIVE / EPnP stop in a worse local minimum)."""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
cv2 = pytest.importorskip("cv2")
scv = pytest.importorskip("sospnp.cv")

import oracles as O  # noqa: E402

K = np.array([[800.0, 0.0, 321.0], [0.0, 805.0, 239.0], [0.0, 0.0, 1.0]])
DISTS = {
    0: None,
    4: [-0.21, 0.06, 9e-4, -6e-4],
    5: [-0.21, 0.06, 9e-4, -6e-4, -0.01],
    8: [-0.2, 0.05, 6e-4, 1e-3, -0.01, 0.05, 0.01, 0.002],
    12: [-0.2, 0.05, 6e-4, 1e-3, -0.01, 0.05, 0.01, 0.002, 1.5e-3, -4e-4, -1.1e-3, 3e-4],
    14: [
        -0.2,
        0.05,
        6e-4,
        1e-3,
        -0.01,
        0.05,
        0.01,
        0.002,
        1.5e-3,
        -4e-4,
        -1.1e-3,
        3e-4,
        0.01,
        -0.007,
    ],
}


def scene(rng, n, planar=False, noise=0.5, dist=None):
    R = O.quat_to_rotmat(rng.normal(size=4))
    if planar:
        g = rng.uniform(-0.5, 0.5, size=(n, 2))
        X = np.column_stack([g, np.zeros(n)])
        # a board 2-4 m in front, tilted by the random R but facing the camera
        R = O.quat_to_rotmat(np.array([1.0, *rng.normal(0, 0.25, 3)]))
    else:
        X = rng.uniform(-1, 1, size=(n, 3))
    t = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(3, 5)])
    d = np.zeros(4) if dist is None else np.asarray(dist)
    x, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, d)
    x = x.reshape(-1, 2) + rng.normal(0, noise, (n, 2))
    return X, x, R, t


def layouts(X, x):
    yield X, x
    yield X.reshape(-1, 1, 3), x.reshape(-1, 1, 2)
    yield X.astype(np.float32), x.astype(np.float32)
    yield X.reshape(1, -1, 3).astype(np.float32), x.reshape(-1, 1, 2)


def same_types(ours, theirs):
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        assert type(a) is type(b), (type(a), type(b))
        if isinstance(b, np.ndarray):
            assert a.shape == b.shape and a.dtype == b.dtype, (a.shape, b.shape, a.dtype, b.dtype)
        if isinstance(b, tuple):
            same_types(a, b)


def rms(X, x, rvec, tvec, dist):
    p, _ = cv2.projectPoints(X, rvec, tvec, K, np.zeros(4) if dist is None else np.asarray(dist))
    return float(np.linalg.norm(p.reshape(-1, 2) - x) / np.sqrt(2 * len(x)))


@pytest.mark.parametrize("planar", [False, True], ids=["random", "planar"])
@pytest.mark.parametrize("nd", sorted(DISTS))
def test_solvePnP_matches_cv2(nd, planar, rng):
    dist = DISTS[nd]
    X, x, R, t = scene(rng, 30, planar, dist=dist)
    d = None if dist is None else np.asarray(dist)
    ref = cv2.solvePnP(X, x, K, d)
    for Xa, xa in layouts(X, x):
        ours = scv.solvePnP(Xa, xa, K, d)
        same_types(ours, cv2.solvePnP(Xa, xa, K, d))
        assert ours[0] is True
        # ITERATIVE: the same reprojection optimum as OpenCV's (well-posed input)
        assert np.abs(ours[1] - ref[1]).max() < 1e-5, (ours[1].ravel(), ref[1].ravel())
        assert np.abs(ours[2] - ref[2]).max() < 1e-4
        assert O.rotation_angle_between(cv2.Rodrigues(ours[1])[0], R) < 0.02
    # the certified object-space optimum (flags other than ITERATIVE) is SQPnP's optimum; SQPnP
    # is fed sospnp's (converged) undistorted points, as cv2 undistorts with 5 iterations only
    res = scv.solvePnP(X, x, K, d, flags=cv2.SOLVEPNP_SQPNP)
    assert scv.last_result().certified
    U = sospnp.Camera.from_K(K, dist=d).pixels_to_bearings(x)
    sq = cv2.solvePnP(X, U[:, :2] / U[:, 2:], np.eye(3), None, flags=cv2.SOLVEPNP_SQPNP)
    # SQPnP stops at its own tolerance: poses agree to ~1e-4, and the certified cost is no higher
    assert np.abs(res[1] - sq[1]).max() < 5e-4 and np.abs(res[2] - sq[2]).max() < 5e-3
    cert = scv.last_result()
    c_sq = object_space_cost(X, U, cv2.Rodrigues(sq[1])[0], sq[2])
    assert cert.cost <= c_sq * (1 + 1e-9) + cert.gap + 1e-12


@pytest.mark.parametrize("nd", [0, 5, 14])
def test_solvePnPGeneric_matches_cv2(nd, rng):
    dist = DISTS[nd]
    d = None if dist is None else np.asarray(dist)
    X, x, _, _ = scene(rng, 25, dist=dist)
    ours = scv.solvePnPGeneric(X, x, K, d)
    ref = cv2.solvePnPGeneric(X, x, K, d)
    same_types(ours, ref)
    assert ours[0] == ref[0] == 1
    assert np.abs(ours[1][0] - ref[1][0]).max() < 1e-5
    assert np.abs(ours[3] - ref[3]).max() < 1e-6  # OpenCV's RMS definition
    # planar: the certified pose and the mirror twin, like IPPE's two
    Xp, xp, _, _ = scene(rng, 25, planar=True, dist=dist)
    n, rv, tv, err = scv.solvePnPGeneric(Xp, xp, K, d, flags=cv2.SOLVEPNP_IPPE)
    ippe = cv2.solvePnPGeneric(Xp, xp, K, d, flags=cv2.SOLVEPNP_IPPE)
    assert n >= 1 and len(rv) == len(tv) == n and err.shape == (n, 1) and err.dtype == np.float64
    assert all(v.shape == (3, 1) and v.dtype == np.float64 for v in rv + tv)
    # the certified optimum is at least as good on the object-space error as IPPE's poses
    res = scv.last_result()
    assert res.certified
    Up = sospnp.Camera.from_K(K, dist=d).pixels_to_bearings(xp)
    for rv_i, tv_i in zip(ippe[1], ippe[2]):
        c_ippe = object_space_cost(Xp, Up, cv2.Rodrigues(rv_i)[0], tv_i)
        assert res.cost <= c_ippe * (1 + 1e-9) + res.gap + 1e-12


def test_solvePnPRansac_matches_cv2(rng):
    X, x, R, t = scene(rng, 80, noise=0.5, dist=DISTS[5])
    bad = rng.choice(80, 24, replace=False)
    x[bad] += rng.uniform(-80, 80, (24, 2))
    d = np.asarray(DISTS[5])
    ref = cv2.solvePnPRansac(X, x, K, d, reprojectionError=4.0, iterationsCount=500)
    ours = scv.solvePnPRansac(X, x, K, d, reprojectionError=4.0, iterationsCount=500)
    same_types(ours, ref)
    assert ours[0]
    outl = set(bad.tolist())
    found = set(ours[3].ravel().tolist())
    assert len(found & outl) <= 1  # an outlier may land within 4 px by chance
    assert len(found) >= 80 - 24 - 2
    assert O.rotation_angle_between(cv2.Rodrigues(ours[1])[0], R) < 0.01
    assert np.abs(ours[1] - ref[1]).max() < 2e-3
    assert scv.last_result().certified


def test_certificate_reachable_and_options(rng):
    X, x, _, _ = scene(rng, 12)
    out = scv.solvePnP(X, x, K, None, return_result=True)
    assert len(out) == 4 and out[3] is scv.last_result()
    res = out[3]
    assert res.certified and res.status == "certified"
    assert np.allclose(cv2.Rodrigues(out[1])[0], res.R, atol=1e-12)  # the refined pose
    assert res.certificate.lower_bound <= res.certificate.cost
    # output buffers are written in place, as cv2 does
    rv, tv = np.zeros((3, 1)), np.zeros((3, 1))
    r = scv.solvePnP(X, x, K, None, rv, tv, flags=scv.SOLVEPNP_CERTIFIED)
    assert r[1] is rv and r[2] is tv and np.abs(rv).sum() > 0
    # useExtrinsicGuess: a far guess cannot make it worse
    g = scv.solvePnP(X, x, K, None, rvec=rv + 0.5, tvec=tv + 1.0, useExtrinsicGuess=True)
    assert rms(X, x, g[1], g[2], None) <= rms(X, x, out[1], out[2], None) + 1e-9


@pytest.mark.parametrize(
    "args, exc, msg",
    [
        (dict(distCoeffs=[0.1, 0.2, 0.3]), ValueError, "distCoeffs: expected 4, 5, 8, 12 or 14"),
        (dict(distCoeffs=np.zeros(6)), ValueError, "distCoeffs"),
        (dict(flags=42), ValueError, "flags"),
        (dict(flags=1.0), TypeError, "flags"),
        (dict(cameraMatrix=np.eye(2)), ValueError, "cameraMatrix"),
        (dict(imagePoints=np.zeros((5, 3))), ValueError, "imagePoints"),
        (dict(objectPoints=np.zeros((4, 3)).astype(str)), TypeError, "objectPoints"),
        (dict(useExtrinsicGuess=True), ValueError, "rvec"),
    ],
)
def test_invalid_input_names_the_argument(args, exc, msg, rng):
    X, x, _, _ = scene(rng, 5)
    kw = dict(objectPoints=X, imagePoints=x, cameraMatrix=K, distCoeffs=None)
    kw.update(args)
    with pytest.raises(exc, match=msg):
        scv.solvePnP(**kw)


def test_rodrigues_matches_cv2(rng):
    for ang in [0.0, 1e-9, 1e-4, 0.7, 2.0, np.pi - 1e-6, np.pi - 1e-3, 3.0]:
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        R = cv2.Rodrigues(a * ang)[0]
        assert np.abs(scv.rodrigues(R) - cv2.Rodrigues(R)[0]).max() < 1e-7


def object_space_cost(X, U, R, t):
    """Eq. 1 at a pose: sum ||(I - u u^T)(R X + t)||^2 over unit bearings u."""
    P = X @ np.asarray(R).T + np.asarray(t).reshape(3)
    return float(np.sum(P * P) - np.sum(np.einsum("ij,ij->i", U, P) ** 2))


def test_where_sospnp_is_better_low_n(rng):
    """The documented difference, on few noisy points (n = 4, 5 non-planar; 3 px noise):
    (a) sospnp's certified object-space optimum is never worse on that error than the poses of
    cv2's ITERATIVE, EPNP and SQPNP (it is certified: no pose is better);
    (b) cv2's EPNP lands far from the optimum in some of these seeded scenes (object-space
    error > 10x the certified minimum; > 1000x in the worst), where sospnp.cv.solvePnP also has
    the lower reprojection error; cv2's ITERATIVE refuses most of them (n < 6, cv2.error),
    sospnp.cv.solvePnP (ITERATIVE) solves them all."""
    epnp_far, refused = [], 0
    for seed in range(150):
        r = np.random.default_rng(1000 + seed)
        n = 4 + seed % 2
        X = r.uniform(-1, 1, (n, 3))
        rv0 = r.normal(size=3)
        rv0 *= r.uniform(0, np.pi) / np.linalg.norm(rv0)
        t0 = np.array([0.0, 0.0, r.uniform(2.5, 5.0)])
        x, _ = cv2.projectPoints(X, rv0, t0, K, None)
        x = x.reshape(-1, 2) + r.normal(0, 3.0, (n, 2))
        cert = scv.solvePnP(X, x, K, None, flags=scv.SOLVEPNP_CERTIFIED, return_result=True)[3]
        if not cert.certified:
            continue
        ours = scv.solvePnP(X, x, K, None)
        assert ours[0] and np.isfinite(ours[2]).all()
        U = sospnp.Camera.from_K(K).pixels_to_bearings(x)
        for flag in (cv2.SOLVEPNP_ITERATIVE, cv2.SOLVEPNP_EPNP, cv2.SOLVEPNP_SQPNP):
            try:
                ok, rc, tc = cv2.solvePnP(X, x, K, None, flags=flag)
            except cv2.error:
                refused += flag == cv2.SOLVEPNP_ITERATIVE
                continue
            if not (ok and np.isfinite(tc).all()):
                continue
            c_cv = object_space_cost(X, U, cv2.Rodrigues(rc)[0], tc)
            assert cert.cost <= c_cv * (1 + 1e-9) + cert.gap + 1e-12, (seed, flag, c_cv)
            if flag == cv2.SOLVEPNP_EPNP and c_cv > 10 * cert.cost:
                epnp_far.append(c_cv / cert.cost)
                assert rms(X, x, ours[1], ours[2], None) < rms(X, x, rc, tc, None)
    assert len(epnp_far) >= 5 and max(epnp_far) > 1000, epnp_far
    assert refused > 100


# -- the traps of issue 26 and the depth rule of issue 24 ---------------------------------------


def test_collinear_object_points_name_the_problem(rng):
    X = np.outer(np.linspace(-1, 1, 8), [0.3, 0.5, 0.2]) + [0, 0, 5]
    x, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, None)
    with pytest.raises(ValueError, match="objectPoints: the points are collinear"):
        scv.solvePnP(X, x.reshape(-1, 2), K, None)


def test_pixel_beyond_the_fold_names_imagePoints(rng):
    """k1 = -0.5: r_d(r) = r (1 - 0.5 r^2) peaks at r = 0.816 (r_d = 0.544); a pixel at r_d = 0.8
    has no undistorted ray. The message names imagePoints and the point (not "bearings")."""
    X, x, _, _ = scene(rng, 8)
    x[3] = [321.0 + 0.8 * 800.0, 239.0]
    with pytest.raises(ValueError, match=r"imagePoints: point 3 .* no ray"):
        scv.solvePnP(X, x, K, [-0.5, 0.0, 0.0, 0.0])


def test_huge_pixels_name_imagePoints(rng):
    X, x, _, _ = scene(rng, 6)
    x[0] = [1e300, 1e300]
    with pytest.raises(ValueError, match=r"imagePoints: point 0 .* no ray"):
        scv.solvePnP(X, x, K, None)
    x[0] = [np.nan, 1.0]
    with pytest.raises(ValueError, match="imagePoints: contains NaN"):
        scv.solvePnP(X, x, K, None)


@pytest.mark.parametrize("name", ["rvec", "tvec"])
def test_wrong_size_guess_is_a_valueerror(name, rng):
    X, x, _, _ = scene(rng, 6)
    kw = dict(rvec=np.zeros(3), tvec=np.array([0, 0, 4.0]))
    kw[name] = np.zeros(4)
    with pytest.raises(ValueError, match=f"{name}: expected 3 values"):
        scv.solvePnP(X, x, K, None, useExtrinsicGuess=True, **kw)
    with pytest.raises(ValueError, match=f"{name}: expected 3 values"):
        scv.solvePnPRefineLM(X, x, K, None, **kw)


def test_every_solvepnp_constant_and_import_as_cv2():
    import sospnp.cv as cv2_alias

    names = ["ITERATIVE", "EPNP", "P3P", "DLS", "UPNP", "AP3P", "IPPE", "IPPE_SQUARE", "SQPNP"]
    assert [getattr(cv2_alias, "SOLVEPNP_" + n) for n in names] == list(range(9))
    assert cv2_alias.SOLVEPNP_MAX_COUNT == 9
    # the values cv2 shares with OpenCV 4 (0..2 in 4.x and 5.x), and the USAC/sampling enums
    for n in ("ITERATIVE", "EPNP", "P3P"):
        assert getattr(cv2_alias, "SOLVEPNP_" + n) == getattr(cv2, "SOLVEPNP_" + n)
    for n in [
        k
        for k in dir(cv2)
        if k.startswith(
            ("USAC_", "SAMPLING_", "SCORE_METHOD_", "LOCAL_OPTIM_", "NEIGH_", "TERM_CRITERIA_")
        )
    ]:
        assert getattr(cv2_alias, n) == getattr(cv2, n), n
    p, q = cv2_alias.UsacParams(), cv2.UsacParams()
    for f in (
        "confidence",
        "isParallel",
        "loIterations",
        "loMethod",
        "loSampleSize",
        "maxIterations",
        "neighborsSearch",
        "randomGeneratorState",
        "sampler",
        "score",
        "threshold",
        "final_polisher",
        "final_polisher_iterations",
    ):
        assert getattr(p, f) == pytest.approx(getattr(q, f)), f


def test_usac_overload_matches_cv2(rng):
    X, x, R, t = scene(rng, 60, noise=0.3)
    x[:10] += rng.uniform(40, 80, (10, 2))
    params = scv.UsacParams()
    params.threshold = 2.0
    ours = scv.solvePnPRansac(X, x, K, None, params=params)
    cp = cv2.UsacParams()
    cp.threshold = 2.0
    ref = cv2.solvePnPRansac(X, x, K, None, params=cp)
    assert len(ours) == len(ref) == 5 and ours[0] and ref[0]
    assert np.array_equal(ours[1], K)
    assert set(ours[4].ravel()) == set(ref[4].ravel()) == set(range(10, 60))
    assert np.abs(ours[2] - ref[2]).max() < 1e-3 and np.abs(ours[3] - ref[3]).max() < 1e-2


def test_output_buffers_written_in_place_with_their_dtype(rng):
    X, x, R, t = scene(rng, 12)
    ref = cv2.solvePnP(X, x, K, None)
    for dt in (np.float32, np.float64):
        rv, tv = np.zeros((3, 1), dt), np.zeros((3, 1), dt)
        ok, r, tt = scv.solvePnP(X, x, K, None, rv, tv)
        assert ok and r is rv and tt is tv and r.dtype == dt
        assert np.abs(rv - ref[1]).max() < 1e-4 and np.abs(tv - ref[2]).max() < 1e-4
        # a flat (3,) float buffer: cv2 returns a new (3, 1) array of its dtype
        ok, r, tt = scv.solvePnP(X, x, K, None, np.zeros(3, dt), np.zeros(3, dt))
        c = cv2.solvePnP(X, x, K, None, np.zeros(3, dt), np.zeros(3, dt))
        same_types((ok, r, tt), c)


def test_near_zero_depth_is_no_success(rng):
    """Issue 24: an exact pose with one point at depth 1e-9 x the scene's size (its pixel huge
    but finite) is found, and retval is False: the depth rule, computed here from the pose."""
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = np.array([0.1, -0.2, 5.0])
    Xc = np.column_stack([rng.uniform(-1, 1, (10, 2)), rng.uniform(4, 8, 10)])
    Xc[0] = [1.0, 0.5, 1e-8]
    X = (Xc - t) @ R
    x = Xc[:, :2] / Xc[:, 2:] * [800.0, 805.0] + [321.0, 239.0]
    ok, rv, tv = scv.solvePnP(X, x, K, None, flags=scv.SOLVEPNP_SQPNP)
    Rr = cv2.Rodrigues(rv)[0]
    depth = (X @ Rr.T + tv.ravel())[:, 2]
    rms_dist = np.sqrt(np.mean(np.sum((X @ Rr.T + tv.ravel()) ** 2, axis=1)))
    assert depth.min() <= 1e-6 * rms_dist  # the pose found puts point 0 (nearly) on z = 0
    assert not ok
    n, _, _, _ = scv.solvePnPGeneric(X, x, K, None, flags=scv.SOLVEPNP_SQPNP)
    assert n == 0
    # the same scene without point 0: success
    assert scv.solvePnP(X[1:], x[1:], K, None)[0]


def test_generic_poses_are_in_front_distinct_and_start_with_solvepnp(rng):
    for _ in range(5):
        X, x, _, _ = scene(rng, 5, planar=True, noise=0.3)
        ok, rv0, tv0 = scv.solvePnP(X, x, K, None, flags=scv.SOLVEPNP_IPPE)
        n, rvs, tvs, err = scv.solvePnPGeneric(X, x, K, None, flags=scv.SOLVEPNP_IPPE)
        assert ok and n >= 1 and np.array_equal(rvs[0], rv0) and np.array_equal(tvs[0], tv0)
        for i in range(n):
            Xc = X @ cv2.Rodrigues(rvs[i])[0].T + tvs[i].ravel()
            assert (Xc[:, 2] > 0).all()
            for j in range(i):
                assert np.abs(rvs[i] - rvs[j]).max() + np.abs(tvs[i] - tvs[j]).max() > 1e-6
        assert (np.diff(err[1:].ravel()) >= 0).all()
        e_cv = [rms(X, x, r, t_, None) for r, t_ in zip(rvs, tvs)]
        assert np.allclose(err.ravel(), e_cv, rtol=1e-6, atol=1e-9)
