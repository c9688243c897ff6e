"""Shared fixtures for the Python test-suite of sospnp.

The oracle self-tests (test_oracles.py) need only numpy/scipy/cvxpy; every other
module skips itself when ``sospnp`` cannot be imported.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import numpy as np
import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parents[1]  # <repo>/tests/python -> <repo>

# make `import oracles` / `import helpers` work under any pytest import mode
if str(TESTS_DIR) not in sys.path:
    sys.path.insert(0, str(TESTS_DIR))


def pytest_configure(config):
    """SOSPNP_SIMD_LIMIT=0 (1, 2) caps the copy of the per-point kernels that sospnp._core runs in
    this process (and each xdist worker): .ci/portable runs tests on the portable copy of a GCC
    build so. Subprocesses (the CLI's tests) run their own default copy."""
    limit = os.environ.get("SOSPNP_SIMD_LIMIT")
    if limit is not None:
        from sospnp import _core

        _core._set_simd_limit(int(limit))


def pytest_report_header(config):
    try:
        from sospnp import _core
    except ImportError:
        return None
    return f"sospnp SIMD copy: {_core._simd_name()}"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """<repo>/../shared (data and notes shared between the project's checkouts). Tests use the
    data shipped in the package instead (``data_dir``), so a plain clone runs them all."""
    return REPO_ROOT.parent / "shared"


def shipped_data_dir() -> Path:
    """The data shipped in the package (sospnp/data: the demo, the SQPnP examples), from the
    installed sospnp when it has it, else from the source tree."""
    try:
        from importlib import resources

        d = Path(str(resources.files("sospnp") / "data"))
        if d.is_dir():
            return d
    except (ImportError, TypeError):
        pass
    return REPO_ROOT / "python" / "sospnp" / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return shipped_data_dir()


@pytest.fixture
def rng(request):
    """A Generator seeded from the test's node id, so every test is deterministic."""
    import zlib

    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))


# --------------------------------------------------------------------------- the C++ build
#
# ONE CMake build serves every test that needs compiled C++ (test_cpp_build.py,
# test_sanitizers.py): examples/cpp with add_subdirectory(<repo>) and the C++ tests, compiled
# with AddressSanitizer + UndefinedBehaviorSanitizer (-O1 -g1) where the compiler can, then
# installed into a prefix for the find_package(sospnp) route. It lives in the repository's
# build tree (build/tests-cpp, ignored by git, removed with `rm -rf build`), so a second run
# recompiles only what changed. SOSPNP_TEST_BUILD_DIR chooses another folder;
# SOSPNP_SKIP_SANITIZERS=1 builds without sanitizers (the sanitizer tests then skip).

SAN_ENV = {
    "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1:strict_string_checks=1:"
    "detect_stack_use_after_return=1",
    "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1",
}


