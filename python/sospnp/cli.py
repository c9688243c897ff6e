"""The ``sospnp`` command-line tool.

    sospnp solve FILE [--K KFILE] [--json]   solve one PnP problem from a file
    sospnp demo [--json] [--plot PNG]        solve the examples shipped with the package: 12
                                             synthetic points (certified, vs ground truth),
                                             then LO-RANSAC on 891 real matches with outliers
    sospnp batch IN OUT [--K KFILE]          solve many problems (NPZ or Parquet in and out)
    sospnp bench [--quick|--full] [--out D]  run the benchmarks, write REPORT.md (source checkout)

FILE is either whitespace-separated text with one correspondence ``X Y Z x y`` per line
(``#`` starts a comment), or JSON with ``points3d`` and ``points2d`` (and optionally ``K``), or
``points3d`` and ``bearings``. KFILE holds a 3x3 camera matrix (text, 3 rows). Without a camera
matrix the 2D points are taken as normalised image coordinates (K = identity).

``demo --plot`` needs matplotlib (``pip install "sospnp[plot]"``). ``bench`` runs
``bench/report.py`` of a source checkout (``--repo``, else found from the current directory or
from where the package was installed from); the benchmarks are not part of the installed package.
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


def load_problem(path: Path, k_path: Path | None = None) -> dict:
    """Read correspondences from a text or JSON file into solve_pnp keyword arguments."""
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
    return problem


def _report(result, seconds: float, as_json: bool, source: str) -> str:
    if as_json:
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
            },
            indent=2,
        )
    np.set_printoptions(precision=9, suppress=True)
    lines = [
        f"sospnp: {source} ({result.n_points} points)",
        "pose (world to camera, x_cam = R X + t):",
        "  R =\n" + "\n".join("    " + np.array2string(r) for r in result.R),
        f"  t = {np.array2string(result.t)}",
        f"  q (w, x, y, z) = {np.array2string(result.q)}",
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


def _solve_and_print(problem: dict, as_json: bool, source: str):
    result, seconds = _solve_timed(problem)
    print(_report(result, seconds, as_json, source))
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
    source = "demo (12 synthetic points, 0.5 px noise)"
    result, seconds = _solve_timed(problem)
    real, real_seconds = _demo_real()
    real_source = "real data: SQPnP robust example (891 real matches with outliers)"
    if args.json:  # one JSON document
        print(json.dumps({"synthetic": json.loads(_report(result, seconds, True, source)),
                          "real": json.loads(_ransac_report(real, real_seconds, True,
                                                            real_source, 4.0))}, indent=2))
    else:
        print(_report(result, seconds, False, source))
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


def _bench(args) -> int:
    report = _find_report(args.repo)
    if report is None:
        where = f"in {args.repo}" if args.repo is not None else (
            "from the current directory or the package's install source")
        print(f"sospnp: error: bench/report.py not found {where}. The benchmarks live in the "
              "source repository, not in the installed package: run this command inside a "
              "checkout of sospnp, or pass --repo PATH_TO_CHECKOUT.", file=sys.stderr)
        return 2
    cmd = [sys.executable, str(report), "--quick" if args.quick else "--full"]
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
        import pandas as pd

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


def _batch(args) -> int:
    from .batch import BatchResult, solve_pnp_batch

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
    out = args.output
    if out.suffix.lower() == ".npz":
        fields = {f: getattr(res, f) for f in BatchResult.__dataclass_fields__}
        np.savez(out, problem=data["ids"], **fields)
    elif out.suffix.lower() in (".parquet", ".pq"):
        res.to_frame(data["ids"]).to_parquet(out, index=False)
    else:
        raise ValueError(f"{out}: expected a .npz or .parquet output file")
    counts = res.status_counts()
    print(f"sospnp batch: {m} problems in {seconds:.2f} s ({m / max(seconds, 1e-9):,.0f} poses/s)")
    for name, k in sorted(counts.items()):
        print(f"  {name:16s} {k}")
    return 0


def _robust(problem: dict, args) -> int:
    """solve --ransac / --dist / --model: camera from K (+ distortion), LO-RANSAC or solve_pnp."""
    from .camera import Camera
    from .robust import estimate_pose_ransac

    if "points2d" not in problem:
        raise ValueError("--ransac/--dist/--model need pixels (points2d), not bearings")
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
        print(_report(res, seconds, args.json, str(args.file)))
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
    np.set_printoptions(precision=9, suppress=True)
    return "\n".join([
        (f"sospnp: {source} ({len(res.inliers)} points, LO-RANSAC, "
         f"threshold {threshold:g} px)"),
        "pose (world to camera, x_cam = R X + t):",
        "  R =\n" + "\n".join("    " + np.array2string(r) for r in res.R),
        f"  t = {np.array2string(res.t)}",
        f"  q (w, x, y, z) = {np.array2string(res.q)}",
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sospnp", description="Certified globally optimal PnP.")
    sub = parser.add_subparsers(dest="command", required=True)
    p_solve = sub.add_parser("solve", help="solve a PnP problem from a file")
    p_solve.add_argument("file", type=Path, help="text 'X Y Z x y' per line, or JSON")
    p_solve.add_argument("--K", type=Path, default=None, help="3x3 camera matrix file")
    p_solve.add_argument("--json", action="store_true", help="print JSON")
    p_solve.add_argument("--ransac", action="store_true", help="robust: LO-RANSAC (outliers)")
    p_solve.add_argument("--threshold", type=float, default=4.0, help="RANSAC inlier threshold, px")
    p_solve.add_argument("--model", default=None, choices=["pinhole", "opencv", "fisheye"],
                         help="camera model with --K (default: opencv when --dist is given, "
                              "else pinhole); fisheye takes --dist k1,k2,k3,k4")
    p_solve.add_argument("--dist", default=None,
                         help="OpenCV distortion k1,k2,p1,p2[,k3[,k4,k5,k6]]")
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
    p_bench = sub.add_parser("bench",
                             help="run the benchmarks of a source checkout, write REPORT.md")
    mode = p_bench.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="small settings (< 2 min), a smoke test")
    mode.add_argument("--full", action="store_true", help="the benchmarks' defaults (default)")
    p_bench.add_argument("--out", type=Path, default=None,
                         help="output folder (default: bench/results, or bench/results/quick)")
    p_bench.add_argument("--repo", type=Path, default=None, help="the source checkout")
    args = parser.parse_args(argv)
    try:
        if args.command == "batch":
            return _batch(args)
        if args.command == "solve":
            problem = load_problem(args.file, args.K)
            if args.ransac or args.dist or args.model:
                return _robust(problem, args)
            _solve_and_print(problem, args.json, str(args.file))
            return 0
        if args.command == "bench":
            return _bench(args)
        return _demo(args)
    except (OSError, ValueError, TypeError) as exc:
        print(f"sospnp: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
