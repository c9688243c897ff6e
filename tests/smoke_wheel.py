"""Smoke test of an installed sospnp wheel (cibuildwheel's test-command; needs only numpy):
import, a certified solve from pixels, a COLMAP camera and the OpenCV drop-in."""

import platform

import numpy as np
import sospnp
import sospnp.cv
from sospnp import _core

print(
    "machine:",
    platform.machine(),
    "python",
    platform.python_version(),
    "numpy",
    np.__version__,
    "sospnp",
    sospnp.__version__,
    "SIMD copy:",
    _core._simd_name(),
)

rng = np.random.default_rng(0)
X = rng.uniform(-1, 1, (10, 3))
t = np.array([0.1, -0.2, 5.0])
K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
h = (X + t) @ K.T
res = sospnp.solve_pnp(X, h[:, :2] / h[:, 2:], K)
assert res.certified and np.abs(res.R - np.eye(3)).max() < 1e-9, res
print("certified solve from pixels:", res.status, f"gap {res.cost - res.lower_bound:.1e}")
cam = sospnp.Camera.from_colmap("SIMPLE_RADIAL", 640, 480, [800, 320, 240, -0.1])
ok, rvec, tvec = sospnp.cv.solvePnP(X, cam.project(X + t), K, [-0.1, 0, 0, 0])
assert ok and np.abs(tvec.ravel() - t).max() < 1e-8, tvec
print(
    "camera model SIMPLE_RADIAL + cv.solvePnP with distortion:",
    f"|t - t_true| = {np.abs(tvec.ravel() - t).max():.1e}",
)
print("sospnp", sospnp.__version__, "wheel smoke test ok")