def cmeel_eigen_prefix() -> str | None:
    """The CMake prefix of the cmeel-eigen wheel (what ``python -m cmeel cmake`` prints)."""
    try:
        import cmeel
    except ImportError:
        return None
    return str(Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix")


def cpp_tests_in_cmakelists() -> list[tuple[str, list[str]]]:
    """(target, arguments) of every add_test() in the top-level CMakeLists.txt."""
    import re

    text = (REPO_ROOT / "CMakeLists.txt").read_text()
    return [
        (m.group(1), m.group(2).split())
        for m in re.finditer(r"add_test\(NAME \w+ COMMAND (\w+)([^)]*)\)", text)
    ]


def _sanitizers_link(tmp: Path) -> bool:
    import os
    import subprocess

    src = tmp / "probe.cc"
    src.write_text("int main() { return 0; }\n")
    cxx = os.environ.get("CXX", "c++")
    try:
        r = subprocess.run(
            [cxx, "-fsanitize=address,undefined", str(src), "-o", str(tmp / "probe")],
            capture_output=True,
            text=True,
        )
    except OSError:
        return False
    return r.returncode == 0


class CppBuild:
    """The shared C++ build: ``tree`` (examples/cpp + add_subdirectory: ``tree/example`` and
    the C++ tests in ``tree/sospnp``), ``prefix`` (its cmake --install), ``sanitize``."""

    def __init__(self, root: Path, sanitize: bool, generator: list[str], eigen: str | None):
        self.root, self.sanitize, self.generator, self.eigen = root, sanitize, generator, eigen
        self.tree, self.prefix = root / "tree", root / "prefix"

    @property
    def env(self) -> dict:
        import os

        return dict(os.environ, **SAN_ENV) if self.sanitize else dict(os.environ)

    def test_binary(self, target: str) -> Path:
        return self.tree / "sospnp" / target

    def run(self, cmd, timeout=1800, **kw):
        import subprocess

        res = subprocess.run(
            [str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, **kw
        )
        assert res.returncode == 0, (
            f"{cmd} failed (rc={res.returncode}):\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}"
        )
        return res


def _remove_old_temp_cache() -> None:
    """Earlier versions kept the sanitizer build in the system temp folder, never cleaned:
    remove this checkout's one (several hundred MB)."""
    import hashlib
    import shutil
    import tempfile

    old = Path(tempfile.gettempdir()) / (
        "sospnp-sanitize-" + hashlib.sha1(str(REPO_ROOT).encode()).hexdigest()[:10]
    )
    if (old / "CMakeCache.txt").is_file():
        shutil.rmtree(old, ignore_errors=True)


@pytest.fixture(scope="session")
def cpp_build(tmp_path_factory) -> CppBuild:
    import json
    import os
    import shutil

    if shutil.which("cmake") is None:
        pytest.skip("cmake not available")
    root = Path(os.environ.get("SOSPNP_TEST_BUILD_DIR", REPO_ROOT / "build" / "tests-cpp"))
    root.mkdir(parents=True, exist_ok=True)
    _remove_old_temp_cache()
    sanitize = os.environ.get("SOSPNP_SKIP_SANITIZERS") != "1" and _sanitizers_link(
        tmp_path_factory.mktemp("probe")
    )
    gen = ["-G", "Ninja"] if shutil.which("ninja") else []
    b = CppBuild(root, sanitize, gen, cmeel_eigen_prefix())
    args = [
        *gen,
        f"-DSOSPNP_SOURCE_DIR={REPO_ROOT}",
        "-DSOSPNP_BUILD_TESTS=ON",
        f"-DCMAKE_INSTALL_PREFIX={b.prefix}",
        f"-DPython_EXECUTABLE={sys.executable}",
    ]
    if b.eigen:
        args.append(f"-DCMAKE_PREFIX_PATH={b.eigen}")
    if shutil.which("ccache") and os.environ.get("SOSPNP_TEST_CCACHE", "1") != "0":
        args.append("-DCMAKE_CXX_COMPILER_LAUNCHER=ccache")  # speeds a rebuild from scratch
    if sanitize:  # -O1 -g1: the sanitizers' usual setting, and a quicker compile than -O3
        args += [
            "-DSOSPNP_SANITIZE=ON",
            "-DCMAKE_BUILD_TYPE=RelWithDebInfo",
            "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1",
        ]
    else:
        args += ["-DSOSPNP_SANITIZE=OFF", "-DCMAKE_BUILD_TYPE=Release"]
    stamp = root / "configure-args.json"
    with _build_lock(root / "build.lock"):  # pytest-xdist: one worker builds, the others wait
        if not (
            stamp.exists()
            and json.loads(stamp.read_text()) == args
            and (b.tree / "CMakeCache.txt").exists()
        ):
            shutil.rmtree(b.tree, ignore_errors=True)  # other settings: configure afresh
            b.run(["cmake", "-S", REPO_ROOT / "examples" / "cpp", "-B", b.tree, *args])
            stamp.write_text(json.dumps(args))
        b.run(["cmake", "--build", b.tree, "-j", str(os.cpu_count() or 2)], timeout=3600)
        b.run(["cmake", "--install", b.tree])
    return b


@contextlib.contextmanager
def _build_lock(path: Path):
    """An exclusive lock on `path` (POSIX flock; no lock where fcntl is missing)."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(path, "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def pytest_collection_modifyitems(config, items):
    """test_cpp_build.py first, test_sanitizers.py last: under pytest-xdist the first worker
    starts the shared C++ build (the longest step) at once while the others run the Python tests,
    and the sanitizer runs (one binary per core) come when those are done."""
    order = {"test_cpp_build.py": 0, "test_sanitizers.py": 2}
    items.sort(key=lambda item: order.get(item.path.name, 1))  # stable
