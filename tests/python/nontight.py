"""Generator of PnP instances on which the 10x10 SOS relaxation (Algorithm 1) is NOT tight.

Construction (docs/certificates.md). The cost of a PnP instance, minimised over t, is the
quaternary quartic form p4(q) = r(q)^T P r(q) (P from ``oracles.cost_matrix``); its 35
coefficients are linear in P, and for n >= 8 points the map (points, bearings) -> coefficients
has full rank near generic data. So we pick a positive quartic that is NOT a sum of squares and
fit data to it by non-linear least squares:

    target = f(O q) / ||f|| + beta * |q|^4 + eps * s(q),

* f = Choi-Lam  w^4 + x^2 y^2 + y^2 z^2 + z^2 x^2 - 4 x y z w  (min 0 on S^3, not SOS; its
  10x10 SOS bound is -0.0342 = -0.00764 * ||f||, ||.|| the Euclidean norm of the 35
  coefficients), in a seeded random SO(4) coordinate frame O (left/right quaternion
  multiplications are rotations of world and camera, so this only changes how the data look);
* beta > 0 (|q|^4 shift: the min becomes ~beta, the SOS bound ~beta - 0.00764, so the relative
  gap is ~0.0076 / beta; below beta ~ 0.75 the target is no longer reachable by PnP data);
* s a small random sum-of-squares quartic (norm 1, weight eps), which breaks the symmetry of the
  Choi-Lam zeros so that the instance has a UNIQUE global minimiser (the other local minima lie
  ~1e-4..1e-3 relative above it) and only shrinks the gap a little.

The residual is  coeffs(p4(data)) / ||coeffs(p4(data))|| - target / ||target||, over all
world points and the bearings, parametrised as normalise(k tanh(a), k tanh(b), 1): in front of
the camera (u_z > 0) and inside a square field of view |u_x/u_z|, |u_y/u_z| <= k, with k = 1
(90 x 90 degrees) for the first attempts, then k = 3, then unbounded (any u_z > 0).
``scipy.optimize.least_squares`` (TRF) reaches residuals ~1e-13 from random starts in most
attempts (for n >= 12 with k = 1 at once; n = 8, 10 need a wider field of view). Then the
world points are centred and scaled to unit RMS radius, and the instance is accepted only if

* the heavy many-start oracle ``oracles.global_min_oracle`` agrees with itself for two seeds,
* the cvxpy/Clarabel 10x10 bound satisfies (true_min - gamma) / true_min > MIN_REL_GAP_ACCEPT.

Such data look like gross outliers (residual angles of tens of degrees at the optimum); no
cheirality is imposed: at the optimum only part of the points lie in front of the camera.

``python tests/python/nontight.py`` regenerates ``tests/python/data/nontight.json`` (it also
runs ``sospnp.solve_pnp(..., method="relaxation")`` on each instance and records its gamma,
lower bound, cost and certified flag, keeping only instances where sospnp's own gamma is also
below the true minimum by > 1e-3 relative and ``certified`` is False). Fully deterministic for a
given numpy/scipy/cvxpy; it takes a couple of minutes.
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from math import factorial
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

import oracles as O  # noqa: E402  (needs the sys.path entry above)

DATA_FILE = _HERE / "data" / "nontight.json"

MIN_REL_GAP_ACCEPT = 2e-3  # generator acceptance (fixture tests check > 1e-3)
FIT_RESIDUAL_OK = 1e-10  # an "exact" fit
ORACLE_HEAVY = {"n_samples": 400_000, "n_starts": 200}

MONOMIALS = O.QUARTIC_MONOMIALS  # 35 exponent tuples over (w, x, y, z)
_MON_INDEX = {m: i for i, m in enumerate(MONOMIALS)}
H4 = O.norm4_coefficients()  # |q|^4

# per-seed recipe for the first seeds: (n, beta, eps)
_RECIPES = [
    (8, 1.0, 0.02),
    (10, 0.8, 0.02),
    (12, 1.25, 0.03),
    (14, 0.9, 0.02),
    (16, 1.6, 0.05),
    (20, 1.0, 0.03),
    (24, 2.0, 0.02),
    (30, 1.25, 0.02),
    (9, 0.9, 0.03),
    (18, 1.1, 0.02),
]


# ---------------------------------------------------------------------------
# quartic forms: coefficient vectors (MONOMIALS order) <-> 4-tensors
# ---------------------------------------------------------------------------


def _exponent(idx):
    e = [0, 0, 0, 0]
    for i in idx:
        e[i] += 1
    return tuple(e)


_TENSOR_INDEX = [(_MON_INDEX[_exponent(idx)], idx) for idx in itertools.product(range(4), repeat=4)]


def coeffs_from_tensor(T):
    """Coefficients of q -> sum T[i,j,k,l] q_i q_j q_k q_l (T need not be symmetric)."""
    c = np.zeros(35)
    for m, idx in _TENSOR_INDEX:
        c[m] += T[idx]
    return c


def tensor_from_coeffs(c):
    """The symmetric 4-tensor of a quartic form."""
    T = np.zeros((4, 4, 4, 4))
    for m, idx in _TENSOR_INDEX:
        e = MONOMIALS[m]
        mult = factorial(4) // np.prod([factorial(k) for k in e])
        T[idx] = c[m] / mult
    return T


def rotate_form(c, Q):
    """Coefficients of q -> f(Q q)."""
    T = tensor_from_coeffs(c)
    T = np.einsum("ijkl,ia,jb,kc,ld->abcd", T, Q, Q, Q, Q, optimize=True)
    return coeffs_from_tensor(T)


def choi_lam_coefficients():
    """w^4 + x^2 y^2 + y^2 z^2 + z^2 x^2 - 4 x y z w, exponents over (w, x, y, z)."""
    c = np.zeros(35)
    for e, v in [
        ((4, 0, 0, 0), 1.0),
        ((0, 2, 2, 0), 1.0),
        ((0, 0, 2, 2), 1.0),
        ((0, 2, 0, 2), 1.0),
        ((1, 1, 1, 1), -4.0),
    ]:
        c[_MON_INDEX[e]] = v
    return c


def random_sos_quartic(rng, k=3):
    """sum_{j<k} (q^T G_j q)^2 with random symmetric G_j, normalised to unit coefficient norm."""
    T = np.zeros((4, 4, 4, 4))
    for _ in range(k):
        G = rng.standard_normal((4, 4))
        G = 0.5 * (G + G.T)
        T += np.einsum("ij,kl->ijkl", G, G)
    c = coeffs_from_tensor(T)
    return c / np.linalg.norm(c)


def random_rotation4(rng):
    A = rng.standard_normal((4, 4))
    Q, Rr = np.linalg.qr(A)
    Q = Q * np.sign(np.diag(Rr))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


# ---------------------------------------------------------------------------
# PnP data -> quartic coefficients (vectorised; equals oracles.cost_matrix)
# ---------------------------------------------------------------------------

_KMAP = None


def _kmap():
    """K (35 x 81): coeffs(r^T P r) = K @ P.reshape(81)."""
    global _KMAP
    if _KMAP is None:
        K = np.zeros((35, 81))
        for k in range(9):
            for j in range(9):
                E = np.zeros((9, 9))
                E[k, j] = 1.0
                K[:, 9 * k + j] = O.quartic_coefficients(E)
        _KMAP = K
    return _KMAP


def cost_matrix_fast(X, U):
    """P of ``oracles.cost_matrix`` (unit weights), vectorised for the fit."""
    U = U / np.linalg.norm(U, axis=1, keepdims=True)
    Xc = X - X.mean(axis=0)
    Q = np.eye(3)[None] - U[:, :, None] * U[:, None, :]
    C = np.zeros((len(X), 3, 9))
    for a in range(3):
        C[:, a, 3 * a : 3 * a + 3] = Xc
    A = np.linalg.solve(Q.sum(axis=0), np.einsum("iab,ibk->ak", Q, C))
    D = C - A[None]
    P = np.einsum("iak,iab,ibl->kl", D, Q, D)
    return 0.5 * (P + P.T)


def data_coefficients(X, U):
    return _kmap() @ cost_matrix_fast(X, U).reshape(81)


def _bearings_from_params(ab, fov_tan):
    """Front-hemisphere unit bearings normalise(a', b', 1); with a finite ``fov_tan`` the
    image-plane coordinates are a' = fov_tan * tanh(a) (|a'|, |b'| <= fov_tan)."""
    if np.isfinite(fov_tan):
        ab = fov_tan * np.tanh(ab)
    U = np.column_stack([ab, np.ones(len(ab))])
    return U / np.linalg.norm(U, axis=1, keepdims=True)


