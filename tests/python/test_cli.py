"""The sospnp command-line tool: demo, solve on text and JSON files, errors."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import oracles as O
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sospnp", *args], capture_output=True, text=True)


def test_demo_prints_pose_certificate_time():
    res = _cli("demo")
    assert res.returncode == 0, res.stderr
    for word in ("R =", "t =", "lower bound", "certified   = True", "time:"):
        assert word in res.stdout


def test_demo_json_matches_library_and_ground_truth():
    res = _cli("demo", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)["synthetic"]
    assert out["certified"] and out["status"] == "certified"
    # ground truth of the shipped demo (0.5 px noise): R = Ry(0.4), t = (0.2, -0.1, 0.5)
    a = 0.4
    R_gt = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    assert np.linalg.norm(np.array(out["R"]) - R_gt) < 2e-2
    assert np.linalg.norm(np.array(out["t"]) - [0.2, -0.1, 0.5]) < 1e-1


def test_demo_real_data_agrees_with_cv2_ransac():
    """The demo's second part: LO-RANSAC on the real SQPnP matches shipped in the package."""
    cv2 = pytest.importorskip("cv2")
    from importlib import resources

    res = _cli("demo", "--json")
    assert res.returncode == 0, res.stderr
    real = json.loads(res.stdout)["real"]
    assert real["certified"] and real["status"] == "certified" and real["n_points"] == 891
    data = resources.files("sospnp") / "data"
    d = np.loadtxt(data / "sqpnp_32D.txt")
    K = np.loadtxt(data / "sqpnp_K.txt")
    ok, rvec, tvec, inl = cv2.solvePnPRansac(d[:, :3], d[:, 3:], K, None, iterationsCount=10000,
                                             reprojectionError=4.0, confidence=0.9999)
    assert ok
    ours = set(real["inliers"])
    theirs = set(inl.ravel().tolist())
    assert len(ours & theirs) / len(ours | theirs) > 0.99
    Rc = cv2.Rodrigues(rvec)[0]
    c = (np.trace(np.array(real["R"]).T @ Rc) - 1) / 2
    assert np.degrees(np.arccos(min(1.0, c))) < 0.05


def test_solve_fisheye_camera_option(tmp_path):
    """--model fisheye --dist: pixels from cv2.fisheye.projectPoints give back the pose."""
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(5)
    Xc = np.c_[rng.uniform(-2, 2, (30, 2)), rng.uniform(3, 6, 30)]
    rvec, t = np.array([0.1, -0.2, 0.05]), np.array([0.3, -0.1, 0.4])
    R = cv2.Rodrigues(rvec)[0]
    X = (Xc - t) @ R  # world points: Xc = R X + t
    K = np.array([[400.0, 0, 320], [0, 410, 240], [0, 0, 1]])
    D = np.array([0.05, -0.01, 0.002, -0.0005])
    px = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), rvec, t, K, D)[0].reshape(-1, 2)
    f = tmp_path / "fish.txt"
    np.savetxt(f, np.c_[X, px], fmt="%.12f")
    kf = tmp_path / "K.txt"
    np.savetxt(kf, K)
    res = _cli("solve", str(f), "--K", str(kf), "--model", "fisheye", "--dist",
               ",".join(str(v) for v in D), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["certified"]
    assert np.abs(np.array(out["R"]) - R).max() < 1e-6
    assert np.abs(np.array(out["t"]) - t).max() < 1e-6
    # the same pixels read as pinhole are not consistent: a clearly worse fit
    plain = json.loads(_cli("solve", str(f), "--K", str(kf), "--json").stdout)
    assert plain["cost"] > 1e3 * max(out["cost"], 1e-15)
    bad = _cli("solve", str(f), "--K", str(kf), "--model", "pinhole", "--dist", "0.1,0,0,0")
    assert bad.returncode != 0 and "--dist" in bad.stderr


def test_solve_text_file_with_K(tmp_path):
    rng = np.random.default_rng(3)
    inst = O.make_instance(rng, "ordinary", 15, 1.0)
    f = tmp_path / "c.txt"
    np.savetxt(f, np.c_[inst["points3d"], inst["points2d"]])
    kf = tmp_path / "K.txt"
    np.savetxt(kf, inst["K"])
    res = _cli("solve", str(f), "--K", str(kf), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    ref = O.global_min_oracle(inst["points3d"], inst["bearings"])
    assert out["certified"]
    assert abs(out["cost"] - ref["cost"]) <= 1e-9 * ref["cost"] + 1e-15


def test_solve_json_file(tmp_path):
    rng = np.random.default_rng(4)
    inst = O.make_instance(rng, "planar", 10, 0.5)
    f = tmp_path / "c.json"
    f.write_text(json.dumps({"points3d": inst["points3d"].tolist(),
                             "points2d": inst["points2d"].tolist(), "K": inst["K"].tolist()}))
    res = _cli("solve", str(f), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["certified"]


def test_solve_shared_real_data_text():
    data = ROOT.parent / "shared" / "data" / "sqpnp-robust"
    if not data.exists():
        pytest.skip("shared data not present")
    res = _cli("solve", str(data / "32D.txt"), "--K", str(data / "K.txt"))
    assert res.returncode == 0, res.stderr
    assert "891 points" in res.stdout


@pytest.mark.parametrize("content,msg", [("1 2 3\n4 5 6\n", "5 columns"), ("{}", "points3d")])
def test_bad_files_give_clear_errors(tmp_path, content, msg):
    f = tmp_path / ("bad.json" if content.startswith("{") else "bad.txt")
    f.write_text(content)
    res = _cli("solve", str(f))
    assert res.returncode == 2
    assert msg in res.stderr and "Traceback" not in res.stderr


def test_missing_file():
    res = _cli("solve", "/nonexistent/file.txt")
    assert res.returncode == 2 and "Traceback" not in res.stderr


def test_batch_npz_and_parquet_roundtrip(tmp_path):
    rng = np.random.default_rng(8)
    insts = [O.make_instance(rng, "ordinary", 8 + i % 5, 1.0) for i in range(30)]
    X = np.concatenate([d["points3d"] for d in insts])
    x = np.concatenate([d["points2d"] for d in insts])
    off = np.cumsum([0] + [len(d["points3d"]) for d in insts])
    K = insts[0]["K"]
    fin = tmp_path / "in.npz"
    np.savez(fin, points3d=X, points2d=x, offsets=off, K=K)
    res = _cli("batch", str(fin), str(tmp_path / "out.npz"))
    assert res.returncode == 0, res.stderr
    assert "30 problems" in res.stdout and "certified" in res.stdout
    out = np.load(tmp_path / "out.npz")
    ref = __import__("sospnp").solve_pnp_batch(X, x, off, K)
    assert np.array_equal(out["R"], ref.R) and out["certified"].all()
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    df = pd.DataFrame({"problem": np.repeat(np.arange(30), np.diff(off)), "X": X[:, 0],
                       "Y": X[:, 1], "Z": X[:, 2], "u": x[:, 0], "v": x[:, 1]})
    df.to_parquet(tmp_path / "in.parquet")
    kf = tmp_path / "K.txt"
    np.savetxt(kf, K)
    res = _cli("batch", str(tmp_path / "in.parquet"), str(tmp_path / "out.parquet"), "--K", str(kf))
    assert res.returncode == 0, res.stderr
    got = pd.read_parquet(tmp_path / "out.parquet")
    assert len(got) == 30 and np.allclose(got["cost"].to_numpy(), ref.cost, rtol=1e-12, atol=0)
