"""Every C++ test (each add_test() of CMakeLists.txt) under AddressSanitizer (leak detection on)
and UndefinedBehaviorSanitizer: "0 failed" and no sanitizer report.

The build is the suite's one shared C++ build (the ``cpp_build`` fixture in conftest.py, in
build/tests-cpp: compiled once, then incrementally); the binaries run concurrently, one per core.
SOSPNP_SKIP_SANITIZERS=1 skips these.
"""

from __future__ import annotations

import pytest
from conftest import cpp_tests_in_cmakelists

REPORT_MARKERS = (
    "ERROR: AddressSanitizer",
    "ERROR: LeakSanitizer",
    "runtime error:",
    "SUMMARY: AddressSanitizer",
    "SUMMARY: UndefinedBehaviorSanitizer",
)


@pytest.fixture(scope="module")
def sanitizer_runs(cpp_build):
    """Every C++ test binary under the sanitizers, run concurrently (one per core, the longest
    first): {target: (returncode, stdout, stderr)}. Under pytest-xdist this file's tests stay on
    one worker (--dist loadfile), so the runs would otherwise take one core in turn."""
    import os
    import subprocess
    from concurrent.futures import ThreadPoolExecutor

    if not cpp_build.sanitize:
        pytest.skip(
            "built without sanitizers (SOSPNP_SKIP_SANITIZERS=1, or the compiler cannot "
            "link -fsanitize=address,undefined)"
        )

    def run(test):
        target, args = test
        p = subprocess.run(
            [str(cpp_build.test_binary(target)), *args],
            capture_output=True,
            text=True,
            env=cpp_build.env,
            timeout=900,
        )
        return target, (p.returncode, p.stdout, p.stderr)

    tests = sorted(cpp_tests_in_cmakelists(), key=lambda t: t[0] != "test_generalized")
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        return dict(pool.map(run, tests))


@pytest.mark.parametrize("target,args", cpp_tests_in_cmakelists())
def test_under_asan_ubsan(sanitizer_runs, target, args):
    returncode, stdout, stderr = sanitizer_runs[target]
    out = stdout + stderr
    for marker in REPORT_MARKERS:
        assert marker not in out, f"{target}: sanitizer report\n{out[-6000:]}"
    assert returncode == 0, f"{target}: rc={returncode}\n{out[-6000:]}"
    assert " 0 failed" in stdout, f"{target}: failures\n{stdout[-4000:]}"
