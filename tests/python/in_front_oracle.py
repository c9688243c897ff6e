"""An independent oracle of exactly the in-front claim (docs/in_front.md), and the hard scenes.

The claim of ``certificate == "in_front"``: no pose (R, t) with every depth
u_i^T (R X_i + t - c_i) >= 0 has a lower Eq. (1) than the certified pose, up to the tolerance.
The oracle searches exactly that set: SLSQP (scipy) over the 7 variables (q, t), q normalised
inside, with every depth >= 0 as constraints, from the given poses and from random rotations with
their least-squares translation pushed in front. Any pose it returns is made exactly feasible
(central cameras: pushed back along a direction that every bearing sees in front) or checked
to within a tiny tolerance (rigs), and its Eq. (1) is evaluated directly.

Shared by tests/python/test_in_front_proof.py and bench/sweep_in_front.py.
"""

from __future__ import annotations

import numpy as np
import oracles as O
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation


def unit_rows(U):
    U = np.asarray(U, dtype=float)
    return U / np.linalg.norm(U, axis=1, keepdims=True)


def depths(R, t, X, U, C=None):
    """u_i^T (R X_i + t - c_i), unit bearings (rig frame for rigs)."""
    x = X @ R.T + t
    if C is not None:
        x = x - C
    return np.einsum("ij,ij->i", unit_rows(U), x)


def eq1(R, t, X, U, C=None):
    """Eq. (1) (with origins for rigs), unit weights."""
    Un = unit_rows(U)
    x = X @ R.T + t
    if C is not None:
        x = x - C
    r = x - Un * np.einsum("ij,ij->i", Un, x)[:, None]
    return float(np.sum(r * r))


def ls_translation(R, X, U, C=None):
    """The least-squares translation T(R) of Eq. (1) (with origins)."""
    Un = unit_rows(U)
    Q = np.eye(3)[None] - Un[:, :, None] * Un[:, None, :]
    y = X @ R.T
    if C is not None:
        y = y - C
    return -np.linalg.solve(Q.sum(0), np.einsum("nij,nj->i", Q, y))


def rms_distance(R, t, X, C=None):
    x = X @ R.T + t
    if C is not None:
        x = x - C
    return float(np.sqrt(np.mean(np.sum(x * x, axis=1))))


def front_direction(U):
    """A direction n with u_i . n > 0 for every bearing (None if the mean does not do)."""
    Un = unit_rows(U)
    n = Un.mean(0)
    if np.linalg.norm(n) == 0:
        return None
    n /= np.linalg.norm(n)
    return n if np.all(Un @ n > 1e-6) else None


def make_feasible(R, t, X, U, C=None):
    """(t', exact): t pushed so that every depth is >= 0 when a front direction exists (the
    depths rise along it), else t unchanged; exact says the result has every depth >= 0."""
    d = depths(R, t, X, U, C)
    if np.all(d >= 0):
        return t, True
    n = front_direction(U)
    if n is None:
        return t, False
    Un = unit_rows(U)
    lam = np.max(-d / (Un @ n))
    for f in (1 + 1e-12, 1 + 1e-9, 1 + 1e-6):
        t2 = t + lam * f * n
        if np.all(depths(R, t2, X, U, C) >= 0):
            return t2, True
    return t, False


