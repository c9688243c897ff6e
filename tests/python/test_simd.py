"""The SIMD copies of the per-point kernels, through the Python test hook (src/simd/dispatch.h,
docs/platforms.md): every copy this build and CPU have gives the same bearings bit for bit, and
the same certified pose up to the last bits of the sums, on one seeded scene."""

import numpy as np
import pytest
import sospnp
from sospnp import _core


@pytest.fixture
def copies():
    """(limit, name) of each copy this build and CPU have, widest first, with the lowest cap
    that selects it (a portable build: [(0, "portable")]); the cap restored."""
    found = {}
    prev = _core._set_simd_limit(2)
    try:
        for limit in (2, 1, 0):
            _core._set_simd_limit(limit)
            found[_core._simd_name()] = limit
        yield [(v, k) for k, v in found.items()]
    finally:
        _core._set_simd_limit(prev)


def test_the_hook_caps_the_copy(copies):
    assert copies[-1] == (0, "portable")
    assert {name for _, name in copies} <= {"avx512", "avx2", "portable"}
    prev = _core._set_simd_limit(0)
    assert _core._simd_name() == "portable"
    assert _core._set_simd_limit(prev) == 0


def test_copies_agree(copies):
    rng = np.random.default_rng(28)
    n = 257  # not a multiple of any lane count
    px = rng.uniform([0, 0], [1280, 960], size=(n, 2))
    cams = [
        sospnp.Camera("pinhole", fx=900.0, fy=910.0, cx=645.3, cy=478.9),
        sospnp.Camera(
            "opencv",
            fx=900.0,
            fy=910.0,
            cx=645.3,
            cy=478.9,
            dist=[-0.28, 0.09, 1.2e-3, -8e-4, -0.012],
        ),
        sospnp.Camera(
            "fisheye", fx=420.0, fy=420.0, cx=645.3, cy=478.9, dist=[0.06, -0.015, 0.004, -0.0008]
        ),
    ]
    a = 0.4
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    t = np.array([0.2, -0.1, 6.0])
    X = rng.uniform(-2, 2, (n, 3))
    U = X @ R.T + t + rng.normal(0, 1e-3, (n, 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    bearings, solves = {}, {}
    for limit, name in copies:
        _core._set_simd_limit(limit)
        assert _core._simd_name() == name
        bearings[name] = [c.pixels_to_bearings(px).tobytes() for c in cams]
        solves[name] = sospnp.solve_pnp(X, bearings=U)
    ref = solves["portable"]
    assert ref.certified and np.abs(ref.R - R).max() < 1e-3
    for name in bearings:
        assert bearings[name] == bearings["portable"], name  # no FMA in any camera copy
        s = solves[name]
        assert s.certified, name
        assert np.abs(s.R - ref.R).max() < 1e-12, name
        assert abs(s.cost - ref.cost) <= 1e-10 * ref.cost, name
