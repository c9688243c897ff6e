"""Build the C++ library with CMake, run the C++ unit tests, and build + run the C++ example
against the installed package config (find_package(sospnp)) and through add_subdirectory."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake not available")


def _eigen_prefix() -> str:
    import cmeel  # noqa: F401  (cmeel-eigen is a test extra)

    return str(Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix")


def _run(cmd, **kw):
    res = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert res.returncode == 0, f"{cmd} failed:\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}"
    return res


@pytest.fixture(scope="module")
def cpp_build(tmp_path_factory):
    build = tmp_path_factory.mktemp("cpp")
    prefix = tmp_path_factory.mktemp("prefix")
    gen = ["-G", "Ninja"] if shutil.which("ninja") else []
    _run(["cmake", "-S", str(ROOT), "-B", str(build / "lib"), *gen, "-DSOSPNP_BUILD_TESTS=ON",
          f"-DCMAKE_PREFIX_PATH={_eigen_prefix()}", f"-DCMAKE_INSTALL_PREFIX={prefix}",
          f"-DPython_EXECUTABLE={sys.executable}"])
    _run(["cmake", "--build", str(build / "lib"), "-j", str(os.cpu_count() or 2)])
    _run(["cmake", "--install", str(build / "lib")])
    return build, prefix, gen


def test_cpp_unit_tests(cpp_build):
    build, _, _ = cpp_build
    res = _run([str(build / "lib" / "test_core")])
    assert " 0 failed" in res.stdout


def test_cpp_example_installed(cpp_build):
    build, prefix, gen = cpp_build
    _run(["cmake", "-S", str(ROOT / "examples" / "cpp"), "-B", str(build / "ex"), *gen,
          f"-DCMAKE_PREFIX_PATH={prefix};{_eigen_prefix()}"])
    _run(["cmake", "--build", str(build / "ex")])
    res = _run([str(build / "ex" / "example")])
    assert "certified 1" in res.stdout


def test_cpp_example_add_subdirectory(cpp_build):
    build, _, gen = cpp_build
    _run(["cmake", "-S", str(ROOT / "examples" / "cpp"), "-B", str(build / "ex2"), *gen,
          f"-DSOSPNP_SOURCE_DIR={ROOT}", f"-DCMAKE_PREFIX_PATH={_eigen_prefix()}"])
    _run(["cmake", "--build", str(build / "ex2")])
    res = _run([str(build / "ex2" / "example")])
    assert "certified 1" in res.stdout