def fit_data_to_quartic(target, n, rng, fov_tan=1.0, max_nfev=1500):
    """Least-squares fit of (points, bearings) so that p4(data) is proportional to target.

    Bearings are kept in front of the camera (u_z > 0) and, for finite ``fov_tan``, inside the
    square field of view |u_x / u_z|, |u_y / u_z| <= fov_tan. Returns (points3d, unit
    bearings, residual norm of the normalised coefficients).
    """
    t = target / np.linalg.norm(target)
    x0 = np.concatenate([rng.uniform(-2.0, 2.0, 3 * n), 0.3 * rng.standard_normal(2 * n)])

    def res(x):
        X = x[: 3 * n].reshape(n, 3)
        U = _bearings_from_params(x[3 * n :].reshape(n, 2), fov_tan)
        c = data_coefficients(X, U)
        return c / np.linalg.norm(c) - t

    sol = least_squares(res, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=max_nfev)
    X = sol.x[: 3 * n].reshape(n, 3)
    U = _bearings_from_params(sol.x[3 * n :].reshape(n, 2), fov_tan)
    # gauge: centre the world points and scale them to unit RMS radius (the normalised
    # coefficients are invariant under both)
    X = X - X.mean(axis=0)
    X = X / np.sqrt(np.mean(np.sum(X * X, axis=1)))
    c = data_coefficients(X, U)
    return X, U, float(np.linalg.norm(c / np.linalg.norm(c) - t))


