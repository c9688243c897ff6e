"""Build the C++ tests with -DSOSPNP_SANITIZE=ON (ASan + UBSan) and run them.

test_core, test_slices (--no-time), test_lasserre and test_certificate must report "0 failed" and
no sanitizer report. Only the four test targets are built (-O1 -g1, RelWithDebInfo). The build
directory is
kept between runs under the system temp dir (one per checkout; ninja rebuilds only what
changed), so the first run is slow (several minutes on 2 busy cores) and later runs take
seconds. Set SOSPNP_SANITIZE_BUILD_DIR to choose the directory, SOSPNP_SKIP_SANITIZERS=1 to skip.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = [
    pytest.mark.skipif(shutil.which("cmake") is None or shutil.which("ninja") is None,
                       reason="cmake and ninja needed"),
    pytest.mark.skipif(os.environ.get("SOSPNP_SKIP_SANITIZERS") == "1",
                       reason="SOSPNP_SKIP_SANITIZERS=1"),
]

SAN_ENV = {
    "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1:strict_string_checks=1:"
                    "detect_stack_use_after_return=1",
    "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1",
}
REPORT_MARKERS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:",
                  "SUMMARY: AddressSanitizer", "SUMMARY: UndefinedBehaviorSanitizer")


def _eigen_prefix() -> str:
    import cmeel  # noqa: F401  (cmeel-eigen is a test extra)

    return str(Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix")


def _sanitizers_work(tmp: Path) -> bool:
    src = tmp / "probe.cc"
    src.write_text("int main() { return 0; }\n")
    cxx = os.environ.get("CXX", "c++")
    r = subprocess.run([cxx, "-fsanitize=address,undefined", str(src), "-o", str(tmp / "probe")],
                       capture_output=True, text=True)
    return r.returncode == 0


@pytest.fixture(scope="module")
def san_build():
    default = Path(tempfile.gettempdir()) / (
        "sospnp-sanitize-" + hashlib.sha1(str(ROOT).encode()).hexdigest()[:10])
    build = Path(os.environ.get("SOSPNP_SANITIZE_BUILD_DIR", default))
    build.mkdir(parents=True, exist_ok=True)
    if not _sanitizers_work(build):
        pytest.skip("the compiler cannot link -fsanitize=address,undefined here")
    if not (build / "build.ninja").exists():
        cfg = subprocess.run(
            ["cmake", "-S", str(ROOT), "-B", str(build), "-G", "Ninja",
             "-DSOSPNP_SANITIZE=ON", "-DSOSPNP_BUILD_TESTS=ON", "-DSOSPNP_BUILD_PYTHON=OFF",
             "-DCMAKE_BUILD_TYPE=RelWithDebInfo", "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1",
             f"-DCMAKE_PREFIX_PATH={_eigen_prefix()}", f"-DPython_EXECUTABLE={sys.executable}"],
            capture_output=True, text=True)
        assert cfg.returncode == 0, cfg.stdout[-3000:] + cfg.stderr[-3000:]
    jobs = str(os.cpu_count() or 2)
    b = subprocess.run(["cmake", "--build", str(build), "-j", jobs, "--target", "test_core",
                        "test_slices", "test_lasserre", "test_certificate"],
                       capture_output=True, text=True, timeout=1800)
    assert b.returncode == 0, b.stdout[-4000:] + b.stderr[-4000:]
    return build


@pytest.mark.parametrize("target,args", [("test_core", []), ("test_slices", ["--no-time"]),
                                         ("test_lasserre", []), ("test_certificate", [])])
def test_under_asan_ubsan(san_build, target, args):
    env = dict(os.environ, **SAN_ENV)
    p = subprocess.run([str(san_build / target), *args], capture_output=True, text=True, env=env,
                       timeout=600)
    out = p.stdout + p.stderr
    for marker in REPORT_MARKERS:
        assert marker not in out, f"{target}: sanitizer report\n{out[-6000:]}"
    assert p.returncode == 0, f"{target}: rc={p.returncode}\n{out[-6000:]}"
    assert " 0 failed" in p.stdout, f"{target}: failures\n{p.stdout[-4000:]}"
