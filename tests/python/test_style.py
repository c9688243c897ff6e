"""Formatting and lint are part of the test suite: clang-format (the committed .clang-format) for
the C++ sources and ruff (pyproject.toml's [tool.ruff]) for the Python ones. Both tools come
from the package index with the test extras; the checks are skipped only when a tool is absent.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CPP_DIRS = ("src", "include", "python", "tests/cpp", "examples")


def _tool(name: str) -> str | None:
    here = Path(sys.executable).parent / name  # the venv's own copy first
    return str(here) if here.exists() else shutil.which(name)


def test_cpp_sources_are_clang_formatted():
    cf = _tool("clang-format")
    if cf is None:
        pytest.skip("clang-format not installed (it is in the test extras)")
    files = sorted(str(p) for d in CPP_DIRS for ext in ("*.h", "*.cc")
                   for p in (ROOT / d).rglob(ext))
    assert files
    r = subprocess.run([cf, "--style=file", "--dry-run", "--Werror", *files], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-4000:]


def test_python_sources_pass_ruff():
    ruff = _tool("ruff")
    if ruff is None:
        pytest.skip("ruff not installed (it is in the test extras)")
    r = subprocess.run([ruff, "check", "--no-cache", "python", "bench", "tests"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
