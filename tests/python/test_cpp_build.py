"""The C++ library through CMake: the C++ unit tests, and the C++ example built both ways a user
would (add_subdirectory of the source tree, and find_package(sospnp) after cmake --install), on
the one C++ build the suite shares (the ``cpp_build`` fixture in conftest.py). Also: CMake's
message when Eigen cannot be found (no Python traceback)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cpp_tests_in_cmakelists

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake not available")


def test_cpp_unit_tests(cpp_build):
    """test_core where the build has no sanitizers (with them, test_sanitizers.py runs every C++
    test, test_core included: running it twice would cost a minute and prove nothing more)."""
    if cpp_build.sanitize:
        pytest.skip("test_sanitizers.py runs test_core under ASan + UBSan")
    res = cpp_build.run([cpp_build.test_binary("test_core")], env=cpp_build.env, timeout=900)
    assert " 0 failed" in res.stdout


def test_every_cpp_test_is_built(cpp_build):
    tests = cpp_tests_in_cmakelists()
    names = {t for t, _ in tests}
    assert {"test_core", "test_slices", "test_lasserre", "test_certificate"} <= names
    for target, _ in tests:
        assert cpp_build.test_binary(target).is_file(), target


def test_cpp_example_add_subdirectory(cpp_build):
    res = cpp_build.run([cpp_build.tree / "example"], env=cpp_build.env)
    assert "certified 1" in res.stdout


def test_cpp_example_installed(cpp_build):
    """examples/cpp against the installed package config: compiles example.cc only."""
    b = cpp_build
    assert (b.prefix / "include" / "sospnp" / "sospnp.h").is_file()
    ex = b.root / "example-installed"
    prefixes = ";".join(p for p in (str(b.prefix), b.eigen) if p)
    b.run(
        [
            "cmake",
            "-S",
            ROOT / "examples" / "cpp",
            "-B",
            ex,
            *b.generator,
            f"-DCMAKE_PREFIX_PATH={prefixes}",
            "-DSOSPNP_SOURCE_DIR=",
        ]
    )
    b.run(["cmake", "--build", ex])
    res = b.run([ex / "example"], env=b.env)
    assert "certified 1" in res.stdout


def test_missing_eigen_is_a_clear_cmake_error(tmp_path):
    """No Eigen anywhere and a Python without cmeel: a CMake message, no Python traceback."""
    py = tmp_path / "python-without-cmeel"
    py.write_text(f'#!/bin/sh\nexec {sys.executable} -I -S "$@"\n')  # no site-packages
    py.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if k not in ("CMAKE_PREFIX_PATH", "Eigen3_DIR")}
    res = subprocess.run(
        [
            "cmake",
            "-S",
            str(ROOT),
            "-B",
            str(tmp_path / "b"),
            f"-DPython_EXECUTABLE={py}",
            "-DCMAKE_IGNORE_PREFIX_PATH=/usr;/usr/local",
            "-DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    if res.returncode == 0:
        pytest.skip("an Eigen was found anyway on this machine")
    assert "Traceback" not in res.stdout + res.stderr
    assert "sospnp needs Eigen" in res.stderr and "python -m cmeel cmake" in res.stderr
