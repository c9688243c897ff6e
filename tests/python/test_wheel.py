"""Packaging: the sdist holds what a build needs, `pip wheel .` of the unpacked sdist builds a
wheel, and the wheel installs into a fresh venv (no access to this tree) that imports sospnp and
solves a pose.

CI time: the one C++ build is incremental across runs. The sdist is unpacked into a fixed
folder (build/wheel-test/src) where only files whose content changed are rewritten (fresh
mtimes), and the wheel is built there with a persistent scikit-build-core build dir
(-C build-dir=build/wheel-test/cmake) and without build isolation (the test env has
scikit-build-core, nanobind, cmeel-eigen, cmake, ninja: the test extras). The first run costs one
full build; later runs only what changed. SOSPNP_SKIP_WHEEL_TEST=1 skips it.
"""

import os
import subprocess
import sys
import tarfile
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WORK = ROOT / "build" / "wheel-test"

pytestmark = pytest.mark.skipif(os.environ.get("SOSPNP_SKIP_WHEEL_TEST") == "1",
                                reason="SOSPNP_SKIP_WHEEL_TEST=1")

SMOKE = ROOT / "tests" / "smoke_wheel.py"  # also cibuildwheel's test-command


def run(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def sync_extract(sdist: Path, dest: Path) -> Path:
    """Unpack, rewriting only members whose bytes changed (so ninja rebuilds only those)."""
    with tarfile.open(sdist) as tf:
        top = None
        for m in tf.getmembers():
            if not m.isfile():
                continue
            rel = Path(m.name)
            top = top or rel.parts[0]
            out = dest / rel
            data = tf.extractfile(m).read()
            if out.exists() and out.read_bytes() == data:
                continue
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(data)
    return dest / top


@pytest.fixture(scope="module")
def sdist(tmp_path_factory):
    pytest.importorskip("scikit_build_core")
    pytest.importorskip("nanobind")
    out = tmp_path_factory.mktemp("sdist")
    code = ("import sys; from scikit_build_core.build import build_sdist; "
            "print(build_sdist(sys.argv[1]))")
    name = run([sys.executable, "-c", code, out], cwd=ROOT).stdout.strip().splitlines()[-1]
    return out / name


def test_sdist_has_what_a_build_needs(sdist):
    with tarfile.open(sdist) as tf:
        names = {Path(n).relative_to(Path(n).parts[0]).as_posix() for n in tf.getnames()
                 if len(Path(n).parts) > 1}
    for need in ["pyproject.toml", "CMakeLists.txt", "README.md", "include/sospnp/camera.h",
                 "src/geometry/camera.cc", "python/bindings/solve.cc",
                 "python/sospnp/__init__.py", "python/sospnp/cv.py", "python/sospnp/colmap.py",
                 "cmake/sospnpConfig.cmake.in"]:
        assert need in names, f"sdist lacks {need}"
    if (ROOT / "LICENSE").exists():
        assert "LICENSE" in names


def test_wheel_from_sdist_installs_in_a_fresh_venv(sdist):
    src = sync_extract(sdist, WORK / "src")
    dist = WORK / "dist"
    dist.mkdir(parents=True, exist_ok=True)
    for w in dist.glob("*.whl"):
        w.unlink()
    run([sys.executable, "-m", "pip", "wheel", src, "--no-deps", "--no-build-isolation",
         "-w", dist, f"-Cbuild-dir={WORK / 'cmake'}", "-Ccmake.build-type=Release"],
        env={**os.environ, "CMAKE_BUILD_PARALLEL_LEVEL": os.environ.get(
            "CMAKE_BUILD_PARALLEL_LEVEL", "2")})
    wheels = list(dist.glob("sospnp-*.whl"))
    assert len(wheels) == 1, wheels
    env_dir = WORK / "venv"
    venv.EnvBuilder(clear=True, with_pip=True).create(env_dir)
    py = env_dir / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    # the fresh venv sees nothing of this process's import path
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "numpy"], capture_output=True,
                       text=True, env=clean)
    if r.returncode != 0:
        pytest.skip(f"no package index to install numpy into the fresh venv: {r.stderr[-300:]}")
    run([py, "-m", "pip", "install", "-q", "--no-deps", wheels[0]], env=clean)
    where = run([py, "-c", "import sospnp; print(sospnp.__file__)"], cwd=WORK,
                env=clean).stdout.strip()
    assert Path(where).resolve().is_relative_to(env_dir.resolve()), where  # not this tree
    r = run([py, SMOKE], cwd=WORK, env=clean)
    assert "wheel smoke test ok" in r.stdout
