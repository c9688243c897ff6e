"""``sospnp solve`` on a JSON problem with lines: the certified PnPL pose, as sospnp.solve_pnpl
gives it, close to the ground truth, and clear errors for what it refuses."""

import json
import subprocess
import sys

import numpy as np
import oracles as O
import pytest
import sospnp

K = np.array([[800.0, 0, 320], [0, 780, 240], [0, 0, 1]])


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sospnp", *args], capture_output=True, text=True)


def _scene(n, m, seed=3, noise=0.3):
    rng = np.random.default_rng(seed)
    R = O.quat_to_rotmat(rng.normal(size=4))
    t = rng.uniform(-0.5, 0.5, 3)

    def box(k):
        return np.column_stack(
            [rng.uniform(-2, 2, k), rng.uniform(-1.5, 1.5, k), rng.uniform(4, 8, k)]
        )

    def pix(xc):
        h = xc @ K.T
        return h[:, :2] / h[:, 2:] + rng.normal(0, noise, (len(xc), 2))

    xc, a, b = box(n), box(m), box(m)
    X = (xc - t) @ R
    L = np.stack([(a - t) @ R, (b - t) @ R], axis=1)
    # image segments: two other points of each projected line (sub-segment at 0.2 and 0.7)
    l2 = np.stack([pix(a + 0.2 * (b - a)), pix(a + 0.7 * (b - a))], axis=1)
    return X, pix(xc), L, l2, R, t


def _write(tmp_path, X, x, L, l2, **extra):
    data = {"lines3d": L.tolist(), "lines2d": l2.tolist(), "K": K.tolist(), **extra}
    if X is not None:
        data["points3d"], data["points2d"] = X.tolist(), x.tolist()
    f = tmp_path / "pnpl.json"
    f.write_text(json.dumps(data))
    return f


@pytest.mark.parametrize("n,m", [(6, 4), (0, 6), (2, 2)])
def test_solve_lines_json_is_solve_pnpl(tmp_path, n, m):
    X, x, L, l2, R, t = _scene(n, m)
    f = _write(tmp_path, X if n else None, x, L, l2)
    res = _cli("solve", str(f), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    ref = sospnp.solve_pnpl(X, x, L, l2, K)
    assert out["status"] == ref.status and out["certified"] == ref.certified
    assert np.abs(np.array(out["R"]) - ref.R).max() < 1e-12
    assert np.abs(np.array(out["t"]) - ref.t).max() < 1e-12
    assert out["n_lines"] == m and out["n_point_correspondences"] == n
    assert out["n_points"] == n + 2 * m
    # the oracle: the noisy scene's truth (0.3 px noise), not sospnp's own number
    assert np.degrees(O.rotation_angle_between(np.array(out["R"]), R)) < 2.0


def test_solve_lines_text_report_counts_points_and_lines(tmp_path):
    X, x, L, l2, _, _ = _scene(5, 3)
    res = _cli("solve", str(_write(tmp_path, X, x, L, l2)))
    assert res.returncode == 0, res.stderr
    assert "(5 points, 3 lines)" in res.stdout.splitlines()[0]
    assert "certified" in res.stdout


def test_solve_lines_with_distortion(tmp_path):
    """--dist with lines: pixels through the OpenCV model (k1 only), against the truth."""
    X, _, L, _, R, t = _scene(6, 4, noise=0.0)
    cam = sospnp.Camera.from_K(K, dist=[-0.2, 0, 0, 0])
    x = cam.project((X @ R.T) + t)
    a, b = L[:, 0] @ R.T + t, L[:, 1] @ R.T + t
    l2 = np.stack([cam.project(a + 0.2 * (b - a)), cam.project(a + 0.7 * (b - a))], axis=1)
    f = _write(tmp_path, X, x, L, l2)
    res = _cli("solve", str(f), "--json", "--dist", "-0.2,0,0,0")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["certified"]
    assert np.abs(np.array(out["R"]) - R).max() < 1e-6
    assert np.abs(np.array(out["t"]) - t).max() < 1e-6


@pytest.mark.parametrize(
    "change,msg",
    [
        ({"lines3d": [[0, 1, 2]]}, "lines3d"),
        ({"lines2d": None}, "lines2d"),
    ],
)
def test_solve_lines_bad_input_names_the_key(tmp_path, change, msg):
    X, x, L, l2, _, _ = _scene(5, 3)
    f = _write(tmp_path, X, x, L, l2)
    data = json.loads(f.read_text())
    for k, v in change.items():
        if v is None:
            del data[k]
        else:
            data[k] = v
    f.write_text(json.dumps(data))
    res = _cli("solve", str(f))
    assert res.returncode == 2
    assert msg in res.stderr and str(f) in res.stderr and "Traceback" not in res.stderr


def test_solve_lines_ransac_with_outliers(tmp_path):
    """--ransac with lines: estimate_pnpl_ransac (seed 0); a seeded scene with 30% of the points
    and of the segments replaced by uniform pixels; the pose against the ground truth."""
    X, x, L, l2, R, t = _scene(30, 20, seed=8, noise=0.5)
    rng = np.random.default_rng(9)
    bp, bl = rng.random(30) < 0.3, rng.random(20) < 0.3
    x[bp] = rng.uniform([0, 0], [640, 480], (bp.sum(), 2))
    l2[bl] = rng.uniform([0, 0], [640, 480], (bl.sum(), 2, 2))
    f = _write(tmp_path, X, x, L, l2)
    res = _cli("solve", str(f), "--ransac", "--json", "--threshold", "3")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    ref = sospnp.estimate_pnpl_ransac(X, x, L, l2, K, threshold_px=3.0)
    assert out["success"] and out["status"] == ref.status
    assert np.abs(np.array(out["R"]) - ref.R).max() < 1e-12
    assert out["inliers"] == np.nonzero(ref.inliers)[0].tolist()
    assert out["line_inliers"] == np.nonzero(ref.line_inliers)[0].tolist()
    assert out["n_lines"] == 20 and out["n_points"] == 30
    # the oracle: the truth (0.5 px noise) and the outliers planted here
    assert np.degrees(O.rotation_angle_between(np.array(out["R"]), R)) < 0.5
    assert np.linalg.norm(np.array(out["t"]) - t) < 0.05
    assert np.array_equal(ref.inliers, ~bp) and np.array_equal(ref.line_inliers, ~bl)
    text = _cli("solve", str(f), "--ransac", "--threshold", "3")
    assert text.returncode == 0, text.stderr
    head = text.stdout.splitlines()[0]
    assert "(30 points, 20 lines, LO-RANSAC, threshold 3 px)" in head
    n_in, m_in = int(np.sum(ref.inliers)), int(np.sum(ref.line_inliers))
    assert f"inliers: {n_in} of 30 points, {m_in} of 20 lines" in text.stdout


def test_solve_lines_ransac_needs_the_camera_matrix(tmp_path):
    X, x, L, l2, _, _ = _scene(5, 3)
    f = tmp_path / "nok.json"
    f.write_text(json.dumps({"points3d": X.tolist(), "points2d": (x / 800).tolist(),
                             "lines3d": L.tolist(), "lines2d": (l2 / 800).tolist()}))  # fmt: skip
    res = _cli("solve", str(f), "--ransac")
    assert res.returncode == 2 and "--K" in res.stderr and "Traceback" not in res.stderr
