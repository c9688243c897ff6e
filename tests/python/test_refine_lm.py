"""LM refinement on reprojection error: equals cv2.solvePnP(ITERATIVE, useExtrinsicGuess) started
from our pose; robust losses; certificate kept."""

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")
cv2 = pytest.importorskip("cv2")

import oracles as O  # noqa: E402


def scene(rng, n=40, noise=1.0, dist=(-0.12, 0.03, 1e-3, -5e-4, 0.0)):
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.normal(size=3) * 0.3 + [0, 0, 6]
    Pc = np.column_stack([rng.uniform(-0.6, 0.6, (n, 2)), np.ones(n)]) * rng.uniform(3, 9, (n, 1))
    X = (Pc - t) @ R
    cam = sospnp.Camera("opencv", fx=850, fy=860, cx=640, cy=480, dist=list(dist))
    x = cam.project(Pc) + rng.normal(scale=noise, size=(n, 2))
    return X, x, cam


@pytest.mark.parametrize("with_dist", [False, True])
def test_lm_equals_cv2_iterative(with_dist, rng):
    for _ in range(5):
        X, x, cam = scene(rng, dist=(-0.12, 0.03, 1e-3, -5e-4, 0.0) if with_dist else (0, 0, 0, 0))
        res = sospnp.solve_pnp(X, x, camera=cam, refine="lm")
        # certificate of the object-space optimum
        assert res.certified and res.status == "certified"
        assert res.reprojection_rms <= res.initial_rms + 1e-12
        rvec0 = cv2.Rodrigues(res.R)[0]
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-16)
        ok, rvec, tvec = cv2.solvePnP(
            X,
            x,
            cam.K,
            cam.dist,
            rvec0.copy(),
            res.t.copy().reshape(3, 1),
            useExtrinsicGuess=True,
            flags=cv2.SOLVEPNP_ITERATIVE,
        )
        # cv2's ITERATIVE from our pose, then cv2's LM with tight criteria: both must agree
        assert np.abs(cv2.Rodrigues(rvec)[0] - res.R).max() < 1e-8
        assert np.abs(tvec.ravel() - res.t).max() < 1e-8 * np.linalg.norm(res.t)
        rvec, tvec = cv2.solvePnPRefineLM(X, x, cam.K, cam.dist, rvec, tvec, criteria=crit)
        Rc = cv2.Rodrigues(rvec)[0]
        # two LM implementations stopping on steps of ~1e-10 from the same start: they agree to
        # about that (1.4e-10 seen after the vectorised undistortion changed the last bits)
        assert np.abs(Rc - res.R).max() < 1e-9
        assert np.abs(tvec.ravel() - res.t).max() < 1e-9 * np.linalg.norm(res.t)
        px = cam.project(X @ res.R.T + res.t)
        assert abs(np.sqrt(np.mean(np.sum((px - x) ** 2, 1))) - res.reprojection_rms) < 1e-12


def test_robust_losses_downweight_outliers(rng):
    X, x, cam = scene(rng, n=60, noise=0.5)
    R0 = sospnp.solve_pnp(X, x, camera=cam, refine="lm")
    x_bad = x.copy()
    x_bad[:5] += 40.0
    plain = sospnp.solve_pnp(X, x_bad, camera=cam, refine="lm")
    for loss in ("huber", "cauchy"):
        rob = sospnp.solve_pnp(X, x_bad, camera=cam, refine="lm", loss=loss, loss_scale=2.0)
        assert O.rotation_angle_between(rob.R, R0.R) < 0.5 * O.rotation_angle_between(plain.R, R0.R)
    with pytest.raises(ValueError, match="loss"):
        sospnp.solve_pnp(X, x, camera=cam, refine="lm", loss="tukey")


def test_refine_with_K_equals_refine_pose(rng):
    X, x, cam = scene(rng, dist=(0, 0, 0, 0))
    a = sospnp.solve_pnp(X, x, cam.K, refine="lm")
    base = sospnp.solve_pnp(X, x, cam.K)
    b = sospnp.refine_pose(X, x, sospnp.Camera.from_K(cam.K), base.R, base.t)
    # a's bearings come through the camera model, base's from K: starts differ in the last
    # digits, and LM stops on steps below 1e-10 (no cost decrease left), so 1e-9 is its resolution
    assert np.abs(a.R - b.R).max() < 1e-9 and b.converged
    assert (
        a.certified == base.certified
        and abs(a.lower_bound - base.lower_bound) < 1e-9 * base.cost_scale
    )
