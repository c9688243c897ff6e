"""The sospnp command-line tool: demo, solve on text and JSON files, errors."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import oracles as O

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
    out = json.loads(res.stdout)
    assert out["certified"] and out["status"] == "certified"
    # ground truth of the shipped demo (0.5 px noise): R = Ry(0.4), t = (0.2, -0.1, 0.5)
    a = 0.4
    R_gt = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    assert np.linalg.norm(np.array(out["R"]) - R_gt) < 2e-2
    assert np.linalg.norm(np.array(out["t"]) - [0.2, -0.1, 0.5]) < 1e-1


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
