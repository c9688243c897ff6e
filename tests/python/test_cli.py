"""The sospnp command-line tool: demo, solve on text and JSON files, errors."""

import json
import re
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
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        d[:, :3], d[:, 3:], K, None, iterationsCount=10000, reprojectionError=4.0, confidence=0.9999
    )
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
    res = _cli(
        "solve",
        str(f),
        "--K",
        str(kf),
        "--model",
        "fisheye",
        "--dist",
        ",".join(str(v) for v in D),
        "--json",
    )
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
    f.write_text(
        json.dumps(
            {
                "points3d": inst["points3d"].tolist(),
                "points2d": inst["points2d"].tolist(),
                "K": inst["K"].tolist(),
            }
        )
    )
    res = _cli("solve", str(f), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["certified"]


def test_solve_shipped_real_data_text(data_dir):
    """The README's example on the SQPnP matches shipped in the package (a plain clone has them)."""
    res = _cli("solve", str(data_dir / "sqpnp_32D.txt"), "--K", str(data_dir / "sqpnp_K.txt"))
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
    df = pd.DataFrame(
        {
            "problem": np.repeat(np.arange(30), np.diff(off)),
            "X": X[:, 0],
            "Y": X[:, 1],
            "Z": X[:, 2],
            "u": x[:, 0],
            "v": x[:, 1],
        }
    )
    df.to_parquet(tmp_path / "in.parquet")
    kf = tmp_path / "K.txt"
    np.savetxt(kf, K)
    res = _cli("batch", str(tmp_path / "in.parquet"), str(tmp_path / "out.parquet"), "--K", str(kf))
    assert res.returncode == 0, res.stderr
    got = pd.read_parquet(tmp_path / "out.parquet")
    assert len(got) == 30 and np.allclose(got["cost"].to_numpy(), ref.cost, rtol=1e-12, atol=0)


# --- issue 17: the traps of a first hour with the command line --------------------------------

SNIPPET = "import sys\n{setup}\nfrom sospnp.cli import main\nsys.exit(main({argv!r}))\n"


def _cli_with(setup: str, *args):
    """The CLI in a subprocess after ``setup`` (e.g. hiding an optional module)."""
    code = SNIPPET.format(setup=setup, argv=list(args))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def _pixel_problem(tmp_path, seed=11, n=20):
    rng = np.random.default_rng(seed)
    inst = O.make_instance(rng, "ordinary", n, 0.5)
    f = tmp_path / "px.txt"
    np.savetxt(f, np.c_[inst["points3d"], inst["points2d"]])
    kf = tmp_path / "K.txt"
    np.savetxt(kf, inst["K"])
    return inst, f, kf


def test_solve_pixels_without_K_is_refused(tmp_path):
    """Pixels read as normalised coordinates (K = I) gave a wrong pose marked certified."""
    inst, f, _ = _pixel_problem(tmp_path)
    assert np.abs(inst["points2d"]).max() > 10
    for extra in ([], ["--json"], ["--dist", "0.1,0,0,0"], ["--model", "opencv"], ["--ransac"]):
        res = _cli("solve", str(f), *extra)
        assert res.returncode == 2, (extra, res.stdout)
        assert "--K" in res.stderr and "Traceback" not in res.stderr, (extra, res.stderr)
        assert "certified" not in res.stdout
    js = tmp_path / "px.json"  # JSON with pixels and no K: refused the same way
    js.write_text(
        json.dumps({"points3d": inst["points3d"].tolist(), "points2d": inst["points2d"].tolist()})
    )
    res = _cli("solve", str(js))
    assert res.returncode == 2 and "--K" in res.stderr


def test_solve_normalised_coordinates_without_K_still_work(tmp_path):
    inst, _, _ = _pixel_problem(tmp_path, seed=12)
    Kinv = np.linalg.inv(inst["K"])
    xn = (np.c_[inst["points2d"], np.ones(len(inst["points2d"]))] @ Kinv.T)[:, :2]
    f = tmp_path / "norm.txt"
    np.savetxt(f, np.c_[inst["points3d"], xn])
    res = _cli("solve", str(f), "--json")
    assert res.returncode == 0, res.stderr
    ref = sospnp_solve(inst)
    assert np.abs(np.array(json.loads(res.stdout)["R"]) - ref.R).max() < 1e-9


def sospnp_solve(inst):
    import sospnp

    return sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"])


def test_solve_help_says_pixels_need_K():
    res = _cli("solve", "-h")
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    assert "Pixels need the camera matrix (--K)" in text and "normalised" in text


def test_dist_with_negative_first_coefficient_parses(tmp_path):
    """--dist -0.25,0.1,... was taken for an option by argparse."""
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(6)
    Xc = np.c_[rng.uniform(-1.5, 1.5, (40, 2)), rng.uniform(4, 7, 40)]
    rvec, t = np.array([0.05, 0.1, -0.02]), np.array([0.1, 0.2, 0.3])
    R = cv2.Rodrigues(rvec)[0]
    X = (Xc - t) @ R
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    D = np.array([-0.25, 0.1, 0.001, -0.0005, 0.0])
    px = cv2.projectPoints(X, rvec, t, K, D)[0].reshape(-1, 2)
    f, kf = tmp_path / "d.txt", tmp_path / "K.txt"
    np.savetxt(f, np.c_[X, px], fmt="%.12f")
    np.savetxt(kf, K)
    dist = ",".join(repr(float(v)) for v in D)
    res = _cli("solve", str(f), "--K", str(kf), "--dist", dist, "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["certified"] and np.abs(np.array(out["R"]) - R).max() < 1e-6
    assert out["reprojection_rms_px"] < 1e-6


def test_version():
    import sospnp

    res = _cli("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"sospnp {sospnp.__version__}"


def test_broken_pipe_exits_quietly():
    """``sospnp demo | head``: the reader goes away; no traceback, no 'Exception ignored'."""
    p = subprocess.Popen(
        [sys.executable, "-m", "sospnp", "demo"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    p.stdout.close()  # before the demo writes anything: its first write meets a closed pipe
    err = p.stderr.read().decode()
    p.stderr.close()
    rc = p.wait(timeout=120)
    assert err == "", err
    assert rc == 141


def test_demo_reports_ground_truth_errors_and_reprojection_rms():
    import sospnp

    cv2 = pytest.importorskip("cv2")
    res = _cli("demo")
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert out.count("(12 points)") == 1 and "points) (" not in out  # no repeated header
    assert "ground truth" in out and "R = Ry(0.4 rad), t = [0.2, -0.1, 0.5]" in out
    assert "rotation error" in out and "deg" in out and "translation error" in out
    assert "reprojection RMS:" in out and " px" in out
    # R printed as an aligned matrix: the three rows have the same width, columns line up
    lines = out.splitlines()
    i = next(k for k, ln in enumerate(lines) if "R = [[" in ln)
    rows = lines[i : i + 3]
    assert rows[0].index("[[") + 1 == rows[1].index("[") == rows[2].index("["), rows
    dots = [[m.start() for m in re.finditer(r"\.", r)] for r in rows]
    assert len(dots[0]) == 3 and dots[0] == dots[1] == dots[2], rows
    # the numbers: against an independent computation (cv2.projectPoints) of the same pose
    js = json.loads(_cli("demo", "--json").stdout)["synthetic"]
    from importlib import resources

    data = resources.files("sospnp") / "data"
    d = np.loadtxt(data / "demo.txt")
    K = np.loadtxt(data / "demo_K.txt")
    R, t = np.array(js["R"]), np.array(js["t"])
    X3 = np.ascontiguousarray(d[:, :3])
    px = cv2.projectPoints(X3, cv2.Rodrigues(R)[0], t, K, None)[0].reshape(-1, 2)
    rms = np.sqrt(np.mean(np.sum((px - d[:, 3:]) ** 2, axis=1)))
    assert js["reprojection_rms_px"] == pytest.approx(rms, rel=1e-9)
    a = 0.4
    R_gt = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    ang = np.degrees(np.arccos(np.clip((np.trace(R_gt.T @ R) - 1) / 2, -1, 1)))
    assert js["rotation_error_deg"] == pytest.approx(ang, rel=1e-9, abs=1e-12)
    assert js["translation_error"] == pytest.approx(np.linalg.norm(t - [0.2, -0.1, 0.5]))
    assert f"{ang:.4g} deg" in out and f"{rms:.4g} px" in out
    assert js["ground_truth"]["t"] == [0.2, -0.1, 0.5]
    assert sospnp.solve_pnp(d[:, :3], d[:, 3:], K).certified


def _fake_repo(tmp_path):
    (tmp_path / "bench").mkdir()
    seen = tmp_path / "argv.json"
    (tmp_path / "bench" / "report.py").write_text(
        f"import json, sys\njson.dump(sys.argv[1:], open({str(seen)!r}, 'w'))\n"
    )
    return seen


def test_bench_defaults_to_quick(tmp_path):
    seen = _fake_repo(tmp_path)
    res = _cli("bench", "--repo", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert json.loads(seen.read_text()) == ["--quick"]
    res = _cli("bench", "--full", "--repo", str(tmp_path))
    assert res.returncode == 0 and json.loads(seen.read_text()) == ["--full"]
    helptext = " ".join(_cli("bench", "-h").stdout.split())
    assert "test extra" in helptext
    assert re.search(r"--quick small settings [^-]*\(default\)", helptext), helptext


def test_bench_without_the_test_extra_names_it(tmp_path):
    seen = _fake_repo(tmp_path)
    res = _cli_with(
        "sys.modules['poselib'] = None  # as if not installed", "bench", "--repo", str(tmp_path)
    )
    assert res.returncode == 2 and not seen.exists()  # nothing ran
    assert "poselib" in res.stderr and '".[test]"' in res.stderr
    assert "Traceback" not in res.stderr


def _batch_input(tmp_path, m=6):
    rng = np.random.default_rng(9)
    insts = [O.make_instance(rng, "ordinary", 8, 1.0) for _ in range(m)]
    X = np.concatenate([d["points3d"] for d in insts])
    x = np.concatenate([d["points2d"] for d in insts])
    off = np.cumsum([0] + [len(d["points3d"]) for d in insts])
    fin = tmp_path / "in.npz"
    np.savez(fin, points3d=X, points2d=x, offsets=off, K=insts[0]["K"])
    return fin, X, x, off, insts[0]["K"]


def test_batch_checks_the_output_before_solving(tmp_path):
    fin, *_ = _batch_input(tmp_path)
    never = "import sospnp.batch as b\nb.solve_pnp_batch = lambda *a, **k: 1 / 0"
    for out in ("out.csv", "no/such/dir/out.npz"):
        res = _cli_with(never, "batch", str(fin), str(tmp_path / out))
        assert res.returncode == 2, res.stderr
        assert "ZeroDivisionError" not in res.stderr and "Traceback" not in res.stderr
        assert out.split("/")[0] in res.stderr


def test_batch_npz_and_parquet_store_status_alike(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    import sospnp

    fin, X, x, off, K = _batch_input(tmp_path)
    bad = np.load(fin)
    X = X.copy()
    X[off[2] : off[3]] = X[off[2]]  # problem 2: coincident points, degenerate
    np.savez(fin, points3d=X, points2d=x, offsets=off, K=K)
    for out in ("o.npz", "o.parquet"):
        res = _cli("batch", str(fin), str(tmp_path / out))
        assert res.returncode == 0, res.stderr
    npz = np.load(tmp_path / "o.npz")  # no allow_pickle: plain strings
    frame = pd.read_parquet(tmp_path / "o.parquet")
    ref = sospnp.solve_pnp_batch(X, x, off, K)
    assert list(npz["status"]) == list(frame["status"]) == ref.status_names
    assert "degenerate" in ref.status_names and "certified" in ref.status_names
    assert bad["offsets"].shape == off.shape


def test_parquet_without_the_io_extra_names_it(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    fin, X, x, off, K = _batch_input(tmp_path)
    df = pd.DataFrame(
        {
            "problem": np.repeat(np.arange(len(off) - 1), np.diff(off)),
            "X": X[:, 0],
            "Y": X[:, 1],
            "Z": X[:, 2],
            "u": x[:, 0],
            "v": x[:, 1],
        }
    )
    df.to_parquet(tmp_path / "in.parquet")
    kf = tmp_path / "K.txt"
    np.savetxt(kf, K)
    hide = "sys.modules['pandas'] = None\nsys.modules['pyarrow'] = None"
    for args in (
        ["batch", str(tmp_path / "in.parquet"), str(tmp_path / "o.npz"), "--K", str(kf)],
        ["batch", str(fin), str(tmp_path / "o.parquet")],
    ):
        res = _cli_with(hide, *args)
        assert res.returncode == 2, res.stderr
        assert 'pip install "sospnp[io]"' in res.stderr and "Traceback" not in res.stderr


def test_import_sospnp_dask_without_the_extra_names_it():
    code = (
        "import sys\nsys.modules['dask'] = None\n"
        "try:\n    import sospnp.dask\nexcept ModuleNotFoundError as e:\n    print(e)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert 'pip install "sospnp[dask]"' in res.stdout


# --- issues 24 and 26: the CLI never loses data, names what is wrong, exits with its code ----


def _strict_json(text):
    """json.loads that refuses NaN and Infinity (Python's json accepts them; the RFC does not)."""

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def _clean_usage_error(res, *names):
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    assert res.stderr.startswith("sospnp") or "usage:" in res.stderr, res.stderr
    for name in names:
        assert name in res.stderr, (name, res.stderr)


def test_batch_truncated_or_empty_npz_is_a_clean_error(tmp_path):
    fin, *_ = _batch_input(tmp_path)
    data = fin.read_bytes()
    cases = {"truncated.npz": data[: len(data) // 2], "empty.npz": b""}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
    np.savez(tmp_path / "no_arrays.npz")  # a valid archive holding nothing
    for name in (*cases, "no_arrays.npz"):
        res = _cli("batch", str(tmp_path / name), str(tmp_path / f"out_{name}"))
        _clean_usage_error(res, name)
        assert not (tmp_path / f"out_{name}").exists()
    assert (
        "points3d" in _cli("batch", str(tmp_path / "no_arrays.npz"), str(tmp_path / "o.npz")).stderr
    )


def test_batch_refuses_to_write_over_its_input(tmp_path):
    fin, *_ = _batch_input(tmp_path)
    before = fin.read_bytes()
    (tmp_path / "sub").mkdir()
    link = tmp_path / "link.npz"
    link.hardlink_to(fin)  # another name of the same file
    for out in (fin, tmp_path / "sub" / ".." / fin.name, link):
        res = _cli("batch", str(fin), str(out), "--force")
        _clean_usage_error(res, "input")
        assert fin.read_bytes() == before


def test_batch_does_not_overwrite_without_force(tmp_path):
    import sospnp

    fin, X, x, off, K = _batch_input(tmp_path)
    out = tmp_path / "out.npz"
    out.write_bytes(b"precious")
    res = _cli("batch", str(fin), str(out))
    _clean_usage_error(res, str(out), "--force")
    assert out.read_bytes() == b"precious"
    res = _cli("batch", str(fin), str(out), "--force")
    assert res.returncode == 0, res.stderr
    ref = sospnp.solve_pnp_batch(X, x, off, K)
    np.testing.assert_allclose(np.load(out)["R"], ref.R, rtol=0, atol=1e-12)


def test_batch_writes_the_output_name_as_given(tmp_path):
    fin, X, x, off, K = _batch_input(tmp_path)
    res = _cli("batch", str(fin), str(tmp_path / "OUT.NPZ"))
    assert res.returncode == 0, res.stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "OUT.NPZ" in names and "OUT.NPZ.npz" not in names, names
    assert len(np.load(tmp_path / "OUT.NPZ")["cost"]) == len(off) - 1
    assert not [n for n in names if n.endswith(".part")], names  # no temporary file left


def test_batch_failed_write_keeps_the_previous_output(tmp_path):
    """A write that fails half way (a full disk, simulated) leaves the old file as it was."""
    fin, *_ = _batch_input(tmp_path)
    out = tmp_path / "out.npz"
    out.write_bytes(b"yesterday's results")
    full_disk = (
        "import errno, numpy as np\n"
        "def savez(f, **kw):\n"
        "    f.write(b'PK half an archive')\n"
        "    raise OSError(errno.ENOSPC, 'No space left on device')\n"
        "np.savez = savez"
    )
    res = _cli_with(full_disk, "batch", str(fin), str(out), "--force")
    assert res.returncode == 1, (res.stdout, res.stderr)
    assert str(out) in res.stderr and "No space left" in res.stderr
    assert "Traceback" not in res.stderr
    assert out.read_bytes() == b"yesterday's results"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.npz", "out.npz"]


@pytest.mark.parametrize(
    "args,flag",
    [
        (["--chunk", "-5"], "--chunk"),
        (["--chunk", "0"], "--chunk"),
        (["--chunk", "x"], "--chunk"),
        (["--threads", "-1"], "--threads"),
    ],
)
def test_batch_bad_flag_values_name_the_flag(tmp_path, args, flag):
    fin, *_ = _batch_input(tmp_path)
    res = _cli("batch", str(fin), str(tmp_path / "o.npz"), *args)
    _clean_usage_error(res, flag)
    assert not (tmp_path / "o.npz").exists()


@pytest.mark.parametrize(
    "args,flag",
    [
        (["--ransac", "--threshold", "-1"], "--threshold"),
        (["--ransac", "--threshold", "nan"], "--threshold"),
        (["--dist", "a,b"], "--dist"),
        (["--dist", "0.1,0.2"], "--dist"),  # 2 coefficients: OpenCV takes 4, 5, 8, 12 or 14
        (["--method", "newton"], "--method"),
    ],
)
def test_solve_bad_flag_values_name_the_flag(tmp_path, args, flag):
    _, f, kf = _pixel_problem(tmp_path)
    res = _cli("solve", str(f), "--K", str(kf), *args)
    _clean_usage_error(res, flag)
    assert "certified" not in res.stdout


def test_solve_dist_help_lists_the_accepted_lengths():
    helptext = " ".join(_cli("solve", "-h").stdout.split())
    assert "4, 5, 8, 12 or 14" in helptext


def test_solve_broken_json_and_npz_name_the_file(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text('{"points3d": [[0, 0, 1], ')
    res = _cli("solve", str(broken))
    _clean_usage_error(res, "broken.json", "invalid JSON")
    fin, *_ = _batch_input(tmp_path)
    res = _cli("solve", str(fin))
    _clean_usage_error(res, "in.npz", "sospnp batch")
    _, f, _ = _pixel_problem(tmp_path)
    kbad = tmp_path / "bad_K.txt"
    kbad.write_text("1 2\n")
    _clean_usage_error(_cli("solve", str(f), "--K", str(kbad)), "--K", "bad_K.txt")


def _degenerate_json(tmp_path):
    f = tmp_path / "degenerate.json"  # four copies of one point: no pose
    f.write_text(json.dumps({"points3d": [[0, 0, 5]] * 4, "bearings": [[0, 0, 1]] * 4}))
    return f


def test_solve_degenerate_problem_exits_1_with_strict_json(tmp_path):
    import sospnp

    f = _degenerate_json(tmp_path)
    ref = sospnp.solve_pnp(np.array([[0, 0, 5.0]] * 4), bearings=np.array([[0, 0, 1.0]] * 4))
    assert ref.status == "degenerate" and np.isnan(ref.cost)  # the library's answer
    res = _cli("solve", str(f), "--json")
    assert res.returncode == 1, res.stderr
    js = _strict_json(res.stdout)  # NaN written as null, parseable by any JSON reader
    assert js["status"] == "degenerate" and js["cost"] is None
    assert js["R"] == [[None] * 3] * 3 and js["certified"] is False
    text = _cli("solve", str(f))
    assert text.returncode == 1 and "status = degenerate" in text.stdout


def test_solve_method_flag_reaches_the_solver(tmp_path):
    import sospnp

    inst, f, kf = _pixel_problem(tmp_path)
    for method in ("slices", "lasserre"):
        ref = sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"], method=method)
        res = _cli("solve", str(f), "--K", str(kf), "--json", "--method", method)
        assert res.returncode == 0, res.stderr
        js = _strict_json(res.stdout)
        assert js["status"] == ref.status and js["iterations"] == ref.iterations
        lb = ref.lower_bound
        assert js["lower_bound"] == (lb if np.isfinite(lb) else None)
        np.testing.assert_allclose(js["R"], ref.R, rtol=0, atol=1e-12)
    auto = _strict_json(_cli("solve", str(f), "--K", str(kf), "--json").stdout)
    slices = _strict_json(
        _cli("solve", str(f), "--K", str(kf), "--json", "--method", "slices").stdout
    )
    assert (auto["status"], auto["lower_bound"]) != (slices["status"], slices["lower_bound"])
