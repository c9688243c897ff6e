"""Algorithm 2 (method="slices") and the default method="auto", against independent oracles.

Two sets of data:

* ``data/nontight.json`` (see ``test_nontight_fixtures.py``): PnP instances on which the 10x10
  relaxation (Algorithm 1) is NOT tight, with the true minimum ``true_min`` from a heavy
  many-start oracle. Here method="relaxation" cannot certify; method="auto" must still find the
  true minimum (through the slices) and report it honestly as uncertified, with Algorithm 1's
  rigorous lower bound and the gap; method="slices" gives an upper bound that converges to the
  minimum at the O(1/N^2) rate of docs/slices.md.
* ordinary random instances (``oracles.make_instance``), on which the relaxation certifies:
  method="auto" must then be method="relaxation" exactly, and the polished slices must reach the
  certified minimum; method="slices" must not depend on ``num_threads``.

Behind-camera fixtures. The fixture data are outlier-like, and on five of the eight fixtures
the global minimum of Eq. (1) has at most half of the points in front of the camera. sospnp's
documented rule (types.h, ``Status::kBehindCamera``) then returns the best minimum *in front of*
the camera as the pose, with status "behind_camera", and keeps the global minimum in
``solutions`` (sorted by cost, so ``solutions[0]``). On those fixtures these tests check the
global minimum in ``solutions[0]`` and the behind-camera status; on the others they check
``cost == true_min`` and status "best_found" (auto) / "upper_bound" (slices). ``slice_bound``
is the raw best slice value (before polish); ``upper_bound`` is the lowest cost found, i.e.
min(slice_bound, solutions[0].cost).

Slices are counted as SDPs solved, on the angle grid th_k = k pi / N (src/sos/slices.h), whose
covering radius is r = pi / (2N). The grids for N = 25 and N = 100 are nested (every 4th slice
of N = 100 is a slice of N = 25), so the raw minimum can only go down from 25 to 100 slices.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import oracles as O
import pytest
from helpers import tol_cost


def _lowest(res):  # solutions[0] is the pose returned; the lowest minimum by cost
    return min(res.solutions, key=lambda s: s.cost)


sospnp = pytest.importorskip("sospnp")

DATA_FILE = Path(__file__).resolve().parent / "data" / "nontight.json"
REL = 1e-9  # "equal" costs: relative tolerance


def _load():
    doc = json.loads(DATA_FILE.read_text())
    out = []
    for d in doc["instances"]:
        d = dict(d)
        for k in ("points3d", "bearings", "true_q", "true_t"):
            d[k] = np.asarray(d[k], dtype=float)
        P, _ = O.cost_matrix(d["points3d"], d["bearings"])
        d["P"] = P
        d["trP"] = O.cost_scale(P)
        R = O.quat_to_rotmat(d["true_q"])
        d["front"] = 2 * O.n_positive_depth(R, d["true_t"], d["points3d"], d["bearings"]) > d["n"]
        out.append(d)
    return out


FIXTURES = _load()
IDS = [f"seed{d['seed']}-n{d['n']}{'' if d['front'] else '-behind'}" for d in FIXTURES]


def _solve(d, **kw):
    return sospnp.solve_pnp(d["points3d"], bearings=d["bearings"], **kw)


def _tiny(d):
    """Rounding allowance on a cost value of this fixture."""
    return 1e-12 * d["trP"]


def _same_min(a, b):
    return abs(a - b) <= REL * abs(b)


_MAX_P4 = {}


def _max_p4(d):
    """max of p4 over S^3: best of 20000 seeded samples, then Newton-polished (a local max
    at least as large as every sample: a slight underestimate at worst)."""
    key = d["seed"]
    if key not in _MAX_P4:
        rng = np.random.default_rng(O.stable_seed("slices-max", key))
        Qs = O.uniform_quaternions(rng, 20000)
        v = O.p4_values(d["P"], Qs)
        best = float(v.max())
        for i in np.argsort(v)[-5:]:
            _, f, _, _ = O.riemannian_newton(-d["P"], Qs[i])
            best = max(best, -f)
        _MAX_P4[key] = best
    return _MAX_P4[key]


def _covering_bound(d, n_slices):
    r = math.pi / (2 * n_slices)
    return 4.0 * (_max_p4(d) - d["true_min"]) * r * r


# ---------------------------------------------------------------------------------------------
# non-tight fixtures
# ---------------------------------------------------------------------------------------------


def test_fixtures_present():
    assert len(FIXTURES) >= 5
    assert any(d["front"] for d in FIXTURES), "no fixture with its global minimum in front"


@pytest.mark.parametrize("d", FIXTURES, ids=IDS)
def test_relaxation_not_certified(d):
    res = _solve(d, method="relaxation")
    assert not res.certified
    assert res.status != "certified"
    assert res.lower_bound <= d["true_min"] + _tiny(d)
    assert res.cost >= d["true_min"] - _tiny(d)
    assert res.n_slices == 0 and res.slice_iterations == 0


@pytest.mark.parametrize("d", FIXTURES, ids=IDS)
def test_auto_finds_true_minimum(d):
    tm = d["true_min"]
    # a fresh, independent oracle run (other seed, default sizes) agrees with the fixture
    o = O.global_min_oracle(d["points3d"], d["bearings"], seed=O.stable_seed("auto", d["seed"]))
    assert _same_min(o["cost"], tm), f"oracle {o['cost']!r} vs fixture {tm!r}"

    res = _solve(d, method="auto")
    assert res.n_slices > 0, "auto did not run the slices although Algorithm 1 could not certify"
    # the global minimum is found (first of the sorted solutions) ...
    best = _lowest(res)
    assert _same_min(best.cost, tm), f"solutions[0].cost {best.cost!r} vs true_min {tm!r}"
    assert _same_min(best.cost, o["cost"])
    # ... with a rigorous bound (over all poses; "in_front": over the poses with every depth
    # >= 0, which lies above Eq. (1)'s minimum) and an honest gap
    if res.certificate == "in_front":
        assert res.lower_bound >= tm - _tiny(d) and res.lower_bound <= res.cost + _tiny(d)
    else:
        assert res.lower_bound <= tm + _tiny(d)
    assert abs(res.gap - (res.cost - res.lower_bound)) <= 1e-12 * abs(res.cost)
    assert res.upper_bound == min(res.slice_bound, best.cost)
    if d["front"]:
        # issue 14: the wedge branch and bound proves it (was "best_found")
        assert res.status == "certified" and res.certificate == "wedges", res.status
        assert _same_min(res.cost, tm), f"cost {res.cost!r} vs true_min {tm!r}"
        assert _same_min(res.cost, o["cost"])
        assert abs(abs(float(np.dot(res.q, d["true_q"]))) - 1.0) < 1e-8, "not the true minimiser"
    else:
        # global minimum behind the camera: the best in-front minimum is returned, uncertified,
        # unless the in-front bound proves a pose with every point in front (issue 14)
        if res.certificate == "in_front":  # every depth >= 0 (an optimum on the boundary has 0s)
            U = d["bearings"] / np.linalg.norm(d["bearings"], axis=1, keepdims=True)
            depth = np.einsum("ij,ij->i", U, d["points3d"] @ res.R.T + res.t)
            assert res.status == "certified" and depth.min() >= -1e-9 * np.abs(depth).max()
            return
        # not proven (docs/in_front.md): the best pose found in front, uncertified
        assert res.status in ("behind_camera", "depth_near_zero") and not res.certified, res.status
        assert res.gap > 0 and res.certificate == "none", res.certificate
        assert 2 * res.n_positive_depth > d["n"]
        assert res.cost >= tm - _tiny(d)
        assert 2 * best.n_positive_depth <= d["n"]


@pytest.mark.parametrize("d", FIXTURES, ids=IDS)
@pytest.mark.parametrize("n_slices", [25, 100])
def test_slices_upper_bound(d, n_slices):
    tm = d["true_min"]
    res = _solve(d, method="slices", n_slices=n_slices)
    assert not res.certified
    assert res.lower_bound == -math.inf
    assert res.iterations == 0 and res.n_slices == n_slices and res.slice_iterations >= 0
    assert res.upper_bound >= tm - _tiny(d), "an 'upper bound' below the true minimum"
    assert res.slice_bound >= res.upper_bound and res.upper_bound <= res.cost
    # the polished slice points reach the global minimum on every fixture
    assert _same_min(_lowest(res).cost, tm)
    if d["front"]:
        assert res.status == "upper_bound", res.status
        assert _same_min(res.cost, tm)
    else:
        assert res.status in ("upper_bound", "behind_camera"), res.status
    # slice_bound is the raw best slice value: within the covering-radius bound of docs/slices.md
    excess = res.slice_bound - tm
    bound = _covering_bound(d, n_slices)
    assert excess <= bound + _tiny(d), f"excess {excess:.3e} > 4 (max - min) r^2 = {bound:.3e}"


def test_slices_rate():
    """25 -> 100 slices: the raw excess over the true minimum falls by clearly more than the
    first-order factor 4 (O(1/N^2) predicts up to 16), or is already at rounding level."""
    floor = 1e-12  # relative excess that counts as ~0
    ratios, zeros = [], 0
    for d in FIXTURES:
        tm = d["true_min"]
        r25 = _solve(d, method="slices", n_slices=25)
        r100 = _solve(d, method="slices", n_slices=100)
        e25 = (r25.slice_bound - tm) / tm
        e100 = (r100.slice_bound - tm) / tm
        # nested grids: the N = 100 minimum is over a superset of the N = 25 slices
        assert e100 <= e25 + 1e-13, f"seed {d['seed']}: excess rose from {e25:.3e} to {e100:.3e}"
        if e25 <= floor:
            zeros += 1
            continue
        ratios.append(min(e25 / max(e100, floor), 1e4))
    assert len(ratios) + zeros >= 3, "too few fixtures with a raw slice value to compare"
    if ratios:
        geo = float(np.exp(np.mean(np.log(ratios))))
        assert geo > 6.0, f"excess ratios 25->100 {np.round(ratios, 2)}: geometric mean {geo:.2f}"


@pytest.mark.parametrize("d", FIXTURES[:3], ids=IDS[:3])
def test_slices_threads_bit_identical_fixture(d):
    _check_threads(lambda **kw: _solve(d, method="slices", **kw), n_slices=100)


# ---------------------------------------------------------------------------------------------
# ordinary random instances
# ---------------------------------------------------------------------------------------------

ORDINARY = [(n, noise) for n in (4, 6, 10, 15, 40) for noise in (0.0, 1.0)] + [(10, 3.0), (8, 0.5)]


def _ordinary(n, noise):
    rng = np.random.default_rng(O.stable_seed("slices-auto-ordinary", n, noise))
    return O.make_instance(rng, "ordinary", n=n, noise_px=noise)


@pytest.mark.parametrize("n,noise", ORDINARY)
def test_ordinary_auto_equals_relaxation(n, noise):
    inst = _ordinary(n, noise)
    rel = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method="relaxation")
    auto = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method="auto")
    assert rel.certified and rel.status == "certified"
    assert auto.certified and auto.status == "certified"
    assert auto.n_slices == 0 and auto.slice_iterations == 0  # certified: the slices never ran
    assert np.array_equal(auto.q, rel.q) and np.array_equal(auto.t, rel.t)
    assert auto.cost == rel.cost and auto.lower_bound == rel.lower_bound
    assert auto.iterations == rel.iterations


@pytest.mark.parametrize("n,noise", ORDINARY)
def test_ordinary_slices_reach_certified_minimum(n, noise):
    inst = _ordinary(n, noise)
    rel = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method="relaxation")
    assert rel.certified
    P, _ = O.cost_matrix(inst["points3d"], inst["bearings"])
    scale = O.cost_scale(P)
    res = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method="slices")
    assert res.status == "upper_bound" and not res.certified
    assert abs(res.cost - rel.cost) <= tol_cost(rel.cost, scale), (res.cost, rel.cost)
    # raw slice value: above the certified minimum (up to rounding), within the docs/slices.md bound
    assert res.slice_bound >= rel.lower_bound - 1e-12 * scale
    vmax = float(O.p4_values(P, O._DETERMINISTIC_Q).max())
    r = math.pi / (2 * 100)
    assert res.slice_bound - rel.cost <= 4 * 1.05 * (vmax - rel.cost) * r * r + 1e-12 * scale
    assert rel.lower_bound <= res.cost + tol_cost(rel.cost, scale)


def _fingerprint(res):
    parts = [
        np.asarray(res.q).tobytes(),
        np.asarray(res.R).tobytes(),
        np.asarray(res.t).tobytes(),
        np.float64(res.cost).tobytes(),
        np.float64(res.upper_bound).tobytes(),
        np.float64(res.slice_bound).tobytes(),
        res.status,
        res.slice_iterations,
        res.n_slices,
        len(res.solutions),
    ]
    for s in res.solutions:
        parts += [np.asarray(s.q).tobytes(), np.float64(s.cost).tobytes()]
    return parts


def _check_threads(solve, n_slices):
    ref = _fingerprint(solve(num_threads=1, n_slices=n_slices))
    for k in (2, 3):
        assert _fingerprint(solve(num_threads=k, n_slices=n_slices)) == ref, f"num_threads={k}"


@pytest.mark.parametrize("n,noise", [(6, 1.0), (10, 0.0), (15, 1.0)])
@pytest.mark.parametrize("n_slices", [100, 37])
def test_ordinary_slices_threads_bit_identical(n, noise, n_slices):
    inst = _ordinary(n, noise)
    _check_threads(
        lambda **kw: sospnp.solve_pnp(
            inst["points3d"], bearings=inst["bearings"], method="slices", **kw
        ),
        n_slices=n_slices,
    )


# --------------------------------------------------------------------------- behind the camera
# Eq. (1) ignores the sign of depth: with few points (quasi-singular, n = 4) its global minimum
# often puts the points behind the camera. The pose wanted is then the lowest minimum in front,
# which Algorithm 1's candidates need not contain; auto must search the other minima (slices)
# and return it, uncertified, with status "behind_camera". Oracle: the many-start search's
# local minima.


def _behind_cases(n_seeds=400):
    cases = []
    for seed in range(n_seeds):
        inst = O.make_instance(np.random.default_rng(seed), "quasi_singular", 4, 2.0)
        r = sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"], method="relaxation")
        if r.status == "behind_camera":
            cases.append((seed, inst, r))
    return cases


def test_auto_returns_best_minimum_in_front_of_camera():
    cases = _behind_cases()
    assert len(cases) >= 10  # about 8% of these instances
    relaxation_missed = 0
    for seed, inst, rel in cases:
        orc = O.global_min_oracle(inst["points3d"], inst["bearings"])
        front = [m for m in orc["minima"] if 2 * m["n_positive_depth"] > 4]
        assert 2 * orc["minima"][0]["n_positive_depth"] <= 4, seed  # global minimum is behind
        assert front, seed
        best_front = min(m["cost"] for m in front)
        res = sospnp.solve_pnp(inst["points3d"], inst["points2d"], inst["K"])  # auto
        if 2 * rel.n_positive_depth <= 4 or rel.cost > best_front * (1 + 1e-9):
            relaxation_missed += 1
        if res.certificate == "in_front":  # issue 14: proven among the poses all in front
            assert res.status == "certified" and res.n_positive_depth == 4, seed
            assert abs(_lowest(res).cost - orc["cost"]) <= 1e-9 * orc["cost"] + 1e-15, seed
            continue
        assert res.status in ("behind_camera", "depth_near_zero") and not res.certified, seed
        assert res.n_slices > 0, seed  # the slices ran
        assert 2 * res.n_positive_depth > 4, seed
        # the pose returned: the best found with every point in front (docs/in_front.md), at or
        # below every local minimum with all points in front; else the best with most in front
        all_front = [m["cost"] for m in front if m["n_positive_depth"] == 4]
        ref = min(all_front) if res.n_positive_depth >= 3 and all_front else best_front
        if res.n_positive_depth == 4 or res.status == "depth_near_zero" or not all_front:
            assert res.cost <= ref * (1 + 1e-9) + 1e-15, (seed, res.cost, ref)
        # the global (behind-camera) minimum is still among the solutions
        assert abs(_lowest(res).cost - orc["cost"]) <= 1e-9 * orc["cost"] + 1e-15, seed
    # the cases that motivated this: Algorithm 1 alone returns a worse or behind-camera pose
    assert relaxation_missed >= 1


@pytest.mark.parametrize("method", ["auto", "slices"])
def test_behind_camera_fixture_finds_lowest_minimum_in_front(method):
    """A found case where the slices alone miss the in-front basin: polish from the 600-cell."""
    d = json.loads((Path(__file__).parent / "data" / "behind_camera_quasi_n4.json").read_text())
    X, U = np.array(d["points3d"]), np.array(d["bearings"])
    orc = O.global_min_oracle(X, U)
    front = [m["cost"] for m in orc["minima"] if 2 * m["n_positive_depth"] > 4]
    assert 2 * orc["minima"][0]["n_positive_depth"] <= 4 and front
    res = sospnp.solve_pnp(X, bearings=U, method=method)
    if res.certificate == "in_front":  # auto, issue 14: proven among the poses all in front
        assert method == "auto" and res.status == "certified" and res.n_positive_depth == 4
        return
    assert res.status in ("behind_camera", "depth_near_zero") and not res.certified
    assert 2 * res.n_positive_depth > 4
    if method == "slices":  # the best minimum with most points in front
        assert abs(res.cost - min(front)) <= 1e-9 * min(front)
    else:  # auto: the best pose found with every point in front (docs/in_front.md)
        all_front = [m["cost"] for m in orc["minima"] if m["n_positive_depth"] == 4]
        assert res.n_positive_depth >= 3
        if all_front:
            assert res.cost <= min(all_front) * (1 + 1e-9)
    # every local minimum the oracle found is reported, the behind-camera global one first
    assert len(res.solutions) >= len(orc["minima"])
    assert abs(_lowest(res).cost - orc["cost"]) <= 1e-9 * orc["cost"]
