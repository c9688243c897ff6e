"""sospnp's raw SDP bound gamma against the same 10x10 SOS program solved by
cvxpy with Clarabel and with SCS (coefficients from the oracle's own expansion)."""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from helpers import describe, solve

sospnp = pytest.importorskip("sospnp")
pytest.importorskip("cvxpy")

CASES = [
    (kind, n, noise)
    for kind in ("ordinary", "planar", "quasi_singular")
    for n, noise in [(4, 0.0), (4, 2.0), (6, 1.0), (10, 0.5), (20, 5.0), (50, 1.0), (200, 2.0)]
]


@pytest.mark.parametrize("kind,n,noise", CASES)
def test_gamma_matches_cvxpy(kind, n, noise):
    seed = O.stable_seed("sdp", kind, n, noise)
    inst = O.make_instance(np.random.default_rng(seed), kind, n, noise)
    where = describe(inst, seed)
    res = solve(sospnp, inst)
    P, _ = O.cost_matrix(inst["points3d"], inst["bearings"])
    scale = O.cost_scale(P)
    g_clarabel = O.sdp_bound_cvxpy(inst["points3d"], inst["bearings"], solver="CLARABEL")
    g_scs = O.sdp_bound_cvxpy(inst["points3d"], inst["bearings"], solver="SCS")
    assert abs(res.gamma - g_clarabel) <= 1e-6 * scale, (
        f"{where}: gamma {res.gamma!r} vs Clarabel {g_clarabel!r} "
        f"(diff {(res.gamma - g_clarabel) / scale:.2e} * trace P)"
    )
    assert abs(res.gamma - g_scs) <= 1e-3 * scale, f"{where}: gamma {res.gamma!r} vs SCS {g_scs!r}"
    # the rigorous bound sits below the raw one and below the true minimum
    o = O.global_min_oracle(inst["points3d"], inst["bearings"])
    assert res.lower_bound <= res.gamma + 1e-12 * scale
    assert res.lower_bound <= o["cost"] + 1e-12 * scale
    assert res.gamma <= o["cost"] + 1e-6 * scale
