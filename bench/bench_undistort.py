"""Undistortion (pixels -> unit bearings) per camera model: sospnp's C++ path in ns per point
(``CameraNative.time_to_bearings``, the best of R runs), and ``Camera.pixels_to_bearings``
through Python against ``cv2.undistortPoints`` / ``cv2.fisheye.undistortPoints`` (default
criteria, and 20 iterations) in the same run, as ratios.

    python bench/bench_undistort.py [--n 100000] [--out bench/results/undistort.md]

Scene: n uniform random pixels over a 1280 x 960 image; the cameras of
tests/python/test_camera.py (f ~ 900 px, strong barrel distortion) and a fisheye (f = 420 px).
Accuracy is printed too: max |sospnp - cv2 with 1000 iterations| in normalised coordinates.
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
    "opencv k1 only": ("opencv", [-0.28, 0, 0, 0]),
    "opencv 5 (k1,k2,p1,p2,k3)": ("opencv", [-0.28, 0.09, 1.2e-3, -8e-4, -0.012]),
    "opencv 8 (rational)": ("opencv", [-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002]),
    "opencv 12 (thin prism)": ("opencv", [-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002,
                                          1.5e-3, -4e-4, -1.1e-3, 3e-4]),
    "opencv 14 (tilt)": ("opencv", [-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002,
                                    1.5e-3, -4e-4, -1.1e-3, 3e-4, 0.012, -0.008]),
    "fisheye (k1..k4)": ("fisheye", [0.06, -0.015, 0.004, -0.0008]),
}


def measure(cv2, cam, px, model, D, repeats):
    n, K, p3 = len(px), cam.K, px.reshape(-1, 1, 2)
    cpp = cam._native.time_to_bearings(px, repeats)
    py = best_of(lambda: cam.pixels_to_bearings(px), repeats) / n * 1e9
    it20 = (cv2.TERM_CRITERIA_COUNT, 20, 0.0)
    und = cv2.fisheye.undistortPoints if model == "fisheye" else cv2.undistortPoints
    cvd = best_of(lambda: und(p3, K, D), repeats) / n * 1e9
    cv20 = best_of(lambda: und(p3, K, D, criteria=it20), repeats) / n * 1e9
    eps = 1e-15 if model == "fisheye" else 1e-16
    ref = und(p3, K, D, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, eps))
    return cpp, py, cvd, cv20, ref.reshape(-1, 2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100000)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    import cv2

    rng = np.random.default_rng(0)
    lines = [f"# Undistortion, n = {a.n} random pixels over {W} x {H}",
             "", f"`python bench/bench_undistort.py --n {a.n}` on "
             f"{common.cpu_model()} (load {common.loadavg()}), OpenCV {cv2.__version__}; "
             f"best of {a.repeats} runs.", "",
             "| model | C++ ns/pt | Python ns/pt | cv2 default ns/pt | cv2 20 it ns/pt | "
             "Python / cv2 default | Python / cv2 20 it | max err vs cv2 1000 it |",
             "|---|---|---|---|---|---|---|---|"]
    for name, (model, dist) in CAMERAS.items():
        f = 420.0 if model == "fisheye" else None
        cam = sospnp.Camera(model, fx=f or FX, fy=f or FY, cx=CX, cy=CY, dist=dist)
        if model == "fisheye":
            px = rng.uniform([CX - 440, CY - 330], [CX + 440, CY + 330], size=(a.n, 2))
        else:
            px = rng.uniform([0, 0], [W, H], size=(a.n, 2))
        cpp, py, cvd, cv20, ref = measure(cv2, cam, px, model, np.asarray(dist), a.repeats)
        U = cam.pixels_to_bearings(px)
        err = np.nanmax(np.abs(U[:, :2] / U[:, 2:] - ref))
        lines.append(f"| {name} | {cpp:.1f} | {py:.1f} | {cvd:.1f} | {cv20:.1f} | "
                     f"{py / cvd:.2f} | {py / cv20:.2f} | {err:.1e} |")
        print(lines[-1], flush=True)
    lines += ["", "cv2 default criteria: 5 fixed-point iterations (cv2.undistortPoints), "
              "10 (fisheye) - not converged for strong distortion; sospnp converges to 1e-15 "
              "(residual checked)."]
    if a.out:
        with open(a.out, "w") as fh:
            fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
