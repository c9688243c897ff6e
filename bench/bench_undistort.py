"""Undistortion (pixels -> unit bearings) per camera model and n: sospnp's C++ path in ns per
point (``CameraNative.time_to_bearings``, the best of R runs), ``Camera.pixels_to_bearings``
through Python, and ``cv2.undistortPoints`` / ``cv2.fisheye.undistortPoints`` (default criteria,
and 20 iterations) in the same run, with the ratios.

    python bench/bench_undistort.py [--n 10 100 1000 10000] [--repeats R] [--out FILE.md]

bench/results/undistort.md: ``--n 100 10000 100000 --out bench/results/undistort.md`` (with the
build before the change appended, the same command).

Scene: n uniform random pixels over a 1280 x 960 image; the cameras of
tests/python/test_camera.py (f ~ 900 px, strong barrel distortion: the k1-only camera's corners
lie beyond its fold, NaN by contract) and fisheye models (f = 420 px, the central 880 x 660 px).
Accuracy: max |sospnp - cv2 with 1000 iterations| in normalised coordinates (finite points).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import sospnp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from common import best_of  # noqa: E402

W, H = 1280, 960
FX, FY, CX, CY = 900.0, 910.0, 645.3, 478.9
CAMERAS = {
    "pinhole": ("pinhole", []),
    "opencv k1 only": ("opencv", [-0.28, 0, 0, 0]),
    "opencv k1, k2 (radial)": ("opencv", [-0.12, 0.03, 0, 0]),
    "opencv 5 (k1,k2,p1,p2,k3)": ("opencv", [-0.28, 0.09, 1.2e-3, -8e-4, -0.012]),
    "opencv 8 (rational)": ("opencv", [-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002]),
    "opencv 12 (thin prism)": (
        "opencv",
        [-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002, 1.5e-3, -4e-4, -1.1e-3, 3e-4],
    ),
    "opencv 14 (tilt)": (
        "opencv",
        [
            -0.25,
            0.08,
            6e-4,
            1.1e-3,
            -0.01,
            0.05,
            0.01,
            0.002,
            1.5e-3,
            -4e-4,
            -1.1e-3,
            3e-4,
            0.012,
            -0.008,
        ],
    ),
    "fisheye (k1..k4)": ("fisheye", [0.06, -0.015, 0.004, -0.0008]),
    "thin_prism_fisheye": (
        "thin_prism_fisheye",
        [0.05, -0.012, 6e-4, -4e-4, 0.003, -6e-4, 5e-4, -3e-4],
    ),
}


def fmt(v, f="{:.1f}"):
    return "-" if v is None else f.format(v)


def r(x, y):
    return None if x is None or y is None else x / y


def measure(cv2, cam, px, model, D, repeats):
    """ns per point: C++, Python, cv2 default, cv2 20 it (None without a cv2 peer); reference."""
    n, K, p3 = len(px), cam.K, px.reshape(-1, 1, 2)
    cpp = cam._native.time_to_bearings(px, repeats)
    py = best_of(lambda: cam.pixels_to_bearings(px), repeats) / n * 1e9
    if model == "thin_prism_fisheye":
        return cpp, py, None, None, None
    it20 = (cv2.TERM_CRITERIA_COUNT, 20, 0.0)
    und = cv2.fisheye.undistortPoints if model == "fisheye" else cv2.undistortPoints
    cvd = best_of(lambda: und(p3, K, D), repeats) / n * 1e9
    cv20 = best_of(lambda: und(p3, K, D, criteria=it20), repeats) / n * 1e9
    eps = 1e-15 if model == "fisheye" else 1e-16
    ref = und(p3, K, D, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, eps))
    return cpp, py, cvd, cv20, ref.reshape(-1, 2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[10, 100, 1000, 10000])
    ap.add_argument(
        "--repeats", type=int, default=0, help="best of R runs (default: max(15, 10000 // n))"
    )
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    import cv2

    ns = " ".join(str(n) for n in a.n)
    lines = [
        f"# Undistortion, n = {ns} random pixels over {W} x {H}",
        "",
        f"`python bench/bench_undistort.py --n {ns}` on "
        f"{common.cpu_model()} (load {common.loadavg()}), OpenCV {cv2.__version__}; "
        "best of R runs.",
        "",
        "| model | n | C++ ns/pt | Python ns/pt | cv2 default ns/pt | cv2 20 it ns/pt | "
        "C++ / cv2 default | Python / cv2 default | Python / cv2 20 it | "
        "max err vs cv2 1000 it |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    for name, (model, dist) in CAMERAS.items():
        fish = model in ("fisheye", "thin_prism_fisheye")
        f = 420.0 if fish else None
        cam = sospnp.Camera(model, fx=f or FX, fy=f or FY, cx=CX, cy=CY, dist=dist)
        D = np.asarray(dist if model != "pinhole" else np.zeros(4))
        for n in a.n:
            rng = np.random.default_rng(n)
            if fish:
                px = rng.uniform([CX - 440, CY - 330], [CX + 440, CY + 330], size=(n, 2))
            else:
                px = rng.uniform([0, 0], [W, H], size=(n, 2))
            reps = a.repeats or max(15, 10000 // n)
            cpp, py, cvd, cv20, ref = measure(cv2, cam, px, model, D, reps)
            err = None
            if ref is not None:
                U = cam.pixels_to_bearings(px)
                ok = np.isfinite(U[:, 0])
                err = float(np.max(np.abs(U[ok, :2] / U[ok, 2:] - ref[ok]))) if ok.any() else None
            lines.append(
                f"| {name} | {n} | {cpp:.1f} | {py:.1f} | {fmt(cvd)} | {fmt(cv20)} | "
                f"{fmt(r(cpp, cvd), '{:.2f}')} | {fmt(r(py, cvd), '{:.2f}')} | "
                f"{fmt(r(py, cv20), '{:.2f}')} | {fmt(err, '{:.1e}')} |"
            )
            print(lines[-1], flush=True)
    lines += [
        "",
        "cv2 default criteria: 5 fixed-point iterations (cv2.undistortPoints), "
        "10 (fisheye) - not converged for strong distortion; sospnp converges to "
        "|distort(x) - x_d| <= 1e-15 |(x_d, 1)| (checked per point). The k1-only camera's "
        "error column compares where sospnp has a bearing: beyond its fold (image corners) "
        "cv2 returns points on no branch, sospnp NaN. thin_prism_fisheye has no cv2 peer.",
    ]
    if a.out:
        with open(a.out, "w") as fh:
            fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
