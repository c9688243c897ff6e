"""Input files of the ``sospnp`` command: one problem (text or JSON), a camera matrix, a rig, a
batch (NPZ or Parquet), the demo's ground truth. Every error is a UsageError naming the file
(docs/cli.md, "File formats")."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UsageError

#: Normalised image coordinates beyond this magnitude (84 degrees off axis) are taken for pixels.
NORMALISED_LIMIT = 10.0

_ZIP_MAGIC = b"PK\x03\x04"


def _read_text(path: Path, what: str) -> str:
    """The file's text; a UsageError naming the file (and ``what`` it should be) otherwise."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file ({what})") from None
    except IsADirectoryError:
        raise UsageError(f"{path}: is a folder, not a file ({what})") from None
    except OSError as exc:
        raise UsageError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    if raw.startswith(_ZIP_MAGIC):
        raise UsageError(
            f"{path}: an NPZ (zip) file, but {what} is text or JSON; "
            "NPZ files of many problems are for 'sospnp batch IN OUT'"
        )
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a text file (expected {what})") from None


def _json(path: Path, text: str) -> dict:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(
            f"{path}: invalid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from None
    if not isinstance(data, dict):
        raise UsageError(f"{path}: expected a JSON object {{...}}, got {type(data).__name__}")
    return data


def _array(path: Path, data: dict, key: str) -> np.ndarray:
    try:
        return np.asarray(data[key], dtype=float)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{path}: '{key}' is not an array of numbers ({exc})") from None


def _rows(path: Path, text: str, what: str) -> np.ndarray:
    lines = [ln for ln in text.splitlines() if ln.split("#", 1)[0].strip()]
    if not lines:
        raise UsageError(f"{path}: empty (no numbers), expected {what}")
    try:
        return np.loadtxt(lines, comments="#", ndmin=2)
    except ValueError as exc:
        raise UsageError(f"{path}: not {what} ({exc})") from None


def load_matrix(path: Path, flag: str = "--K") -> np.ndarray:
    """A 3x3 camera matrix from a text file (3 rows of 3 numbers)."""
    K = _rows(path, _read_text(path, f"{flag}: a 3x3 camera matrix"), "a 3x3 camera matrix")
    if K.shape != (3, 3):
        raise UsageError(f"{flag} {path}: expected a 3x3 camera matrix, got shape {K.shape}")
    return K


def load_problem(path: Path, k_path: Path | None = None, *, require_K: bool = False) -> dict:
    """Read correspondences from a text or JSON file into solve_pnp keyword arguments.

    With ``require_K``, 2D points given without any camera matrix (no ``k_path``, no ``K`` in
    the JSON) must look like normalised image coordinates (|x| <= NORMALISED_LIMIT): pixels
    without intrinsics would silently give a wrong pose, so they raise a UsageError naming --K."""
    problem, k_given = read_problem(path, k_path)
    if require_K and not k_given and "points2d" in problem:
        check_normalised(problem["points2d"], path)
    return problem


def check_normalised(points2d: np.ndarray, path: Path) -> None:
    big = float(np.abs(points2d).max()) if points2d.size else 0.0
    if not big <= NORMALISED_LIMIT:  # also NaN
        raise UsageError(
            f"{path}: the 2D points look like pixels (|x| up to {big:.4g} > "
            f"{NORMALISED_LIMIT:g}), but no camera matrix was given: pass --K KFILE (a 3x3 "
            "camera matrix, text). Without --K the 2D points must be normalised image "
            "coordinates (K = identity)."
        )


def read_problem(path: Path, k_path: Path | None) -> tuple[dict, bool]:
    """The solve_pnp keyword arguments, and whether a camera matrix was given (file or JSON)."""
    k_given = k_path is not None
    text = _read_text(path, "the problem of 'sospnp solve'")
    if path.suffix.lower() == ".json" or text.lstrip().startswith("{"):
        data = _json(path, text)
        if "lines3d" in data or "lines2d" in data or "line_normals" in data:
            return _read_lines_problem(path, data, k_path)
        if "points3d" not in data:
            raise UsageError(f"{path}: JSON needs a 'points3d' array")
        problem = {"points3d": _array(path, data, "points3d")}
        if "bearings" in data:
            problem["bearings"] = _array(path, data, "bearings")
        elif "points2d" in data:
            problem["points2d"] = _array(path, data, "points2d")
            problem["K"] = _array(path, data, "K") if "K" in data else np.eye(3)
            k_given = k_given or "K" in data
        else:
            raise UsageError(f"{path}: JSON needs 'points2d' or 'bearings'")
        if "weights" in data:
            problem["weights"] = _array(path, data, "weights")
    else:
        rows = _rows(path, text, "text with 5 columns 'X Y Z x y' per line")
        if rows.shape[1] != 5:
            raise UsageError(f"{path}: expected 5 columns 'X Y Z x y', got {rows.shape[1]}")
        problem = {"points3d": rows[:, :3], "points2d": rows[:, 3:], "K": np.eye(3)}
    if k_path is not None:
        if "points2d" not in problem:
            raise UsageError(f"--K given, but {path} holds bearings, not pixels")
        problem["K"] = load_matrix(k_path)
    return problem, k_given


def _read_lines_problem(path: Path, data: dict, k_path: Path | None) -> tuple[dict, bool]:
    """A points-and-lines problem (JSON): the solve_pnpl keyword arguments (docs/cli.md).

    'lines3d' (m, 2, 3) with 'lines2d' (m, 2, 2) pixels (or 'line_normals' (m, 3) with
    'bearings'); points optional ('points3d' with 'points2d' or 'bearings'; absent: none)."""
    if "lines3d" not in data:
        raise UsageError(f"{path}: a problem with lines needs a 'lines3d' array (m x 2 x 3)")
    problem: dict = {"lines3d": _array(path, data, "lines3d")}
    has_points = "points3d" in data
    problem["points3d"] = _array(path, data, "points3d") if has_points else np.zeros((0, 3))
    if "line_normals" in data:
        problem["line_normals"] = _array(path, data, "line_normals")
        problem["bearings"] = _array(path, data, "bearings") if has_points else np.zeros((0, 3))
        if k_path is not None:
            raise UsageError(f"--K given, but {path} holds line normals, not pixels")
        k_given = False
    else:
        if "lines2d" not in data:
            raise UsageError(f"{path}: JSON with 'lines3d' needs 'lines2d' or 'line_normals'")
        problem["lines2d"] = _array(path, data, "lines2d")
        problem["points2d"] = _array(path, data, "points2d") if has_points else np.zeros((0, 2))
        k_given = k_path is not None or "K" in data
        if k_path is not None:
            problem["K"] = load_matrix(k_path)
        else:
            problem["K"] = _array(path, data, "K") if "K" in data else np.eye(3)
    for key in ("weights", "line_weights"):
        if key in data:
            problem[key] = _array(path, data, key)
    return problem, k_given


def read_json(path: Path, what: str) -> dict:
    """A JSON object from a file (a rig, a rig problem)."""
    return _json(path, _read_text(path, what))


# ---- batches -------------------------------------------------------------------------------

BATCH_SUFFIXES = (".npz", ".parquet", ".pq")


def import_io(path: Path) -> Any:
    """pandas, with pyarrow for Parquet; a UsageError naming the ``io`` extra if missing."""
    try:
        import pandas as pd
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise UsageError(
            f"{path}: Parquet files need pandas and pyarrow ({exc}); install them "
            'with: pip install "sospnp[io]"'
        ) from None
    return pd


def _read_npz(path: Path) -> dict:
    try:
        with np.load(path, allow_pickle=False) as z:
            if not hasattr(z, "files"):
                raise UsageError(f"{path}: a single .npy array, not an NPZ archive")
            return {k: z[k] for k in z.files}
    except UsageError:
        raise
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except Exception as exc:  # truncated or empty zip, a member not an array, pickled objects
        detail = str(exc) or type(exc).__name__
        raise UsageError(f"{path}: not a readable NPZ file ({detail})") from None


def _check_batch(path: Path, data: dict) -> None:
    """Shapes and dtypes of a batch, before anything is solved (the chunks slice the arrays)."""
    from ..batch import _offsets

    X = data["points3d"]
    if X.ndim != 2 or X.shape[1] != 3 or X.dtype.kind not in "fiu":
        raise UsageError(f"{path}: 'points3d' must be (N, 3) numbers, got {X.shape} {X.dtype}")
    try:
        data["offsets"] = _offsets(data["offsets"], X.shape[0])
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{path}: {exc}") from None
    m = len(data["offsets"]) - 1
    name, cols = ("bearings", 3) if "bearings" in data else ("points2d", 2)
    obs = data[name]
    if obs.ndim != 2 or obs.shape != (X.shape[0], cols) or obs.dtype.kind not in "fiu":
        raise UsageError(
            f"{path}: '{name}' must be ({X.shape[0]}, {cols}) numbers (one row per "
            f"3D point), got {obs.shape} {obs.dtype}"
        )
    K = data.get("K")
    if K is not None and (K.dtype.kind not in "fiu" or K.shape not in ((3, 3), (m, 3, 3))):
        raise UsageError(f"{path}: 'K' must be (3, 3) or ({m}, 3, 3) numbers, got {K.shape}")


def read_batch(path: Path, k_path: Path | None) -> dict:
    """NPZ with points3d, offsets and points2d (+ K) or bearings; or Parquet with columns
    problem, X, Y, Z and u, v (pixels, with --K) or bx, by, bz (bearings)."""
    if path.suffix.lower() == ".npz":
        data = _read_npz(path)
        if "points3d" not in data or "offsets" not in data:
            raise UsageError(
                f"{path}: NPZ needs 'points3d' and 'offsets' arrays (has {sorted(data)})"
            )
        if "bearings" not in data and "points2d" not in data:
            raise UsageError(f"{path}: NPZ needs 'points2d' (with K) or 'bearings'")
        data["ids"] = np.arange(max(len(np.ravel(data["offsets"])) - 1, 0))
    elif path.suffix.lower() in (".parquet", ".pq"):
        pd = import_io(path)
        try:
            df = pd.read_parquet(path)
        except FileNotFoundError:
            raise UsageError(f"{path}: no such file") from None
        except Exception as exc:  # pyarrow's errors for a truncated or foreign file
            raise UsageError(f"{path}: not a readable Parquet file ({exc})") from None
        missing = {"problem", "X", "Y", "Z"} - set(df.columns)
        if missing:
            raise UsageError(f"{path}: Parquet file lacks columns {sorted(missing)}")
        df = df.sort_values("problem", kind="stable")
        ids, starts = np.unique(df["problem"].to_numpy(), return_index=True)
        data = {
            "points3d": df[["X", "Y", "Z"]].to_numpy(np.float64),
            "offsets": np.append(starts, len(df)).astype(np.int64),
            "ids": ids,
        }
        if {"bx", "by", "bz"} <= set(df.columns):
            data["bearings"] = df[["bx", "by", "bz"]].to_numpy(np.float64)
        elif {"u", "v"} <= set(df.columns):
            data["points2d"] = df[["u", "v"]].to_numpy(np.float64)
        else:
            raise UsageError(f"{path}: Parquet file needs columns u, v or bx, by, bz")
    else:
        raise UsageError(f"{path}: expected a .npz or .parquet file")
    if k_path is not None:
        data["K"] = load_matrix(k_path)
    if "points2d" in data and "K" not in data:
        raise UsageError(
            f"{path}: pixels (points2d) given without a camera matrix: pass --K "
            "KFILE or store 'K' in the NPZ"
        )
    _check_batch(path, data)
    return data


# ---- the demo's ground truth ---------------------------------------------------------------

_TRUTH = re.compile(r"ground truth R = R([xyz])\(\s*([-+\d.eE]+)\s*rad\),\s*t = \[([^\]]*)\]")


def demo_truth(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(R, t) from the demo file's header comment ``ground truth R = Ry(a rad), t = [..]``,
    or None when the header does not say."""
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        m = _TRUTH.search(line)
        if m:
            axis, a = "xyz".index(m.group(1)), float(m.group(2))
            t = np.array([float(v) for v in m.group(3).replace(",", " ").split()])
            if t.shape != (3,):
                return None
            c, s = np.cos(a), np.sin(a)
            i, j = [k for k in range(3) if k != axis]
            R = np.eye(3)
            R[i, i], R[j, j] = c, c
            R[i, j], R[j, i] = (-s, s) if axis != 1 else (s, -s)
            return R, t
    return None


def demo_truth_text(path: Path) -> str | None:
    """The demo file's ground-truth header, as written there (``R = Ry(0.4 rad), t = [..]``)."""
    for line in path.read_text().splitlines():
        m = _TRUTH.search(line) if line.startswith("#") else None
        if m:
            return m.group(0)[len("ground truth ") :]
    return None
