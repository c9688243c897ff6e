"""The ``sospnp`` command-line tool.

    sospnp solve FILE --K KFILE [--json]     solve one PnP problem from a file
    sospnp solve FILE --rig RIGFILE [--json] the pose of a multi-camera rig (JSON files)
    sospnp demo [--json] [--plot PNG]        solve the examples shipped with the package: 12
                                             synthetic points (certified, vs ground truth),
                                             then LO-RANSAC on 891 real matches with outliers
    sospnp batch IN OUT [--K KFILE]          solve many problems (NPZ or Parquet in and out)
    sospnp bench [--quick|--full] [--out D]  run the benchmarks, write REPORT.md (source checkout,
                                             test extras; --quick, the default, takes < 2 min)
    sospnp --version

FILE is either whitespace-separated text with one correspondence ``X Y Z x y`` per line
(``#`` starts a comment), or JSON with ``points3d`` and ``points2d`` (and optionally ``K``), or
``points3d`` and ``bearings``. KFILE holds a 3x3 camera matrix (text, 3 rows). Without a camera
matrix the 2D points must be normalised image coordinates (K = identity): coordinates beyond
+-10 cannot be normalised ones (pixels), and ``solve`` refuses them, naming ``--K``; ``--dist``,
``--model`` and ``--ransac`` (a threshold in pixels) need ``--K`` too.

``demo --plot`` needs matplotlib (``pip install "sospnp[plot]"``); Parquet files in ``batch``
need pandas and pyarrow (``pip install "sospnp[io]"``). ``bench`` runs ``bench/report.py`` of a
source checkout (``--repo``, else found from the current directory or from where the package was
installed from) with the test extras installed (``pip install ".[test]"``: OpenCV, PoseLib,
SDPA, ... are the benchmarks' peers); the benchmarks are not part of the installed package.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np

from . import solve_pnp


def _load_matrix(path: Path) -> np.ndarray:
    K = np.loadtxt(path, comments="#", ndmin=2)
    if K.shape != (3, 3):
        raise ValueError(f"{path}: expected a 3x3 camera matrix, got shape {K.shape}")
    return K


#: Normalised image coordinates beyond this magnitude (84 degrees off axis) are taken for pixels.
NORMALISED_LIMIT = 10.0


def load_problem(path: Path, k_path: Path | None = None, *, require_K: bool = False) -> dict:
    """Read correspondences from a text or JSON file into solve_pnp keyword arguments.

    With ``require_K``, 2D points given without any camera matrix (no ``k_path``, no ``K`` in
    the JSON) must look like normalised image coordinates (|x| <= NORMALISED_LIMIT): pixels
    without intrinsics would silently give a wrong pose, so they raise ValueError naming --K."""
    problem, k_given = _load_problem(path, k_path)
    if require_K and not k_given and "points2d" in problem:
        _check_normalised(problem["points2d"], path)
    return problem


def _check_normalised(points2d: np.ndarray, path: Path) -> None:
    big = float(np.abs(points2d).max()) if points2d.size else 0.0
    if not big <= NORMALISED_LIMIT:  # also NaN
        raise ValueError(
            f"{path}: the 2D points look like pixels (|x| up to {big:.4g} > "
            f"{NORMALISED_LIMIT:g}), but no camera matrix was given: pass --K KFILE (a 3x3 "
            "camera matrix, text). Without --K the 2D points must be normalised image "
            "coordinates (K = identity).")


def _load_problem(path: Path, k_path: Path | None) -> tuple[dict, bool]:
    """The solve_pnp keyword arguments, and whether a camera matrix was given (file or JSON)."""
    k_given = k_path is not None
    text = path.read_text()
    if path.suffix.lower() == ".json" or text.lstrip().startswith("{"):
        data = json.loads(text)
        if "points3d" not in data:
            raise ValueError(f"{path}: JSON needs a 'points3d' array")
        problem = {"points3d": np.asarray(data["points3d"], dtype=float)}
        if "bearings" in data:
            problem["bearings"] = np.asarray(data["bearings"], dtype=float)
        elif "points2d" in data:
            problem["points2d"] = np.asarray(data["points2d"], dtype=float)
            problem["K"] = np.asarray(data.get("K", np.eye(3)), dtype=float)
            k_given = k_given or "K" in data
        else:
            raise ValueError(f"{path}: JSON needs 'points2d' or 'bearings'")
        if "weights" in data:
            problem["weights"] = np.asarray(data["weights"], dtype=float)
    else:
        rows = np.loadtxt(path, comments="#", ndmin=2)
        if rows.shape[1] != 5:
            raise ValueError(f"{path}: expected 5 columns 'X Y Z x y', got {rows.shape[1]}")
        problem = {"points3d": rows[:, :3], "points2d": rows[:, 3:], "K": np.eye(3)}
    if k_path is not None:
        if "points2d" not in problem:
            raise ValueError("--K given, but the file holds bearings, not pixels")
        problem["K"] = _load_matrix(k_path)
    return problem, k_given


def _matrix_lines(R, indent: str = "    ") -> list[str]:
    """R as aligned rows (fixed width, 9 decimals), the first prefixed ``R = [``."""
    rows = ["[" + " ".join(f"{v:12.9f}" for v in r) + "]" for r in np.asarray(R, float)]
    head = indent[:-2] + "R = ["
    pad = " " * len(head)
    return [(head if i == 0 else pad) + row + ("]" if i == len(rows) - 1 else "")
            for i, row in enumerate(rows)]


def _vector(v) -> str:
    return "[" + " ".join(f"{x:12.9f}" for x in np.asarray(v, float)) + "]"


def _reprojection_rms_px(problem: dict, R, t) -> float | None:
    """RMS reprojection error in pixels of the pose, for pixels with a camera matrix."""
    if "points2d" not in problem or "K" not in problem:
        return None
    from .camera import Camera

    try:
        px = Camera.from_K(problem["K"]).project_world(problem["points3d"], R, t)
    except ValueError:
        return None
    d = px - problem["points2d"]
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def _truth_errors(result, truth) -> tuple[float, float, float]:
    """(rotation error in degrees, |t - t_true|, |t_true|) of a pose against the ground truth."""
    R_true, t_true = truth
    terr = float(np.linalg.norm(np.asarray(result.t) - t_true))
    return _rotation_error_deg(result.R, R_true), terr, float(np.linalg.norm(t_true))


def _report(result, seconds: float, as_json: bool, source: str, *, rms_px: float | None = None,
            truth=None, truth_text: str | None = None) -> str:
    """A solve_pnp result as text or JSON; ``rms_px``: reprojection RMS in pixels; ``truth``:
    the ground-truth (R, t), described by ``truth_text``, and the errors against it."""
    errors = _truth_errors(result, truth) if truth is not None else None
    if as_json:
        extra = {}
        if rms_px is not None:
            extra["reprojection_rms_px"] = rms_px
        if errors is not None:
            extra["ground_truth"] = {"R": np.asarray(truth[0]).tolist(),
                                     "t": np.asarray(truth[1]).tolist()}
            extra["rotation_error_deg"], extra["translation_error"] = errors[:2]
        return json.dumps(
            {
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
                    {"R": s.R.tolist(), "t": s.t.tolist(), "cost": s.cost,
                     "n_positive_depth": s.n_positive_depth}
                    for s in result.solutions
                ],
                "time_ms": seconds * 1e3,
                **extra,
            },
            indent=2,
        )
    lines = [
        f"sospnp: {source} ({result.n_points} points)",
        "pose (world to camera, x_cam = R X + t):",
        *_matrix_lines(result.R),
        f"  t = {_vector(result.t)}",
        f"  q = {_vector(result.q)}   (w, x, y, z)",
    ]
    if errors is not None:
        rot, terr, tnorm = errors
        lines += [f"ground truth {truth_text or '(given)'}",
                  f"  rotation error    {rot:.4g} deg",
                  f"  translation error |t - t_true| = {terr:.4g} "
                  f"({100 * terr / max(tnorm, 1e-300):.3g}% of |t_true|)"]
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


def _solve_timed(problem: dict):
    solve_pnp(**problem)  # warm-up: first call pays for lazy initialisation
    t0 = time.perf_counter()
    result = solve_pnp(**problem)
    return result, time.perf_counter() - t0


def _solve_and_print(problem: dict, as_json: bool, source: str, k_given: bool = True):
    result, seconds = _solve_timed(problem)
    rms = _reprojection_rms_px(problem, result.R, result.t) if k_given else None
    print(_report(result, seconds, as_json, source, rms_px=rms))
    return result


_TRUTH = re.compile(r"ground truth R = R([xyz])\(\s*([-+\d.eE]+)\s*rad\),\s*t = \[([^\]]*)\]")


def _demo_truth(path: Path):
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


def _demo_truth_text(path: Path) -> str | None:
    """The demo file's ground-truth header, as written there (``R = Ry(0.4 rad), t = [..]``)."""
    for line in path.read_text().splitlines():
        m = _TRUTH.search(line) if line.startswith("#") else None
        if m:
            return m.group(0)[len("ground truth "):]
    return None


def _rotation_error_deg(R1, R2) -> float:
    c = (np.trace(np.asarray(R1).T @ np.asarray(R2)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _demo(args) -> int:
    if args.plot is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("sospnp: error: --plot needs matplotlib, which is not installed; "
                  'install it with: pip install "sospnp[plot]"', file=sys.stderr)
            return 2
    data = resources.files("sospnp") / "data"
    with resources.as_file(data / "demo.txt") as f, resources.as_file(data / "demo_K.txt") as k:
        problem = load_problem(Path(f), Path(k))
        truth = _demo_truth(Path(f))
        truth_text = _demo_truth_text(Path(f))
    if truth_text is not None:
        truth_text = "(the pose the pixels were simulated from): " + truth_text
    source = "demo 1/2, synthetic data with 0.5 px noise, sospnp/data/demo.txt"
    result, seconds = _solve_timed(problem)
    rms = _reprojection_rms_px(problem, result.R, result.t)
    real, real_seconds = _demo_real()
    real_source = "demo 2/2, real matches with outliers (SQPnP robust example)"
    kw = dict(rms_px=rms, truth=truth, truth_text=truth_text)
    if args.json:  # one JSON document
        print(json.dumps({"synthetic": json.loads(_report(result, seconds, True, source, **kw)),
                          "real": json.loads(_ransac_report(real, real_seconds, True,
                                                            real_source, 4.0))}, indent=2))
    else:
        print(_report(result, seconds, False, source, **kw))
        print()
        print(_ransac_report(real, real_seconds, False, real_source, 4.0))
    if args.plot is None:
        return 0
    from .plot import plot_pose

    title = (f"sospnp demo: {result.status} (gap {result.gap:.2g}, relative "
             f"{result.rel_gap:.2g})")
    R_true = t_true = None
    if truth is not None:
        R_true, t_true = truth
        err = _rotation_error_deg(result.R, R_true)
        terr = float(np.linalg.norm(np.asarray(result.t) - t_true))
        title += f"\nvs ground truth: rotation error {err:.3f} deg, |t - t_true| = {terr:.3g}"
    try:
        plot_pose(problem["points3d"], result, args.plot, R_true=R_true, t_true=t_true,
                  title=title, points2d=problem["points2d"], K=problem["K"])
    except ImportError as exc:
        print(f"sospnp: error: --plot needs a working matplotlib ({exc}); "
              'install it with: pip install "sospnp[plot]"', file=sys.stderr)
        return 2
    print(f"sospnp: wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _install_source() -> Path | None:
    """The local folder pip installed sospnp from (PEP 610 direct_url.json), if any."""
    from importlib import metadata
    from urllib.parse import unquote, urlparse

    try:
        text = metadata.distribution("sospnp").read_text("direct_url.json")
        url = urlparse(json.loads(text or "{}").get("url", ""))
    except (metadata.PackageNotFoundError, ValueError, AttributeError, OSError):
        return None
    return Path(unquote(url.path)) if url.scheme == "file" else None


def _find_report(repo: Path | None) -> Path | None:
    """bench/report.py in ``repo``; else in the current directory or one above it; else in the
    source checkout the package was installed from (pip's direct_url.json) or lives in."""
    rel = Path("bench") / "report.py"
    if repo is not None:
        p = Path(repo) / rel
        return p if p.is_file() else None
    starts = [Path.cwd().resolve(), Path(__file__).resolve().parent]
    source = _install_source()
    if source is not None:
        starts.append(source)
    for start in starts:
        for d in (start, *start.parents):
            if (d / rel).is_file() and (d / "pyproject.toml").is_file():
                return d / rel
    return None


#: What the benchmarks import beyond sospnp and numpy (module -> distribution in ".[test]").
BENCH_MODULES = {"scipy": "scipy", "cv2": "opencv-python-headless", "poselib": "poselib",
                 "sdpap": "sdpa-python", "cvxpy": "cvxpy", "matplotlib": "matplotlib"}


def _missing_bench_modules() -> list[str]:
    """The distributions of BENCH_MODULES that cannot be imported."""
    import importlib

    missing = []
    for module, dist in BENCH_MODULES.items():
        try:
            importlib.import_module(module)
        except Exception:  # ImportError, or a broken extension
            missing.append(f"{dist} (import {module})")
    return missing


def _bench(args) -> int:
    report = _find_report(args.repo)
    if report is None:
        where = f"in {args.repo}" if args.repo is not None else (
            "from the current directory or the package's install source")
        print(f"sospnp: error: bench/report.py not found {where}. The benchmarks live in the "
              "source repository, not in the installed package: run this command inside a "
              "checkout of sospnp, or pass --repo PATH_TO_CHECKOUT.", file=sys.stderr)
        return 2
    missing = _missing_bench_modules()
    if missing:
        print("sospnp: error: the benchmarks need the test extra (their peers and oracles), "
              f"missing: {', '.join(missing)}. Install it from the checkout with: "
              'python -m pip install ".[test]"   (or: pip install "sospnp[test]")',
              file=sys.stderr)
        return 2
    cmd = [sys.executable, str(report), "--full" if args.full else "--quick"]
    if args.out is not None:
        cmd += ["--out", str(args.out)]
    env = dict(os.environ, SOSPNP_BENCH_COMMAND="sospnp bench " + " ".join(cmd[2:]))
    return subprocess.run(cmd, env=env, check=False).returncode


def _read_batch(path: Path, k_path: Path | None) -> dict:
    """NPZ with points3d, offsets and points2d (+ K) or bearings; or Parquet with columns
    problem, X, Y, Z and u, v (pixels, with --K) or bx, by, bz (bearings)."""
    if path.suffix.lower() == ".npz":
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
        if "points3d" not in data or "offsets" not in data:
            raise ValueError(f"{path}: NPZ needs 'points3d' and 'offsets' arrays")
        if "bearings" not in data and "points2d" not in data:
            raise ValueError(f"{path}: NPZ needs 'points2d' (with K) or 'bearings'")
        data["ids"] = np.arange(len(data["offsets"]) - 1)
    elif path.suffix.lower() in (".parquet", ".pq"):
        pd = _import_io(path)
        df = pd.read_parquet(path)
        missing = {"problem", "X", "Y", "Z"} - set(df.columns)
        if missing:
            raise ValueError(f"{path}: Parquet file lacks columns {sorted(missing)}")
        df = df.sort_values("problem", kind="stable")
        ids, starts = np.unique(df["problem"].to_numpy(), return_index=True)
        data = {"points3d": df[["X", "Y", "Z"]].to_numpy(np.float64),
                "offsets": np.append(starts, len(df)).astype(np.int64), "ids": ids}
        if {"bx", "by", "bz"} <= set(df.columns):
            data["bearings"] = df[["bx", "by", "bz"]].to_numpy(np.float64)
        elif {"u", "v"} <= set(df.columns):
            data["points2d"] = df[["u", "v"]].to_numpy(np.float64)
        else:
            raise ValueError(f"{path}: Parquet file needs columns u, v or bx, by, bz")
    else:
        raise ValueError(f"{path}: expected a .npz or .parquet file")
    if k_path is not None:
        data["K"] = _load_matrix(k_path)
    if "points2d" in data and "K" not in data:
        raise ValueError("pixels given without a camera matrix: pass --K or store 'K' in the NPZ")
    return data


_BATCH_SUFFIXES = (".npz", ".parquet", ".pq")


def _import_io(path: Path):
    """pandas, with pyarrow for Parquet; a ValueError naming the ``io`` extra if missing."""
    try:
        import pandas as pd
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise ValueError(f"{path}: Parquet files need pandas and pyarrow ({exc}); install them "
                         'with: pip install "sospnp[io]"') from None
    return pd


def _batch(args) -> int:
    from .batch import STATUS_NAMES, BatchResult, solve_pnp_batch

    out = args.output
    for path in (args.input, out):  # both checked before anything is solved
        if path.suffix.lower() not in _BATCH_SUFFIXES:
            raise ValueError(f"{path}: expected a .npz or .parquet file")
    if out.suffix.lower() != ".npz":
        _import_io(out)
    if not out.parent.is_dir():
        raise ValueError(f"{out}: the output folder {out.parent} does not exist")
    data = _read_batch(args.input, args.K)
    offsets = data["offsets"]
    m = len(offsets) - 1
    K = data.get("K")
    per_problem_K = K is not None and np.ndim(K) == 3
    parts = []
    try:
        from tqdm import tqdm
    except ImportError:  # progress bar is optional
        tqdm = None
    quiet = not sys.stderr.isatty() and not args.progress
    bar = tqdm(total=m, unit="pose", disable=quiet) if tqdm else None
    t0 = time.perf_counter()
    for a in range(0, max(m, 1), args.chunk):
        b = min(m, a + args.chunk)
        lo, hi = offsets[a], offsets[b]
        o = offsets[a:b + 1] - lo
        kw = {"method": args.method, "num_threads": args.threads}
        if "bearings" in data:
            res = solve_pnp_batch(data["points3d"][lo:hi], offsets=o,
                                  bearings=data["bearings"][lo:hi], **kw)
        else:
            Kc = K[a:b] if per_problem_K else K
            res = solve_pnp_batch(data["points3d"][lo:hi], data["points2d"][lo:hi], o, Kc, **kw)
        parts.append(res)
        if bar is not None:
            bar.update(b - a)
    if bar is not None:
        bar.close()
    seconds = time.perf_counter() - t0
    res = BatchResult.concatenate(parts) if parts else None
    if out.suffix.lower() == ".npz":
        # status as its name, like the Parquet column (and sospnp.STATUS_NAMES); plain unicode,
        # so np.load needs no pickle
        fields = {f: getattr(res, f) for f in BatchResult.__dataclass_fields__}
        fields["status"] = np.array(STATUS_NAMES)[res.status]
        np.savez(out, problem=data["ids"], **fields)
    else:
        res.to_frame(data["ids"]).to_parquet(out, index=False)
    counts = res.status_counts()
    print(f"sospnp batch: {m} problems in {seconds:.2f} s ({m / max(seconds, 1e-9):,.0f} poses/s)")
    for name, k in sorted(counts.items()):
        print(f"  {name:16s} {k}")
    return 0


def _robust(problem: dict, args, k_given: bool = True) -> int:
    """solve --ransac / --dist / --model: camera from K (+ distortion), LO-RANSAC or solve_pnp."""
    from .camera import Camera
    from .robust import estimate_pose_ransac

    if "points2d" not in problem:
        raise ValueError("--ransac/--dist/--model need pixels (points2d), not bearings")
    if not k_given:
        used = [o for o, v in (("--dist", args.dist), ("--model", args.model),
                               ("--ransac", args.ransac)) if v]
        verb = "needs" if len(used) == 1 else "need"
        raise ValueError(f"{' and '.join(used)} {verb} the camera matrix: pass --K KFILE "
                         "(distortion and the RANSAC threshold are in pixels)")
    dist = None if not args.dist else [float(v) for v in args.dist.split(",")]
    if args.model == "fisheye":
        K = problem["K"]
        cam = Camera("fisheye", fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], skew=K[0, 1],
                     dist=dist if dist is not None else [0.0] * 4)
    elif args.model == "pinhole" and dist:
        raise ValueError("--model pinhole takes no --dist (use --model opencv)")
    else:
        cam = Camera.from_K(problem["K"], dist=dist)
    t0 = time.perf_counter()
    if args.ransac:
        res = estimate_pose_ransac(problem["points3d"], problem["points2d"], cam,
                                   threshold_px=args.threshold)
    else:
        res = solve_pnp(problem["points3d"], problem["points2d"], camera=cam)
    seconds = time.perf_counter() - t0
    if not args.ransac:
        rms = float(np.sqrt(np.mean(np.sum(
            (cam.project_world(problem["points3d"], res.R, res.t) - problem["points2d"]) ** 2,
            axis=1))))
        print(_report(res, seconds, args.json, str(args.file), rms_px=rms))
        return 0
    print(_ransac_report(res, seconds, args.json, str(args.file), args.threshold))
    return 0


def _ransac_report(res, seconds: float, as_json: bool, source: str, threshold: float) -> str:
    c = res.certificate
    if as_json:
        return json.dumps({"source": source, "R": res.R.tolist(), "t": res.t.tolist(),
                           "q_wxyz": res.q.tolist(), "n_inliers": res.n_inliers,
                           "n_points": len(res.inliers),
                           "inliers": np.nonzero(res.inliers)[0].tolist(),
                           "iterations": res.iterations,
                           "n_local_optimisations": res.n_local_optimisations,
                           "reprojection_rms_px": res.reprojection_rms, "cost": c.cost,
                           "lower_bound": c.lower_bound, "gap": c.gap, "certified": c.certified,
                           "status": c.status, "time_ms": seconds * 1e3}, indent=2)
    return "\n".join([
        (f"sospnp: {source} ({len(res.inliers)} points, LO-RANSAC, "
         f"threshold {threshold:g} px)"),
        "pose (world to camera, x_cam = R X + t):",
        *_matrix_lines(res.R),
        f"  t = {_vector(res.t)}",
        f"  q = {_vector(res.q)}   (w, x, y, z)",
        (f"inliers: {res.n_inliers} of {len(res.inliers)}; "
         f"reprojection RMS {res.reprojection_rms:.4g} px"),
        f"RANSAC iterations: {res.iterations}; local optimisations: {res.n_local_optimisations}",
        "certificate (final inlier set):",
        f"  cost        = {c.cost:.12g}",
        f"  lower bound = {c.lower_bound:.12g}",
        f"  gap         = {c.gap:.3g} (relative {c.rel_gap:.3g})",
        f"  certified   = {c.certified}   status = {c.status}",
        f"time: {seconds * 1e3:.2f} ms",
    ])


def _demo_real():
    """LO-RANSAC on the real SQPnP example shipped in sospnp/data (891 matches, outliers)."""
    from .camera import Camera
    from .robust import estimate_pose_ransac

    data = resources.files("sospnp") / "data"
    with resources.as_file(data / "sqpnp_32D.txt") as f, \
            resources.as_file(data / "sqpnp_K.txt") as k:
        problem = load_problem(Path(f), Path(k))
    cam = Camera.from_K(problem["K"])
    t0 = time.perf_counter()
    res = estimate_pose_ransac(problem["points3d"], problem["points2d"], cam, threshold_px=4.0)
    return res, time.perf_counter() - t0


def _join_dist(argv: list[str]) -> list[str]:
    """``--dist -0.25,0.1`` -> ``--dist=-0.25,0.1``: argparse takes a value that starts with
    '-' and is not a single number for an option."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] == "--dist" and i + 1 < len(argv) and re.match(r"-[\d.]", argv[i + 1]):
            out.append(f"--dist={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _solve_rig(args) -> int:
    """``sospnp solve FILE --rig RIGFILE``: the certified rig pose (or LO-RANSAC over rays)."""
    from .rig import Rig

    rig = Rig.from_dict(json.loads(args.rig.read_text()))
    data = json.loads(args.file.read_text())
    missing = [k for k in ("points3d", "points2d", "camera_index") if k not in data]
    if missing:
        raise ValueError(f"{args.file}: with --rig the JSON needs {missing}")
    X = np.asarray(data["points3d"], dtype=float)
    x = np.asarray(data["points2d"], dtype=float)
    k = np.asarray(data["camera_index"])
    t0 = time.perf_counter()
    if args.ransac:
        res = rig.ransac(X, x, k, threshold_px=args.threshold)
        seconds = time.perf_counter() - t0
        text = _ransac_report(res, seconds, args.json, str(args.file), args.threshold)
    else:
        res = rig.solve(X, x, k)
        seconds = time.perf_counter() - t0
        rms = rig.reprojection_rms(X, x, k, res.R, res.t) if rig.observation_dim == 2 else None
        text = _report(res, seconds, args.json, str(args.file), rms_px=rms)
    print(text.replace("pose (world to camera, x_cam = R X + t):",
                       "pose (rig from world, x_rig = R X + t):"))
    return 0


def main(argv: list[str] | None = None) -> int:
    """The ``sospnp`` command; returns the exit status. A closed pipe (``sospnp demo | head``)
    ends it quietly with status 141 (128 + SIGPIPE, as the shell reports for other tools)."""
    try:
        status = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except BrokenPipeError:
        # Python flushes stdout again at exit: point it at /dev/null so nothing else is printed.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


def _main(argv: list[str] | None) -> int:
    from . import __version__

    argv = _join_dist(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="sospnp", description="Certified globally optimal PnP.")
    parser.add_argument("--version", action="version", version=f"sospnp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p_solve = sub.add_parser(
        "solve", help="solve a PnP problem from a file",
        description="Solve one PnP problem. Pixels need the camera matrix (--K): without it the "
                    "2D points must be normalised image coordinates (K = identity), and "
                    f"coordinates beyond +-{NORMALISED_LIMIT:g} (pixels) are refused. --dist, "
                    "--model and --ransac need --K too.")
    p_solve.add_argument("file", type=Path, help="text 'X Y Z x y' per line, or JSON")
    p_solve.add_argument("--K", type=Path, default=None,
                         help="3x3 camera matrix file (text); needed for pixels")
    p_solve.add_argument("--json", action="store_true", help="print JSON")
    p_solve.add_argument("--ransac", action="store_true", help="robust: LO-RANSAC (outliers)")
    p_solve.add_argument("--threshold", type=float, default=4.0, help="RANSAC inlier threshold, px")
    p_solve.add_argument("--model", default=None, choices=["pinhole", "opencv", "fisheye"],
                         help="camera model with --K (default: opencv when --dist is given, "
                              "else pinhole); fisheye takes --dist k1,k2,k3,k4")
    p_solve.add_argument("--dist", default=None,
                         help="OpenCV distortion k1,k2,p1,p2[,k3[,k4,k5,k6]], comma-separated "
                              "(negative values too: --dist -0.25,0.1,0,0)")
    p_solve.add_argument("--rig", type=Path, default=None, metavar="RIGFILE",
                         help="multi-camera rig (JSON): FILE is then JSON with points3d, "
                              "points2d (pixels of each observation's camera) and camera_index; "
                              "the pose printed is rig-from-world, x_rig = R X + t. RIGFILE: "
                              '{"cameras": [{"model": "pinhole", "fx": 800, "fy": 800, "cx": 320, '
                              '"cy": 240, "dist": [...], "cam_from_rig": {"R": 3x3 or "q": '
                              '[w, x, y, z], "t": [x, y, z]}}, ...]} (x_cam = R x_rig + t, as '
                              "pycolmap's and PoseLib's cam_from_rig); --ransac works with it")
    p_demo = sub.add_parser("demo", help="solve the example shipped with the package")
    p_demo.add_argument("--json", action="store_true", help="print JSON")
    p_demo.add_argument("--plot", type=Path, default=None, metavar="PNG",
                        help="also draw the points and cameras (estimate, truth) to a PNG "
                             "(needs matplotlib)")
    p_batch = sub.add_parser("batch", help="solve many problems: NPZ or Parquet in and out")
    p_batch.add_argument("input", type=Path)
    p_batch.add_argument("output", type=Path)
    p_batch.add_argument("--K", type=Path, default=None,
                         help="3x3 camera matrix shared by all problems")
    p_batch.add_argument("--method", default="auto",
                         choices=["auto", "relaxation", "slices", "lasserre"])
    p_batch.add_argument("--threads", type=int, default=None,
                         help="native threads (default: all cores)")
    p_batch.add_argument("--chunk", type=int, default=20000, help="problems per native call")
    p_batch.add_argument("--progress", action="store_true", help="progress bar even when not a tty")
    bench_help = ("run the benchmarks of a source checkout, write REPORT.md (needs the test "
                  'extra: python -m pip install ".[test]")')
    p_bench = sub.add_parser("bench", help=bench_help, description=bench_help + ".")
    mode = p_bench.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true",
                      help="small settings (< 2 min), a smoke test (default)")
    mode.add_argument("--full", action="store_true",
                      help="the benchmarks' defaults, the committed figures (about 18 min on "
                           "2 cores)")
    p_bench.add_argument("--out", type=Path, default=None,
                         help="output folder (default: bench/results, or bench/results/quick)")
    p_bench.add_argument("--repo", type=Path, default=None, help="the source checkout")
    args = parser.parse_args(argv)
    try:
        if args.command == "batch":
            return _batch(args)
        if args.command == "solve":
            if args.rig is not None:
                return _solve_rig(args)
            problem, k_given = _load_problem(args.file, args.K)
            if args.ransac or args.dist or args.model:
                return _robust(problem, args, k_given)
            if not k_given and "points2d" in problem:
                _check_normalised(problem["points2d"], args.file)
            _solve_and_print(problem, args.json, str(args.file), k_given)
            return 0
        if args.command == "bench":
            return _bench(args)
        return _demo(args)
    except BrokenPipeError:
        raise  # handled in main()
    except (OSError, ValueError, TypeError) as exc:
        print(f"sospnp: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
