"""A picture of a solved pose: the 3D points, the estimated camera and, where known, the true
one (needs matplotlib: ``pip install "sospnp[plot]"``).

``plot_pose`` writes a PNG with the Agg backend (no display needed). With pixels and a camera
matrix it adds a second panel: the image, observed points against the reprojections of the
estimated (and true) pose.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

# frustum corners in the camera frame, for a unit size: image half-width 1, half-height 0.75
_CORNERS = np.array([[-1, -0.75, 1.5], [1, -0.75, 1.5], [1, 0.75, 1.5], [-1, 0.75, 1.5]])


def _camera_wireframe(R, t, size):
    """Camera centre and frustum corners in world coordinates for x_cam = R X + t."""
    centre = -R.T @ t
    corners = (R.T @ (size * _CORNERS.T - t[:, None])).T
    return centre, corners


def _draw_camera(ax, R, t, size, color, label, style="-", lw=2.0):
    R = np.asarray(R, float)
    c, k = _camera_wireframe(R, np.asarray(t, float), size)
    for p in k:
        ax.plot(*np.c_[c, p], color=color, lw=lw, ls=style)
    ring = np.vstack([k, k[:1]])
    ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color=color, lw=lw, ls=style, label=label)
    # the image's top edge (camera -y) drawn thicker, so that roll is visible
    ax.plot(*np.c_[k[0], k[1]], color=color, lw=2.5 * lw, ls=style)
    z = R.T @ np.array([0, 0, 1.0])  # optical axis in the world
    ax.quiver(*c, *(3 * size * z), color=color, arrow_length_ratio=0.15, lw=lw)
    return np.vstack([c, k, c + 3 * size * z])


def _project(R, t, X, K):
    xc = X @ np.asarray(R, float).T + np.asarray(t, float)
    h = xc @ np.asarray(K, float).T
    return h[:, :2] / h[:, 2:]


def _reprojected(ax, X, K, x, R, t, what, lw=1, **style):
    """Scatter the reprojections of X under (R, t), labelled with their RMS against x."""
    xp = _project(R, t, X, K)
    rms = float(np.sqrt(np.mean(np.sum((xp - x) ** 2, axis=1))))
    label = f"{what} reprojected (RMS {rms:.2f} px)"
    ax.scatter(xp[:, 0], xp[:, 1], lw=lw, label=label, **style)


def _draw_image_panel(fig, plt, X, points2d, K, R, t, R_true, t_true):
    """The image panel: observed pixels and the reprojections of the estimate (and truth)."""
    x = np.asarray(points2d, float)
    ax2 = fig.add_subplot(1, 2, 2)
    Kf = np.asarray(K, float)
    w, h = 2 * Kf[0, 2], 2 * Kf[1, 2]
    ax2.add_patch(plt.Rectangle((0, 0), w, h, fill=False, color="0.6", lw=1))
    ax2.scatter(x[:, 0], x[:, 1], s=40, facecolors="none", edgecolors="k", label="observed")
    if R_true is not None:
        _reprojected(ax2, X, K, x, R_true, t_true, "truth", s=22, marker="x", color="tab:orange")
    _reprojected(ax2, X, K, x, R, t, "estimate", s=60, marker="+", color="tab:blue", lw=1.2)
    ax2.set_xlim(-0.05 * w, 1.05 * w)
    ax2.set_ylim(1.05 * h, -0.05 * h)  # image rows grow downwards
    ax2.set_aspect("equal")
    ax2.set_xlabel("u (px)")
    ax2.set_ylabel("v (px)")
    ax2.legend(loc="lower left", fontsize=8, framealpha=0.9)
    ax2.set_title("image: observed vs reprojected", fontsize=10)


def plot_pose(
    points3d: ArrayLike,
    result: Any,
    path: str | os.PathLike,
    *,
    R_true: ArrayLike | None = None,
    t_true: ArrayLike | None = None,
    title: str | None = None,
    points2d: ArrayLike | None = None,
    K: ArrayLike | None = None,
) -> str | os.PathLike:
    """Write a PNG with the points, the estimated camera (and the true one if given).

    ``result`` needs ``R``, ``t``, ``status``, ``gap`` and ``certified`` (a ``PnPResult``).
    Given ``points2d`` (pixels) and ``K``, a second panel shows the image with the observed
    points and their reprojections. Returns ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X = np.asarray(points3d, dtype=float)
    R, t = np.asarray(result.R, float), np.asarray(result.t, float)
    has_truth = R_true is not None and t_true is not None
    centre = -R.T @ t
    # frustum size: a fifth of the distance from the camera to the points, at least 5 % of
    # the cloud's extent, so that the camera reads at any scale
    extent = float(np.ptp(X, axis=0).max()) or 1.0
    dist = float(np.linalg.norm(X.mean(0) - centre))
    size = max(0.2 * dist / 1.5, 0.05 * extent)

    with_image = points2d is not None and K is not None
    fig = plt.figure(figsize=(12.5, 6) if with_image else (7.5, 6.5))
    ax = fig.add_subplot(1, 2 if with_image else 1, 1, projection="3d")
    for p in X:  # lines of sight from the estimated camera
        ax.plot(*np.c_[centre, p], color="tab:blue", lw=0.5, alpha=0.25)
    ax.scatter(
        X[:, 0], X[:, 1], X[:, 2], s=18, color="k", depthshade=False, label=f"{len(X)} 3D points"
    )
    shown = [
        X,
        _draw_camera(
            ax, R, t, size, "tab:blue", f"estimate ({result.status}, gap {result.gap:.2g})"
        ),
    ]
    if has_truth:
        shown.append(
            _draw_camera(ax, R_true, t_true, size, "tab:orange", "ground truth", style="--", lw=1.3)
        )
    allp = np.vstack(shown)
    lo, hi = allp.min(0), allp.max(0)
    mid, half = (lo + hi) / 2, 0.55 * float((hi - lo).max())
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))  # equal aspect: equal ranges in an equal-sided box
    ax.set_xlabel("X (world)")
    ax.set_ylabel("Y (world)")
    ax.set_zlabel("Z (world)")
    ax.view_init(elev=25, azim=-125)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_title("3D: points and cameras (thick edge = image top)", fontsize=10)

    if with_image:
        _draw_image_panel(fig, plt, X, points2d, K, R, t, R_true if has_truth else None, t_true)

    fig.suptitle(title or f"sospnp: cost {result.cost:.3g}, certified {result.certified}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
