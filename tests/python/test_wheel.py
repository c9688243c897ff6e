"""Packaging: the sdist holds every file the build reads, `pip wheel .` builds a wheel, and the
wheel installs into a fresh venv (no access to this tree) that imports sospnp and solves a pose.

CI time: the wheel is built from this tree with scikit-build-core's default build dir
(build/{wheel_tag}, the one `pip install .` of the README uses) and without build isolation, so
after the README's install it compiles nothing. What building from the unpacked sdist used to
prove (the sdist lacks no source) is checked directly and more strictly: every file under the
repository that the compiler read (ninja's header dependencies of each object) or that CMake read
(build.ninja's re-run inputs), and every file of the Python package, is in the sdist.
SOSPNP_SKIP_WHEEL_TEST=1 skips the wheel build.
"""

import json
import os
import shutil
import subprocess
import sys
import tarfile
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WORK = ROOT / "build" / "wheel-test"

SMOKE = ROOT / "tests" / "smoke_wheel.py"  # also cibuildwheel's test-command


def run(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def sdist_names(tmp_path_factory) -> set:
    pytest.importorskip("scikit_build_core")
    pytest.importorskip("nanobind")
    out = tmp_path_factory.mktemp("sdist")
    code = (
        "import sys; from scikit_build_core.build import build_sdist; "
        "print(build_sdist(sys.argv[1]))"
    )
    name = run([sys.executable, "-c", code, out], cwd=ROOT).stdout.strip().splitlines()[-1]
    with tarfile.open(out / name) as tf:
        return {
            Path(n).relative_to(Path(n).parts[0]).as_posix()
            for n in tf.getnames()
            if len(Path(n).parts) > 1
        }


@pytest.fixture(scope="module")
def wheel() -> Path:
    """`pip wheel .` into build/wheel-test/dist, on the README install's build dir."""
    if os.environ.get("SOSPNP_SKIP_WHEEL_TEST") == "1":
        pytest.skip("SOSPNP_SKIP_WHEEL_TEST=1")
    pytest.importorskip("scikit_build_core")
    pytest.importorskip("nanobind")
    dist = WORK / "dist"
    dist.mkdir(parents=True, exist_ok=True)
    for w in dist.glob("*.whl"):
        w.unlink()
    run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            ROOT,
            "--no-deps",
            "--no-build-isolation",
            "-w",
            dist,
        ],
        env={
            **os.environ,
            "CMAKE_BUILD_PARALLEL_LEVEL": os.environ.get(
                "CMAKE_BUILD_PARALLEL_LEVEL", str(os.cpu_count() or 2)
            ),
        },
    )
    wheels = list(dist.glob("sospnp-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def wheel_build_dirs() -> list:
    """scikit-build-core build dirs of this tree (build/<wheel tag>) that hold a compiled _core."""
    out = []
    for cache in (ROOT / "build").glob("*/CMakeCache.txt"):
        text = cache.read_text(errors="replace")
        if (
            f"CMAKE_HOME_DIRECTORY:INTERNAL={ROOT}" in text
            and (cache.parent / "build.ninja").is_file()
            and any(cache.parent.glob("_core*"))
        ):
            out.append(cache.parent)
    return out


def files_the_build_read(build: Path) -> set:
    """Repository-relative paths of every file the compiler read for an object (ninja -t deps)
    and every CMake input (the RERUN_CMAKE edge of build.ninja)."""
    ninja = shutil.which("ninja")
    assert ninja, "ninja not found"
    deps = run([ninja, "-C", build, "-t", "deps"]).stdout.splitlines()
    paths = [line.strip() for line in deps if line.startswith(" ")]
    for line in (build / "build.ninja").read_text().splitlines():
        if line.startswith("build build.ninja") and "RERUN_CMAKE" in line:
            paths += line.split("|", 1)[1].split()
    root = ROOT.resolve()
    rel = set()
    for p in paths:
        try:
            r = (build / p).resolve().relative_to(root)  # build.ninja's own paths are relative
        except ValueError:
            continue  # the toolchain, Eigen, nanobind, Python: not ours
        if r.parts[0] not in ("build", ".venv-ci") and not r.parts[0].startswith(".venv"):
            rel.add(r.as_posix())
    return rel


def test_sdist_has_what_a_build_needs(sdist_names, wheel):
    for need in [
        "pyproject.toml",
        "CMakeLists.txt",
        "README.md",
        "LICENSE",
        "include/sospnp/camera.h",
        "src/geometry/camera.cc",
        "python/bindings/solve.cc",
        "python/sospnp/__init__.py",
        "cmake/sospnpConfig.cmake.in",
    ]:
        assert need in sdist_names, f"sdist lacks {need}"
    builds = wheel_build_dirs()
    assert builds, "no build/<wheel tag> build dir after `pip wheel .`"
    read = files_the_build_read(builds[0])
    assert "src/sos/relaxation.cc" in read and "include/sospnp/types.h" in read, sorted(read)[:20]
    missing = sorted(read - sdist_names)
    assert not missing, f"the build reads files the sdist lacks: {missing}"
    tracked = (
        run(["git", "ls-files", "python/sospnp"], cwd=ROOT).stdout.split()
        if (ROOT / ".git").exists()
        else []
    )
    missing = sorted(set(tracked) - sdist_names)
    assert not missing, f"the sdist lacks package files: {missing}"


def test_files_the_build_read_sees_a_missing_source(sdist_names, wheel):
    """Control: the dependency scan finds a file the sdist would lack."""
    read = files_the_build_read(wheel_build_dirs()[0])
    assert read - (sdist_names - {"src/sos/sdp.h"}) == {"src/sos/sdp.h"}


def test_a_second_build_compiles_nothing(wheel, tmp_path):
    """README: with --no-build-isolation every install builds in build/<wheel tag>, so the
    second one (the README's test command after its quick start) recompiles nothing."""
    r = run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            ROOT,
            "--no-deps",
            "--no-build-isolation",
            "-v",
            "-w",
            tmp_path,
        ]
    )
    out = r.stdout + r.stderr
    assert "ninja: no work to do" in out, out[-3000:]


