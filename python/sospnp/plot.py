"""A picture of a solved pose: the 3D points, the estimated camera and, where known, the true
one (needs matplotlib: ``pip install "sospnp[plot]"``)."""

from __future__ import annotations

import numpy as np


def _camera_wireframe(R, t, size):
    """Camera centre and frustum corners in world coordinates for x_cam = R X + t."""
    centre = -R.T @ t
    corners_cam = size * np.array([[-1, -0.75, 1.5], [1, -0.75, 1.5], [1, 0.75, 1.5], [-1, 0.75, 1.5]])
    corners = (R.T @ (corners_cam.T - t[:, None])).T
    return centre, corners


def _draw_camera(ax, R, t, size, color, label, style="-", lw=2.0):
    R = np.asarray(R, float)
    c, k = _camera_wireframe(R, np.asarray(t, float), size)
    for p in k:
        ax.plot(*np.c_[c, p], color=color, lw=lw, ls=style)
    ring = np.vstack([k, k[:1]])
    ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color=color, lw=lw, ls=style, label=label)
    z = R.T @ np.array([0, 0, 1.0])  # optical axis in the world
    ax.quiver(*c, *(2 * size * z), color=color, arrow_length_ratio=0.2)


def plot_pose(points3d, result, path, *, R_true=None, t_true=None, title=None):
    """Write a PNG with the points, the estimated camera (and the true one if given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    X = np.asarray(points3d, dtype=float)
    extent = float(np.ptp(X, axis=0).max()) or 1.0
    size = 0.12 * extent
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.scatter(X[:, 0], X[:, 1], X[:, 2], s=14, color="k", label=f"{len(X)} points")
    _draw_camera(ax, result.R, result.t, size, "tab:blue",
                 f"estimate ({result.status}, gap {result.gap:.2g})")
    if R_true is not None and t_true is not None:
        _draw_camera(ax, R_true, t_true, size, "tab:orange", "ground truth", style="--", lw=1.2)
    pts = [X] + [(-np.asarray(result.R).T @ np.asarray(result.t))[None]]
    allp = np.vstack(pts)
    mid, half = allp.mean(0), 0.6 * np.ptp(allp, axis=0).max()
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel("X")
    ax.set_ylabel("Y")
    ax.set_zlabel("Z")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or f"sospnp: cost {result.cost:.3g}, certified {result.certified}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
