"""``sospnp demo --plot``, ``sospnp bench`` and the helpers of bench/report.py (on fake steps:
the real benchmarks are not run here; CI runs ``python bench/report.py --quick`` on its own)."""

from __future__ import annotations

import datetime
import importlib.util
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
REPORT_PY = ROOT / "bench" / "report.py"


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "sospnp", *args],
        capture_output=True,
        check=False,
        text=True,
        cwd=cwd,
    )


@pytest.fixture(scope="module")
def report():
    spec = importlib.util.spec_from_file_location("sospnp_bench_report", REPORT_PY)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    yield mod
    sys.modules.pop(spec.name, None)


# --- sospnp demo --plot ----------------------------------------------------------------------


def test_demo_plot_writes_png(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "demo.png"
    res = _cli("demo", "--plot", str(png))
    assert res.returncode == 0, res.stderr
    assert "certified   = True" in res.stdout and str(png) in res.stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_demo_plot_keeps_json_clean(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "demo.png"
    res = _cli("demo", "--json", "--plot", str(png))
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["synthetic"]["certified"]  # the "wrote" line goes to stderr
    assert png.stat().st_size > 0


def test_demo_plot_without_matplotlib_exits_2(tmp_path):
    png = tmp_path / "demo.png"
    code = (
        "import sys; sys.modules['matplotlib'] = None; from sospnp.cli import main; "
        f"sys.exit(main(['demo', '--plot', {str(png)!r}]))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "matplotlib" in res.stderr and "sospnp[plot]" in res.stderr
    assert "Traceback" not in res.stderr
    assert not png.exists()


def test_demo_plot_bad_folder_is_a_clean_error(tmp_path):
    pytest.importorskip("matplotlib")
    res = _cli("demo", "--plot", str(tmp_path / "no" / "such" / "dir" / "x.png"))
    assert res.returncode == 2
    assert "sospnp: error:" in res.stderr and "Traceback" not in res.stderr


def test_demo_truth_from_the_data_header():
    from importlib import resources

    from sospnp import cli

    with resources.as_file(resources.files("sospnp") / "data" / "demo.txt") as f:
        R, t = cli._demo_truth(Path(f))
    a = 0.4
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    np.testing.assert_allclose(R, Ry)
    np.testing.assert_allclose(t, [0.2, -0.1, 0.5])
    assert cli._rotation_error_deg(Ry, Ry) == pytest.approx(0.0, abs=1e-6)


# --- sospnp bench ----------------------------------------------------------------------------


def test_bench_missing_repo_is_a_clear_error(tmp_path):
    res = _cli("bench", "--quick", "--repo", str(tmp_path / "nope"))
    assert res.returncode == 2
    assert "bench/report.py not found" in res.stderr
    assert "source repository" in res.stderr and "--repo" in res.stderr
    assert "Traceback" not in res.stderr


def test_bench_runs_report_of_given_repo(tmp_path):
    (tmp_path / "bench").mkdir()
    seen = tmp_path / "argv.json"
    (tmp_path / "bench" / "report.py").write_text(
        textwrap.dedent(f"""
        import json, os, sys
        json.dump({{"argv": sys.argv[1:], "cmd": os.environ.get("SOSPNP_BENCH_COMMAND")}},
                  open({str(seen)!r}, "w"))
        sys.exit(3)
    """)
    )
    res = _cli("bench", "--quick", "--out", str(tmp_path / "o"), "--repo", str(tmp_path))
    assert res.returncode == 3, res.stderr  # the report's exit status is passed on
    got = json.loads(seen.read_text())
    assert got["argv"] == ["--quick", "--out", str(tmp_path / "o")]
    assert got["cmd"].startswith("sospnp bench --quick")


def test_bench_rejects_quick_and_full():
    res = _cli("bench", "--quick", "--full")
    assert res.returncode == 2 and "not allowed with" in res.stderr


# --- bench/report.py helpers -----------------------------------------------------------------


def test_machine_info_and_versions(report):
    info = report.machine_info()
    for key in ("platform", "python", "cpu", "cores", "memory"):
        assert info[key]
    assert info["cores"] >= 1
    versions = report.package_versions()
    assert versions["numpy"] == np.__version__
    assert "sospnp" in versions and "sdpa-python (sdpap)" in versions and "opencv" in versions
    fake = report.package_versions([(("surely-not-a-real-package-xyz",), "fake")])
    assert fake == {"fake": "not installed"}


def test_build_steps_quick_never_writes_committed_results(report, tmp_path):
    quick = report.build_steps(True, tmp_path)
    full = report.build_steps(False, tmp_path)
    names = [s.name for s in quick]
    assert names == [s.name for s in full]
    assert {
        "core",
        "formulations",
        "paper",
        "slices",
        "batch",
        "robust",
        "accuracy",
        "demo",
    } <= set(names)
    for s in quick:
        if s.name == "accuracy":  # it takes --out: it writes into the quick folder
            assert s.args[s.args.index("--out") + 1] == str(tmp_path)
        else:
            assert "--write" not in s.args
    for s in full:
        if s.script is not None:
            assert Path(s.script).parent == REPORT_PY.parent
            assert ("--write" in s.args) == (s.name not in report.STDOUT_ONLY), s.name
    # "one command reruns everything": every script in bench/ is a step, or listed as not one
    scripts = {Path(s.script).name for s in full if s.script is not None}
    on_disk = {p.name for p in REPORT_PY.parent.glob("*.py")}
    assert on_disk - scripts == set(report.NOT_STEPS), on_disk - scripts


TABLE_OUT = """\
progress .. 1.0 s
# Title of the script

Median error at n = 10:

| a | b |
|---|---:|
| 1 | 2 |
![hist](hist.png)
cholesky miss condition :: not positive definite :: info = 35 :: line 784 in sdpa_linear.cpp
There are some possibilities. :: line 786 in sdpa_linear.cpp
"""


def test_tables_headline_and_stdout_markdown(report, tmp_path):
    assert report.extract_tables(TABLE_OUT) == ["| a | b |\n|---|---:|\n| 1 | 2 |"]
    assert report.extract_tables("| not | a table |\nplain") == []
    assert report.headline(TABLE_OUT).startswith("Median error at n = 10:\n\n| a | b |")
    md = report.stdout_markdown(TABLE_OUT, tmp_path)
    assert "### Title of the script" in md
    assert "sdpa_linear" not in md and "2 lines of SDPA solver diagnostics" in md
    assert "(figure `hist.png`: not written in this run)" in md
    assert "| 1 | 2 |\n\n" in md  # a blank line between the table and the text after it
    (tmp_path / "hist.png").write_bytes(b"\x89PNG")
    assert "![hist](hist.png)" in report.stdout_markdown(TABLE_OUT, tmp_path)


def test_render_and_write_report_on_fake_steps(report, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "fig_a.png").write_bytes(b"\x89PNG fake")
    (out / "acc.md").write_text("# acc\n")
    elsewhere = tmp_path / "results" / "paper_histograms.png"
    elsewhere.parent.mkdir()
    elsewhere.write_bytes(b"\x89PNG fake")
    S = report.Step
    results = [
        report.StepResult(
            S("ok", "A good step", tmp_path / "a.py", ["--quick"]), "ok", 1.25, TABLE_OUT
        ),
        report.StepResult(
            S("bad", "A failing step", tmp_path / "b.py", []),
            "failed",
            0.5,
            "partial | output\n",
            "Traceback ...\nValueError: boom",
            1,
        ),
        report.StepResult(
            S("gone", "A missing step", tmp_path / "c.py", []),
            "skipped",
            stderr_tail="c.py not found",
        ),
        report.StepResult(
            S("acc", "Writes files", tmp_path / "d.py", ["--write"]),
            "ok",
            2.0,
            "Median error:\n\n| x |\n|---|\n| 3 |\n",
            written=[(out / "acc.md").resolve(), elsewhere.resolve()],
        ),
    ]
    date = datetime.datetime(2024, 5, 6, 7, 8, 9, tzinfo=datetime.timezone.utc)
    text = report.render_report(
        results,
        out=out,
        mode="quick",
        command="python bench/report.py",
        machine={"cpu": "Test CPU", "cores": 2},
        versions={"numpy": "1.0", "cvxpy": "not installed"},
        date=date,
        total_seconds=3.7,
        root=tmp_path,
    )
    assert text.startswith("# sospnp benchmark report (quick)")
    assert "2024-05-06 07:08:09 UTC" in text and "`python bench/report.py`" in text
    assert "- cpu: Test CPU" in text and "| cvxpy | not installed |" in text
    assert "- steps: 4, 2 ok, 1 failed, 1 skipped" in text
    assert "| ok | ok | 1.2 | `python a.py --quick` |" in text
    assert "**failed**" in text and "ValueError: boom" in text and "Exit status 1" in text
    assert "Skipped: c.py not found." in text
    assert "Results: [out/acc.md](acc.md)" in text and "Median error:\n\n| x |" in text
    assert "| 1 | 2 |" in text  # tables of a step without a results file come from stdout
    assert "![fig_a](fig_a.png)" in text
    assert "![paper_histograms](../results/paper_histograms.png)" in text
    path = report.write_report(out / "sub" / "REPORT.md", text)
    assert path.read_text() == text


def test_run_step_ok_failed_skipped(report, tmp_path):
    ok = tmp_path / "ok.py"
    ok.write_text(
        "import pathlib, sys\nprint('| a |\\n|---|\\n| 1 |')\n"
        "pathlib.Path(sys.argv[1]).write_text('x')\n"
        "pathlib.Path(sys.argv[1]).with_name('other.txt').write_text('y')\n"
    )
    bad = tmp_path / "bad.py"
    bad.write_text("import sys\nprint('half')\nsys.exit('it broke: ' + 'x' * 10)\n")
    written = tmp_path / "w" / "res.md"
    written.parent.mkdir()
    # other.txt is not among the step's outputs: not taken for one of its results
    r = report.run_step(
        report.Step("ok", "ok", ok, [str(written)], outputs=("res*.md",)),
        watch=[written.parent],
        cwd=tmp_path,
    )
    assert r.status == "ok" and r.returncode == 0 and "| 1 |" in r.stdout
    assert r.written == [written.resolve()]
    r = report.run_step(report.Step("bad", "bad", bad, []), cwd=tmp_path)
    assert r.status == "failed" and r.returncode == 1 and "it broke" in r.stderr_tail
    r = report.run_step(report.Step("gone", "gone", tmp_path / "missing.py", []))
    assert r.status == "skipped" and "not found" in r.stderr_tail


def test_generate_writes_report_from_fake_steps(report, tmp_path, capsys):
    script = tmp_path / "s.py"
    script.write_text("print('| h |\\n|---|\\n| v |')\n")
    steps = [
        report.Step("one", "Step one", script, []),
        report.Step("two", "Step two", tmp_path / "absent.py", []),
    ]
    path, results = report.generate(
        steps, out=tmp_path / "o", mode="quick", command="x", watch=[tmp_path / "o"]
    )
    assert [r.status for r in results] == ["ok", "skipped"]
    text = path.read_text()
    assert path == tmp_path / "o" / "REPORT.md" and "| v |" in text and "## Step two" in text
