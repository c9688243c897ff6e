"""What the ``sospnp`` command prints: a pose with its certificate and time, as text or as strict
JSON (NaN and infinities are written as null: json.loads and every JSON parser read it)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def _finite_or_none(v):
    """JSON values: floats that are not finite become None (null); arrays become lists."""
    if isinstance(v, dict):
        return {k: _finite_or_none(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite_or_none(x) for x in v]
    if isinstance(v, np.ndarray):
        return _finite_or_none(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def to_json(obj: Any, indent: int | None = 2) -> str:
    """Strict JSON (RFC 8259): NaN and +-inf as null, never the bare NaN Python writes."""
    return json.dumps(_finite_or_none(obj), indent=indent, allow_nan=False)


def matrix_lines(R: Any, indent: str = "    ") -> list[str]:
    """R as aligned rows (fixed width, 9 decimals), the first prefixed ``R = [``."""
    rows = ["[" + " ".join(f"{v:12.9f}" for v in r) + "]" for r in np.asarray(R, float)]
    head = indent[:-2] + "R = ["
    pad = " " * len(head)
    return [
        (head if i == 0 else pad) + row + ("]" if i == len(rows) - 1 else "")
        for i, row in enumerate(rows)
    ]


def vector(v: Any) -> str:
    return "[" + " ".join(f"{x:12.9f}" for x in np.asarray(v, float)) + "]"


def rotation_error_deg(R1: Any, R2: Any) -> float:
    c = (np.trace(np.asarray(R1).T @ np.asarray(R2)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def truth_errors(result: Any, truth: Any) -> tuple[float, float, float]:
    """(rotation error in degrees, |t - t_true|, |t_true|) of a pose against the ground truth."""
    R_true, t_true = truth
    terr = float(np.linalg.norm(np.asarray(result.t) - t_true))
    return rotation_error_deg(result.R, R_true), terr, float(np.linalg.norm(t_true))


def solve_dict(
    result: Any, seconds: float, source: str, *, rms_px: float | None = None, truth: Any = None
) -> dict:
    """A solve_pnp result (and the errors against ``truth``, if given) as a JSON object."""
    extra: dict[str, Any] = {}
    if rms_px is not None:
        extra["reprojection_rms_px"] = rms_px
    if truth is not None:
        errors = truth_errors(result, truth)
        extra["ground_truth"] = {
            "R": np.asarray(truth[0]).tolist(),
            "t": np.asarray(truth[1]).tolist(),
        }
        extra["rotation_error_deg"], extra["translation_error"] = errors[:2]
    return {
        "source": source,
        "R": result.R.tolist(),
        "t": result.t.tolist(),
        "q_wxyz": result.q.tolist(),
        "cost": result.cost,
        "lower_bound": result.lower_bound,
        "gap": result.gap,
        "rel_gap": result.rel_gap,
        "certified": result.certified,
        "status": result.status,
        "iterations": result.iterations,
        "n_points": result.n_points,
        "solutions": [
            {
                "R": s.R.tolist(),
                "t": s.t.tolist(),
                "cost": s.cost,
                "n_positive_depth": s.n_positive_depth,
            }
            for s in result.solutions
        ],
        "time_ms": seconds * 1e3,
        **extra,
    }


def solve_text(
    result: Any,
    seconds: float,
    source: str,
    *,
    rms_px: float | None = None,
    truth: Any = None,
    truth_text: str | None = None,
) -> str:
    """A solve_pnp result as text; ``rms_px``: reprojection RMS in pixels; ``truth``: the
    ground-truth (R, t), described by ``truth_text``, and the errors against it."""
    lines = [
        f"sospnp: {source} ({result.n_points} points)",
        "pose (world to camera, x_cam = R X + t):",
        *matrix_lines(result.R),
        f"  t = {vector(result.t)}",
        f"  q = {vector(result.q)}   (w, x, y, z)",
    ]
    if truth is not None:
        rot, terr, tnorm = truth_errors(result, truth)
        lines += [
            f"ground truth {truth_text or '(given)'}",
            f"  rotation error    {rot:.4g} deg",
            f"  translation error |t - t_true| = {terr:.4g} "
            f"({100 * terr / max(tnorm, 1e-300):.3g}% of |t_true|)",
        ]
    if rms_px is not None:
        lines.append(f"reprojection RMS: {rms_px:.4g} px")
    lines += [
        "certificate:",
        f"  cost        = {result.cost:.12g}",
        f"  lower bound = {result.lower_bound:.12g}",
        f"  gap         = {result.gap:.3g} (relative {result.rel_gap:.3g})",
        f"  certified   = {result.certified}   status = {result.status}",
        f"  minima found: {len(result.solutions)}; interior-point iterations: {result.iterations}",
        f"time: {seconds * 1e6:.1f} us",
    ]
    return "\n".join(lines)


def ransac_dict(res: Any, seconds: float, source: str) -> dict:
    c = res.certificate
    return {
        "source": source,
        "R": res.R.tolist(),
        "t": res.t.tolist(),
        "q_wxyz": res.q.tolist(),
        "n_inliers": res.n_inliers,
        "n_points": len(res.inliers),
        "inliers": np.nonzero(res.inliers)[0].tolist(),
        "iterations": res.iterations,
        "n_local_optimisations": res.n_local_optimisations,
        "reprojection_rms_px": res.reprojection_rms,
        "cost": c.cost,
        "lower_bound": c.lower_bound,
        "gap": c.gap,
        "certified": c.certified,
        "status": c.status,
        "time_ms": seconds * 1e3,
    }


def ransac_text(res: Any, seconds: float, source: str, threshold: float) -> str:
    c = res.certificate
    return "\n".join(
        [
            (
                f"sospnp: {source} ({len(res.inliers)} points, LO-RANSAC, "
                f"threshold {threshold:g} px)"
            ),
            "pose (world to camera, x_cam = R X + t):",
            *matrix_lines(res.R),
            f"  t = {vector(res.t)}",
            f"  q = {vector(res.q)}   (w, x, y, z)",
            (
                f"inliers: {res.n_inliers} of {len(res.inliers)}; "
                f"reprojection RMS {res.reprojection_rms:.4g} px"
            ),
            (
                f"RANSAC iterations: {res.iterations}; "
                f"local optimisations: {res.n_local_optimisations}"
            ),
            "certificate (final inlier set):",
            f"  cost        = {c.cost:.12g}",
            f"  lower bound = {c.lower_bound:.12g}",
            f"  gap         = {c.gap:.3g} (relative {c.rel_gap:.3g})",
            f"  certified   = {c.certified}   status = {c.status}",
            f"time: {seconds * 1e3:.2f} ms",
        ]
    )


def pnpl_ransac_dict(res: Any, seconds: float, source: str) -> dict:
    """ransac_dict of a points-and-lines LO-RANSAC: ``n_inliers`` and ``inliers`` are the
    points', ``n_line_inliers``, ``line_inliers`` (indices) and ``n_lines`` the lines'."""
    out = ransac_dict(res, seconds, source)
    out["n_inliers"] = int(np.sum(res.inliers))
    out["n_lines"] = len(res.line_inliers)
    out["n_line_inliers"] = int(np.sum(res.line_inliers))
    out["line_inliers"] = np.nonzero(res.line_inliers)[0].tolist()
    out["success"], out["reason"] = res.success, res.reason
    return out


def pnpl_ransac_text(res: Any, seconds: float, source: str, threshold: float) -> str:
    """ransac_text of a points-and-lines LO-RANSAC: its inlier line counts points and lines."""
    n, m = len(res.inliers), len(res.line_inliers)
    lines = ransac_text(res, seconds, source, threshold).split("\n")
    lines[0] = f"sospnp: {source} ({n} points, {m} lines, LO-RANSAC, threshold {threshold:g} px)"
    k = next(i for i, ln in enumerate(lines) if ln.startswith("inliers:"))
    lines[k] = (
        f"inliers: {int(np.sum(res.inliers))} of {n} points, {int(np.sum(res.line_inliers))} "
        f"of {m} lines; reprojection RMS {res.reprojection_rms:.4g} px"
        + ("" if res.success else f" (no pose: {res.reason})")
    )
    return "\n".join(lines)


def batch_summary(m: int, seconds: float, counts: dict) -> str:
    lines = [
        f"sospnp batch: {m} problems in {seconds:.2f} s ({m / max(seconds, 1e-9):,.0f} poses/s)"
    ]
    lines += [f"  {name:16s} {k}" for name, k in sorted(counts.items())]
    return "\n".join(lines)
