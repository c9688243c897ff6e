"""Shared fixtures for the Python test-suite of sospnp.

The oracle self-tests (test_oracles.py) need only numpy/scipy/cvxpy; every other
module skips itself when ``sospnp`` cannot be imported.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parents[1]  # <repo>/tests/python -> <repo>

# make `import oracles` / `import helpers` work under any pytest import mode
if str(TESTS_DIR) not in sys.path:
    sys.path.insert(0, str(TESTS_DIR))


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """<repo>/../shared (data and notes shared between the project's checkouts)."""
    return REPO_ROOT.parent / "shared"


@pytest.fixture
def rng(request):
    """A Generator seeded from the test's node id, so every test is deterministic."""
    import zlib

    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))
