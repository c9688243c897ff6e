"""The benchmarks' shared module: scene generation, timing and peers.

Every script in bench/ imports this file (``import common``); common imports nothing from bench/.
The only other bench module a script imports is ``sdpa_formulation`` (the SDPA peer: Algorithm 1
and the NPnP baseline for SDPA), which itself imports only this file, so there are no import
cycles. Scenes are seeded by the caller's ``numpy.random.Generator``. Where two scripts used to
draw the same scene with different rounding (the rotation's formula, one or two normalisations of
the quaternion, bearings through K^-1 by LU), the variants are kept as options so that every
script's committed results reproduce bit for bit.

Conventions as in sospnp: world-to-camera ``x_cam = R X + t``, OpenCV camera frame, quaternions
(w, x, y, z).
"""

from __future__ import annotations

import gc
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"

# The synthetic camera of every benchmark: f = 800 px, principal point (320, 240).
F = 800.0
CX, CY = 320.0, 240.0
K_MAT = np.array([[F, 0.0, CX], [0.0, F, CY], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------------------------
# Rotations
# --------------------------------------------------------------------------------------------


def _unit_form(w, x, y, z) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_rotation(q) -> np.ndarray:
    """Hamilton rotation of q = (w, x, y, z) (normalised here)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return _unit_form(w, x, y, z)


def rotation_hamilton(q) -> np.ndarray:
    """Hamilton rotation matrix of q = (w, x, y, z) as the homogeneous quadratic form (not
    normalised: |q|^2 times the rotation; the rotation itself for unit q)."""
    w, x, y, z = q
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def rotation_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Hamilton convention), w >= 0."""
    R = np.asarray(R, dtype=float)
    # largest-component method via the symmetric 4x4 (Bar-Itzhack), robust enough here
    K = (
        np.array(
            [
                [
                    R[0, 0] + R[1, 1] + R[2, 2],
                    R[2, 1] - R[1, 2],
                    R[0, 2] - R[2, 0],
                    R[1, 0] - R[0, 1],
                ],
                [
                    R[2, 1] - R[1, 2],
                    R[0, 0] - R[1, 1] - R[2, 2],
                    R[0, 1] + R[1, 0],
                    R[0, 2] + R[2, 0],
                ],
                [
                    R[0, 2] - R[2, 0],
                    R[0, 1] + R[1, 0],
                    R[1, 1] - R[0, 0] - R[2, 2],
                    R[1, 2] + R[2, 1],
                ],
                [
                    R[1, 0] - R[0, 1],
                    R[0, 2] + R[2, 0],
                    R[1, 2] + R[2, 1],
                    R[2, 2] - R[0, 0] - R[1, 1],
                ],
            ]
        )
        / 3.0
    )
    evals, evecs = np.linalg.eigh(K)
    q = evecs[:, -1]
    return q if q[0] >= 0 else -q


def random_rotation(
    rng: np.random.Generator, form: str = "unit", normalisations: int = 2
) -> np.ndarray:
    """Uniform on SO(3), from a uniform unit quaternion (one Gaussian 4-vector drawn).

    The scripts' historical draws, equal up to rounding, are kept bit for bit: ``form`` "unit"
    (diagonal 1 - 2 (y^2 + z^2), this module's scenes and bench_accuracy) or "hamilton"
    (rotation_hamilton: bench_core, bench_paper, bench_slices); the quaternion normalised once
    (bench_accuracy, bench_slices) or twice (this module's scenes, bench_core, bench_paper)."""
    q = rng.standard_normal(4)
    q = q / np.linalg.norm(q)
    if normalisations == 2:
        q = np.asarray(q, float) / np.linalg.norm(q)
    elif normalisations != 1:
        raise ValueError("normalisations: 1 or 2")
    if form == "unit":
        return _unit_form(*q)
    if form == "hamilton":
        return rotation_hamilton(q)
    raise ValueError(f"form: 'unit' or 'hamilton', got {form!r}")


def rotation_angle_deg(R1, R2) -> float:
    c = (np.trace(np.asarray(R1).T @ np.asarray(R2)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


# --------------------------------------------------------------------------------------------
# Scenes
# --------------------------------------------------------------------------------------------


@dataclass
class Instance:
    points3d: np.ndarray  # n x 3 world points
    points2d: np.ndarray  # n x 2 noisy pixels (K_MAT)
    bearings: np.ndarray  # n x 3 unit bearings of the noisy pixels
    R: np.ndarray  # ground truth, x_cam = R X + t
    t: np.ndarray
    floor: float = 0.0  # cost floor for relative excesses (accuracy benchmark)


def bearings_from_pixels(uv: np.ndarray, K: np.ndarray = K_MAT) -> np.ndarray:
    """Unit bearings of pixels through a pinhole K (without skew)."""
    b = np.column_stack(
        [(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(uv))]
    )
    return b / np.linalg.norm(b, axis=1, keepdims=True)


def bearings_k_inverse(uv: np.ndarray, K: np.ndarray = K_MAT) -> np.ndarray:
    """Unit bearings K^-1 [u, v, 1]^T by an LU solve (any K, skew included), one per row."""
    uv1 = np.column_stack([np.asarray(uv, float), np.ones(len(uv))])
    b = np.linalg.solve(np.asarray(K, float), uv1.T).T
    return b / np.linalg.norm(b, axis=1, keepdims=True)


def _observe(Xw, R, t, rng, noise_px) -> Instance:
    Xc = Xw @ R.T + t
    uv = F * Xc[:, :2] / Xc[:, 2:3] + np.array([CX, CY])
    uv = uv + noise_px * rng.standard_normal(uv.shape)
    return Instance(
        points3d=np.ascontiguousarray(Xw),
        points2d=np.ascontiguousarray(uv),
        bearings=bearings_from_pixels(uv),
        R=R,
        t=t,
        floor=1e-12 * float(np.sum(Xc * Xc)),
    )


def core_instance(
    n: int,
    rng: np.random.Generator,
    noise_px: float = 1.0,
    rotation=random_rotation,
    bearings=bearings_from_pixels,
) -> Instance:
    """bench_core's scene: camera-frame points uniform in [-2,2]x[-2,2]x[4,8], a random R,
    t ~ N(0, I), 1 px noise. ``rotation(rng)`` draws R, ``bearings(uv)`` maps the noisy pixels
    (the defaults: this module's; bench_core, bench_paper and bench_slices pass their variants)."""
    lo, hi = np.array([-2.0, -2.0, 4.0]), np.array([2.0, 2.0, 8.0])
    Xc = lo + (hi - lo) * rng.random((n, 3))
    R = rotation(rng)
    t = rng.standard_normal(3)
    Xw = (Xc - t) @ R  # rows: R^T (Xc_i - t)
    uv = F * Xc[:, :2] / Xc[:, 2:3] + np.array([CX, CY])
    uv = uv + noise_px * rng.standard_normal(uv.shape)
    return Instance(
        points3d=np.ascontiguousarray(Xw),
        points2d=np.ascontiguousarray(uv),
        bearings=np.ascontiguousarray(bearings(uv)),
        R=R,
        t=t,
    )


def bench_core_instance(n: int, rng: np.random.Generator, noise_px: float = 1.0) -> Instance:
    """core_instance as bench_core, bench_paper and sdpa_formulation's self-test draw it (R by
    the Hamilton form, bearings through K^-1 by LU)."""
    return core_instance(
        n,
        rng,
        noise_px,
        rotation=lambda g: random_rotation(g, "hamilton", normalisations=2),
        bearings=bearings_k_inverse,
    )


def slices_instance(seed: int, index: int, n: int = 10, noise_px: float = 1.0):
    """core_instance as bench_slices draws it: instance ``index`` of stream ``seed`` (its own
    generator), R by the Hamilton form of a once-normalised quaternion; (points3d, bearings)."""
    inst = core_instance(
        n,
        np.random.default_rng([seed, index]),
        noise_px,
        rotation=lambda g: random_rotation(g, "hamilton", normalisations=1),
    )
    return inst.points3d, inst.bearings


def box_pose(n: int, rng: np.random.Generator, lo, hi, rotation=random_rotation):
    """Camera-frame points in a box; random R; t = their centroid."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    Xc = lo + (hi - lo) * rng.random((n, 3))
    R = rotation(rng)
    t = Xc.mean(axis=0)
    return (Xc - t) @ R, R, t


def planar_pose(n: int, rng: np.random.Generator, max_tilt_deg: float = 60.0):
    """World points on z = 0; a camera at distance 4..8 looking at the plane."""
    Xw = np.column_stack([rng.uniform(-2.0, 2.0, (n, 2)), np.zeros(n)])
    d = rng.uniform(4.0, 8.0)
    cos_tilt = rng.uniform(math.cos(math.radians(max_tilt_deg)), 1.0)  # uniform on the cap
    phi = rng.uniform(0.0, 2 * math.pi)
    sin_tilt = math.sqrt(1.0 - cos_tilt**2)
    direction = np.array([sin_tilt * math.cos(phi), sin_tilt * math.sin(phi), cos_tilt])
    target = np.array([*rng.uniform(-0.5, 0.5, 2), 0.0])
    centre = target + d * direction
    z_axis = -direction  # optical axis, world coordinates
    helper = np.array([1.0, 0.0, 0.0]) if abs(z_axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x0 = np.cross(helper, z_axis)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z_axis, x0)
    roll = rng.uniform(0.0, 2 * math.pi)
    x_axis = math.cos(roll) * x0 + math.sin(roll) * y0
    y_axis = np.cross(z_axis, x_axis)
    R = np.vstack([x_axis, y_axis, z_axis])  # rows: camera axes in world coordinates
    return Xw, R, -R @ centre


SCENES = ("ordinary", "quasi_singular", "planar")


def accuracy_instance(
    scene: str, n: int, noise: float, rng: np.random.Generator, rotation=random_rotation
) -> Instance:
    """bench_accuracy's scenes: ordinary (box [-2,2]^2 x [4,8]), quasi_singular (box
    [1,2]^2 x [4,8]) and planar (a plane at 4..8, tilted up to 60 degrees). ``rotation``: as in
    box_pose (bench_accuracy passes its once-normalised draw)."""
    if scene == "ordinary":
        Xw, R, t = box_pose(n, rng, (-2, -2, 4), (2, 2, 8), rotation)
    elif scene == "quasi_singular":
        Xw, R, t = box_pose(n, rng, (1, 1, 4), (2, 2, 8), rotation)
    elif scene == "planar":
        Xw, R, t = planar_pose(n, rng)
    else:
        raise ValueError(f"unknown scene {scene!r}")
    if np.any((Xw @ R.T + t)[:, 2] <= 0):
        raise AssertionError("a point behind the camera")
    return _observe(Xw, R, t, rng, noise)


def camera_frame_batch(rng: np.random.Generator, m: int, n: int):
    """bench_batch's problems: m problems of n camera-frame points (identity pose) uniform in
    [-2,2]^2 x [4,8], pixels through K_MAT with 1 px noise; (points3d, points2d, offsets)."""
    Xc = np.c_[rng.uniform(-2, 2, (m * n, 2)), rng.uniform(4, 8, m * n)]
    px = Xc[:, :2] / Xc[:, 2:] * 800 + [320, 240] + rng.standard_normal((m * n, 2))
    return (
        np.ascontiguousarray(Xc),
        np.ascontiguousarray(px),
        np.arange(0, m * n + 1, n, dtype=np.int64),
    )


def camera_frame_bearings(rng: np.random.Generator, n: int):
    """bench_formulations' problem: n camera-frame points (identity pose) uniform in
    [-2,2]^2 x [4,8], bearings with 1 px noise at f = 800; (points3d, bearings)."""
    Xc = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(4, 8, n)]
    px = Xc[:, :2] / Xc[:, 2:] + rng.standard_normal((n, 2)) / 800
    U = np.c_[px, np.ones(n)]
    return np.ascontiguousarray(Xc), np.ascontiguousarray(U / np.linalg.norm(U, axis=1)[:, None])


# bench_robust's camera: 1280 x 960 px, f = 800.
ROBUST_W, ROBUST_H, ROBUST_F = 1280, 960, 800.0


def outlier_scene(rng: np.random.Generator, n: int, ratio: float, noise: float = 0.5):
    """bench_robust's scene: a random pose 8 ahead, points in the view frustum at depth 4..12,
    0.5 px noise, a share ``ratio`` of the pixels replaced by uniform outliers in the image;
    (points3d, pixels, K, R, t)."""
    W, H, F_ = ROBUST_W, ROBUST_H, ROBUST_F
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    t = rng.normal(size=3) * 0.5 + [0, 0, 8]
    Pc = np.column_stack([rng.uniform(-0.7, 0.7, (n, 2)), np.ones(n)]) * rng.uniform(4, 12, (n, 1))
    X = (Pc - t) @ R
    K = np.array([[F_, 0, W / 2], [0, F_, H / 2], [0, 0, 1]])
    h = Pc @ K.T
    x = h[:, :2] / h[:, 2:] + rng.normal(scale=noise, size=(n, 2))
    m = int(round(ratio * n))
    out = rng.choice(n, m, replace=False)
    x[out] = rng.uniform([0, 0], [W, H], (m, 2))
    return X, x, K, R, t


def sqpnp_robust_data():
    """SQPnP's robust example as shipped in the package: (points3d, pixels, K)."""
    from importlib import resources

    data = resources.files("sospnp") / "data"
    with (
        resources.as_file(data / "sqpnp_32D.txt") as f,
        resources.as_file(data / "sqpnp_K.txt") as k,
    ):
        a = np.loadtxt(f)
        K = np.loadtxt(k).reshape(3, 3)
    return np.ascontiguousarray(a[:, :3]), np.ascontiguousarray(a[:, 3:5]), K


# --------------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------------


def time_calls(fn, repeats: int) -> list[int]:
    """Per-call wall times in ns (gc disabled during the loop)."""
    out = []
    pc = time.perf_counter_ns
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            t0 = pc()
            fn()
            out.append(pc() - t0)
    finally:
        if gc_was:
            gc.enable()
    return out


def best_of(fn, repeats: int) -> float:
    """The fastest of `repeats` calls, in seconds."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def pick_repeats(fn, budget_s: float, rmin: int, rmax: int, warmup: int) -> int:
    """Warm up, estimate the cost of one call, and size the repeat count to the budget."""
    for _ in range(warmup):
        fn()
    est = np.median(time_calls(fn, 3)) * 1e-9
    return int(np.clip(budget_s / max(est, 1e-7), rmin, rmax))


def loadavg() -> str:
    """The 1, 5 and 15 minute load averages, "a / b / c" ("?" where unknown)."""
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except (OSError, AttributeError):
        return "?"


def cpu_model() -> str:
    """The CPU model from /proc/cpuinfo (else platform's guess)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("model name", "Model")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def fmt_us(x: float) -> str:
    if x >= 1000:
        return f"{x:,.0f}"
    if x >= 100:
        return f"{x:.0f}"
    if x >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


@dataclass
class Stat:
    median_us: float
    mean_us: float
    count: int

    @staticmethod
    def from_ns(samples) -> "Stat":
        a = np.asarray(samples, float) * 1e-3
        return Stat(float(np.median(a)), float(np.mean(a)), len(a))

    def cell(self) -> str:
        return f"{fmt_us(self.median_us)} ({fmt_us(self.mean_us)})"


# --------------------------------------------------------------------------------------------
# Peers (benchmark oracles only; never runtime dependencies of sospnp)
# --------------------------------------------------------------------------------------------


def load_cv2():
    try:
        import cv2
    except ImportError:
        return None
    return cv2


def load_poselib():
    try:
        import poselib
    except ImportError:
        return None
    return poselib


def cv2_rotation(cv2, rvec) -> np.ndarray:
    R, _ = cv2.Rodrigues(np.asarray(rvec, float).reshape(3, 1))
    return R


def opencv_solve(cv2, points3d, points2d, K, flag, dist=None):
    """cv2.solvePnP with one flag; (R, t) or None on failure."""
    ok, rvec, tvec = cv2.solvePnP(points3d, points2d, K, dist, flags=flag)
    if not ok:
        return None
    return cv2_rotation(cv2, rvec), np.asarray(tvec, float).ravel()