def constrained_min(X, U, C=None, poses=(), n_random=20, seed=0, maxiter=300):
    """Many-start SLSQP of Eq. (1) over (q, t) with every depth >= 0. poses: (R, t) starts.
    Returns (best cost, R, t, min depth / RMS distance at it) over the feasible results, cost
    inf when none is feasible. A result counts as feasible when every depth is >= 0 after
    make_feasible, or (no front direction: rigs) >= -1e-10 times the RMS distance."""
    X = np.asarray(X, dtype=float)
    U = unit_rows(U)
    rng = np.random.default_rng(seed)
    starts = [(np.asarray(R, float), np.asarray(t, float)) for R, t in poses]
    n = front_direction(U)
    for R in Rotation.random(n_random, random_state=rng).as_matrix() if n_random else []:
        t = ls_translation(R, X, U, C)
        if n is not None:  # pushed in front (a little beyond the boundary)
            d = depths(R, t, X, U, C)
            if np.any(d <= 0):
                t = t + (np.max(-d / (U @ n)) * 1.01 + 1e-3) * n
        starts.append((R, t))

    def unpack(x):
        return O.quat_to_rotmat(x[:4]), x[4:]

    def fun(x):
        R, t = unpack(x)
        return eq1(R, t, X, U, C)

    def cons(x):
        R, t = unpack(x)
        x_cam = X @ R.T + t - (0 if C is None else C)
        return np.einsum("ij,ij->i", U, x_cam) / max(np.sqrt(np.mean(np.sum(x_cam**2, 1))), 1e-300)

    best = (np.inf, None, None, np.nan)
    for R0, t0 in starts:
        x0 = np.concatenate([O.rotmat_to_quat(R0), t0])
        try:
            r = minimize(
                fun,
                x0,
                method="SLSQP",
                constraints=[{"type": "ineq", "fun": cons}],
                options=dict(maxiter=maxiter, ftol=1e-14),
            )
            xs = r.x
        except (ValueError, np.linalg.LinAlgError):
            continue
        for x in (xs, x0):  # the start itself too (it may already be feasible and lower)
            if not np.all(np.isfinite(x)):
                continue
            R, t = unpack(x)
            t, exact = make_feasible(R, t, X, U, C)
            rms = rms_distance(R, t, X, C)
            dm = float(np.min(depths(R, t, X, U, C))) / rms
            if not (exact or dm >= -1e-10):
                continue
            v = eq1(R, t, X, U, C)
            if v < best[0]:
                best = (v, R, t, dm)
    return best


# --------------------------------------------------------------------------- hard scenes


def hard_scene(seed, reflect=0.05):
    """A hard pixel scene (quasi-singular, planar or near-planar, n = 4-10, 1-10 px) with each
    point reflected through the camera centre with probability ``reflect`` (its pixel is
    unchanged, the point is behind the camera at the true pose). Returns (X, points2d, K, info)."""
    rng = np.random.default_rng([20241224, seed])
    kind = ("quasi_singular", "planar", "near_planar")[seed % 3]
    n = int(rng.integers(4, 11))
    noise = float(rng.uniform(1.0, 10.0))
    inst = O.make_instance(rng, "planar" if kind == "near_planar" else kind, n, 0.0)
    Xc = inst["points_cam"].copy()
    if kind == "near_planar":
        Xc[:, 2] += rng.normal(0, 0.05, n)
    flip = rng.random(n) < reflect
    pix = np.column_stack([800 * Xc[:, 0] / Xc[:, 2] + 320, 800 * Xc[:, 1] / Xc[:, 2] + 240])
    pix = pix + noise * rng.standard_normal((n, 2))
    Xc[flip] *= -1
    X = (Xc - inst["t_gt"]) @ inst["R_gt"]
    return X, pix, inst["K"], dict(kind=kind, n=n, noise=noise, n_reflected=int(flip.sum()))


def random_rig(seed, reflect=0.25):
    """A random non-central rig scene: 2-4 cameras on a 0.5 m ring looking outwards-ish, points
    4-12 m away, 3-10 rays, 1-5 mrad noise, each point reflected behind its camera with
    probability ``reflect``. Returns (X, U, C) in the rig frame (x_rig = R X + t)."""
    rng = np.random.default_rng([777, seed])
    k = int(rng.integers(2, 5))
    n = int(rng.integers(max(3, k), 11))
    centres = np.column_stack(
        [
            0.5 * np.cos(np.arange(k) * 2 * np.pi / k),
            0.5 * np.sin(np.arange(k) * 2 * np.pi / k),
            np.zeros(k),
        ]
    )
    yaw = rng.uniform(-0.6, 0.6, k)
    cam = rng.integers(0, k, n)
    cam[:k] = np.arange(k) if n >= k else cam[:k]
    P = np.empty((n, 3))
    U = np.empty((n, 3))
    C = centres[cam]
    for i in range(n):
        Rc = Rotation.from_euler("y", yaw[cam[i]]).as_matrix()
        d = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3), 1.0])
        d /= np.linalg.norm(d)
        P[i] = C[i] + Rc @ d * rng.uniform(4, 12)
        u = Rc @ d + rng.normal(0, rng.uniform(1e-3, 5e-3), 3)
        U[i] = u / np.linalg.norm(u)
    flip = rng.random(n) < reflect
    P[flip] = C[flip] - (P[flip] - C[flip])
    R = Rotation.random(random_state=rng).as_matrix()
    t = rng.uniform(-2, 2, 3)
    X = (P - t) @ R  # x_rig = R X + t
    return X, U, C