# field-of-view schedule over the fit attempts: tan of the half-angle per image axis
# (1.0: a 90 x 90 degree camera; 3.0: 143 x 143 degrees; inf: any front-hemisphere bearing)
def _fov_schedule(attempt):
    return 1.0 if attempt < 4 else (3.0 if attempt < 10 else np.inf)


# ---------------------------------------------------------------------------
# the instances
# ---------------------------------------------------------------------------


def _recipe(seed, rng):
    if 0 <= seed < len(_RECIPES):
        return _RECIPES[seed]
    n = int(rng.integers(8, 31))
    beta = float(rng.uniform(0.8, 2.0))
    eps = float(rng.uniform(0.0, 0.04))
    return n, beta, eps


def make_nontight_instance(seed, max_attempts=25, verbose=False):
    """A seeded, deterministic PnP instance on which Algorithm 1 is not tight.

    Returns a dict with points3d (n, 3), bearings (n, 3, unit), true_min (heavy
    ``global_min_oracle``), gamma (cvxpy/Clarabel 10x10 SOS bound), rel_gap
    = (true_min - gamma) / true_min, and details of the construction.
    """
    rng = np.random.default_rng(O.stable_seed("nontight", int(seed)))
    n, beta, eps = _recipe(int(seed), rng)
    Q4 = random_rotation4(rng)
    f = choi_lam_coefficients()
    target = rotate_form(f, Q4) / np.linalg.norm(f) + beta * H4
    if eps > 0:
        target = target + eps * random_sos_quartic(rng)
    for attempt in range(max_attempts):
        fov_tan = _fov_schedule(attempt)
        X, U, resid = fit_data_to_quartic(target, n, rng, fov_tan=fov_tan)
        if verbose:
            print(
                f"  seed {seed} attempt {attempt}: n={n} fov_tan={fov_tan} "
                f"fit residual {resid:.2e}",
                flush=True,
            )
        if resid > FIT_RESIDUAL_OK:
            continue
        o = O.global_min_oracle(X, U, seed=0, **ORACLE_HEAVY)
        o2 = O.global_min_oracle(X, U, seed=1, **ORACLE_HEAVY)
        true_min = float(o["cost"])
        if abs(o2["cost"] - true_min) > 1e-9 * true_min:
            continue  # oracle not self-consistent: do not trust this instance
        gamma = float(O.sdp_bound_cvxpy(X, U))
        rel_gap = (true_min - gamma) / true_min
        if verbose:
            print(f"  seed {seed} attempt {attempt}: rel gap {rel_gap:.3e}", flush=True)
        if rel_gap <= MIN_REL_GAP_ACCEPT:
            continue
        costs = [m["cost"] for m in o["minima"]]
        return {
            "seed": int(seed),
            "n": n,
            "points3d": X,
            "bearings": U,
            "true_min": true_min,
            "true_q": np.asarray(o["q"], dtype=float),
            "true_t": np.asarray(o["t"], dtype=float),
            "gamma": gamma,
            "rel_gap": rel_gap,
            "cost_scale": float(o["scale"]),
            "n_local_minima": len(costs),
            "second_min_rel": (costs[1] - costs[0]) / costs[0] if len(costs) > 1 else None,
            "construction": {
                "form": "choi-lam, rotated by a random SO(4) matrix",
                "beta": beta,
                "eps_sos": eps,
                "fit_attempt": attempt,
                "fit_residual": resid,
                "fov_tan": float(fov_tan) if np.isfinite(fov_tan) else None,
                "max_off_axis_deg": float(np.degrees(np.arccos(U[:, 2].min()))),
            },
        }
    raise RuntimeError(f"seed {seed}: no acceptable non-tight fit in {max_attempts} attempts")


