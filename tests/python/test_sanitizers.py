"""Every C++ test (each add_test() of CMakeLists.txt) under AddressSanitizer (leak detection on)
and UndefinedBehaviorSanitizer: "0 failed" and no sanitizer report.

The build is the suite's one shared C++ build (the ``cpp_build`` fixture in conftest.py, in
build/tests-cpp: compiled once, then incrementally). SOSPNP_SKIP_SANITIZERS=1 skips these.
"""

from __future__ import annotations

import pytest
from conftest import cpp_tests_in_cmakelists

REPORT_MARKERS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:",
                  "SUMMARY: AddressSanitizer", "SUMMARY: UndefinedBehaviorSanitizer")


@pytest.mark.parametrize("target,args", cpp_tests_in_cmakelists())
def test_under_asan_ubsan(cpp_build, target, args):
    import subprocess

    if not cpp_build.sanitize:
        pytest.skip("built without sanitizers (SOSPNP_SKIP_SANITIZERS=1, or the compiler cannot "
                    "link -fsanitize=address,undefined)")
    p = subprocess.run([str(cpp_build.test_binary(target)), *args], capture_output=True,
                       text=True, env=cpp_build.env, timeout=900)
    out = p.stdout + p.stderr
    for marker in REPORT_MARKERS:
        assert marker not in out, f"{target}: sanitizer report\n{out[-6000:]}"
    assert p.returncode == 0, f"{target}: rc={p.returncode}\n{out[-6000:]}"
    assert " 0 failed" in p.stdout, f"{target}: failures\n{p.stdout[-4000:]}"