_PROBE_BACKEND = """
import json, os

def _write(name):
    with open(os.environ["SOSPNP_PROBE_OUT"], "w") as f:
        json.dump({"PYTHONPATH": os.environ.get("PYTHONPATH", "")}, f)
    raise RuntimeError("probe: environment recorded")

def get_requires_for_build_wheel(config_settings=None):
    return []

def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    _write("build_wheel")
"""


def _build_env_pythonpath(tmp_path: Path, isolated: bool) -> str:
    """PYTHONPATH as pip hands it to a build backend (a probe project that records it)."""
    proj = tmp_path / ("iso" if isolated else "noiso")
    proj.mkdir()
    (proj / "probe_backend.py").write_text(_PROBE_BACKEND)
    (proj / "pyproject.toml").write_text(
        '[build-system]\nrequires = []\nbuild-backend = "probe_backend"\nbackend-path = ["."]\n'
    )
    out = proj / "env.json"
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(tmp_path), str(proj)]
    if not isolated:
        cmd.insert(4, "--no-build-isolation")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run(cmd, capture_output=True, text=True, env={**env, "SOSPNP_PROBE_OUT": str(out)})

    return json.loads(out.read_text())["PYTHONPATH"]


def test_an_isolated_build_gets_its_own_build_dir(tmp_path):
    """The trap of a plain `pip install .` (isolated: Eigen and nanobind from a temporary
    environment) followed by the README's --no-build-isolation install: the isolated build has
    a folder of its own (pyproject.toml's override), so the second install's build/<wheel tag>
    keeps objects built against headers that still exist. Checked on what pip really passes to
    a backend (a probe project) and on what scikit-build-core makes of it."""
    settings = pytest.importorskip("scikit_build_core.settings.skbuild_read_settings")
    iso, noiso = _build_env_pythonpath(tmp_path, True), _build_env_pythonpath(tmp_path, False)

    def build_dir(pythonpath: str) -> str:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        if pythonpath:
            env["PYTHONPATH"] = pythonpath
        r = settings.SettingsReader.from_file(ROOT / "pyproject.toml", env=env, state="wheel")
        return str(r.settings.build_dir)

    assert build_dir(noiso) == "build/{wheel_tag}"
    assert build_dir(iso) == "build/isolated-{wheel_tag}", iso


def test_wheel_installs_in_a_fresh_venv(wheel):
    env_dir = WORK / "venv"
    venv.EnvBuilder(clear=True, with_pip=True).create(env_dir)
    py = env_dir / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    # the fresh venv sees nothing of this process's import path
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    r = subprocess.run(
        [str(py), "-m", "pip", "install", "-q", "numpy"], capture_output=True, text=True, env=clean
    )
    if r.returncode != 0:
        pytest.skip(f"no package index to install numpy into the fresh venv: {r.stderr[-300:]}")
    run([py, "-m", "pip", "install", "-q", "--no-deps", wheel], env=clean)
    where = run(
        [py, "-c", "import sospnp; print(sospnp.__file__)"], cwd=WORK, env=clean
    ).stdout.strip()
    assert Path(where).resolve().is_relative_to(env_dir.resolve()), where  # not this tree
    r = run([py, SMOKE], cwd=WORK, env=clean)
    assert "wheel smoke test ok" in r.stdout