def _jsonable(d):
    out = {}
    for k, v in d.items():
        if isinstance(v, np.ndarray):
            out[k] = v.tolist()
        elif isinstance(v, dict):
            out[k] = _jsonable(v)
        else:
            out[k] = v
    return out


def main(n_instances=8, max_seed=40):
    import sospnp

    instances = []
    t0 = time.time()
    for seed in range(max_seed):
        if len(instances) >= n_instances:
            break
        try:
            inst = make_nontight_instance(seed, verbose=True)
        except RuntimeError as exc:
            print(f"seed {seed}: skipped ({exc})", flush=True)
            continue
        res = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"], method="relaxation")
        tm = inst["true_min"]
        tiny = 1e-9 * tm + 1e-12 * inst["cost_scale"]
        rel_sos = (tm - float(res.gamma)) / tm
        ok = (
            rel_sos > MIN_REL_GAP_ACCEPT
            and not bool(res.certified)
            and float(res.lower_bound) <= tm + tiny
            and float(res.cost) >= tm - tiny
        )
        print(
            f"seed {seed}: n={inst['n']} true_min={tm:.10g} gamma_cvxpy={inst['gamma']:.10g} "
            f"rel={inst['rel_gap']:.3e} | sospnp gamma={res.gamma:.10g} rel={rel_sos:.3e} "
            f"lb={res.lower_bound:.10g} cost={res.cost:.10g} certified={res.certified} "
            f"status={res.status} -> {'kept' if ok else 'DROPPED'} ({time.time() - t0:.0f}s)",
            flush=True,
        )
        if not ok:
            continue
        inst = dict(inst)
        inst["gamma_cvxpy"] = inst.pop("gamma")
        inst["rel_gap_cvxpy"] = inst.pop("rel_gap")
        inst["gamma_sospnp"] = float(res.gamma)
        inst["rel_gap_sospnp"] = rel_sos
        inst["lower_bound_sospnp"] = float(res.lower_bound)
        inst["cost_sospnp"] = float(res.cost)
        inst["certified_sospnp"] = bool(res.certified)
        inst["status_sospnp"] = str(res.status)
        instances.append(_jsonable(inst))
    doc = {
        "description": (
            "PnP instances (unit bearings, unit weights) on which the 10x10 SOS relaxation "
            "(Algorithm 1) is not tight: gamma < true_min by > 1e-3 relative. true_min: "
            "oracles.global_min_oracle with n_samples=400000, n_starts=200, seeds 0 and 1 "
            "agreeing to 1e-9; gamma_cvxpy: oracles.sdp_bound_cvxpy (Clarabel); *_sospnp: "
            "sospnp.solve_pnp(method='relaxation') at generation time. true_q is (w,x,y,z) "
            "Hamilton, x_cam = R X + t."
        ),
        "generator": "tests/python/nontight.py",
        "instances": instances,
    }
    DATA_FILE.parent.mkdir(parents=True, exist_ok=True)
    DATA_FILE.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {len(instances)} instances to {DATA_FILE} in {time.time() - t0:.0f}s")


if __name__ == "__main__":
    main()
