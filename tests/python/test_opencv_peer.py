"""OpenCV's PnP solvers never reach a lower Eq.(1) cost than sospnp.

cv2.solvePnP returns rvec/tvec world->camera, the same convention as sospnp.
Both get the same pixels and K; costs use normalize(K^-1 [x, y, 1]) bearings.
"""

from __future__ import annotations

import numpy as np
import oracles as O
import pytest
from helpers import describe

sospnp = pytest.importorskip("sospnp")
cv2 = pytest.importorskip("cv2")

FLAGS = {
    "EPNP": cv2.SOLVEPNP_EPNP,
    "SQPNP": cv2.SOLVEPNP_SQPNP,
    "ITERATIVE": cv2.SOLVEPNP_ITERATIVE,
}
NS = [6, 8, 10, 15, 20, 30, 50, 100]
NOISES = [0.0, 0.5, 1.0, 2.0, 5.0]


def _cases():
    for kind in ("ordinary", "planar"):
        for k in range(50):  # 100 instances in all
            yield kind, NS[k % len(NS)], NOISES[(k // len(NS)) % len(NOISES)], k


@pytest.mark.parametrize("kind,n,noise,k", list(_cases()))
def test_opencv_never_better(kind, n, noise, k):
    seed = O.stable_seed("opencv", kind, n, k)
    inst = O.make_instance(np.random.default_rng(seed), kind, n, noise)
    where = describe(inst, seed)
    X, U = inst["points3d"], inst["bearings"]
    res = sospnp.solve_pnp(X, inst["points2d"], inst["K"])
    P, _ = O.cost_matrix(X, U)
    scale = O.cost_scale(P)
    ours = O.eq1_cost(res.R, res.t, X, U)
    assert abs(ours - res.cost) <= 1e-9 * ours + 1e-12 * scale
    obj = np.ascontiguousarray(X.reshape(-1, 1, 3))
    img = np.ascontiguousarray(inst["points2d"].reshape(-1, 1, 2))
    for name, flag in FLAGS.items():
        ok, rvec, tvec = cv2.solvePnP(obj, img, inst["K"], None, flags=flag)
        if not ok:
            continue
        R_cv = cv2.Rodrigues(rvec)[0]
        t_cv = tvec.reshape(3)
        if not np.all(np.isfinite(R_cv)) or not np.all(np.isfinite(t_cv)):
            continue
        cost_cv = O.eq1_cost(R_cv, t_cv, X, U)
        assert cost_cv >= ours - 1e-12 * scale, (
            f"{where}: cv2 {name} reaches Eq.(1) cost {cost_cv!r} < sospnp {ours!r}"
        )
        # even with the best translation for OpenCV's rotation
        cost_cv_t = O.eq1_cost(R_cv, O.optimal_t(R_cv, X, U), X, U)
        assert cost_cv_t >= ours - 1e-12 * scale, (
            f"{where}: cv2 {name}'s rotation with optimal t: {cost_cv_t!r} < sospnp {ours!r}"
        )
