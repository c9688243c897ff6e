"""The commands of ``sospnp``: solve (one problem, a rig, LO-RANSAC), demo, batch, bench. Each
returns the exit code (docs/cli.md); errors are raised as UsageError / Failure naming the file or
flag. Every problem is solved and timed once."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from . import readers, reports
from .errors import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, UsageError
from .writers import check_output, write_atomic

#: Statuses of a solve that return no pose (NaN): ``sospnp solve`` exits with 1 for them.
NO_POSE = ("degenerate", "invalid_input", "numerical_error")


def _exit_code(status: str, R) -> int:
    return EXIT_FAILURE if status in NO_POSE or not np.all(np.isfinite(R)) else EXIT_OK


def _reprojection_rms_px(problem: dict, R, t) -> float | None:
    """RMS reprojection error in pixels of the pose, for pixels with a camera matrix."""
    if "points2d" not in problem or "K" not in problem or not np.all(np.isfinite(R)):
        return None
    from ..camera import Camera

    try:
        px = Camera.from_K(problem["K"]).project_world(problem["points3d"], R, t)
    except ValueError:
        return None
    d = px - problem["points2d"]
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    result = fn(*args, **kwargs)
    return result, time.perf_counter() - t0


def _library_error(exc: ValueError | TypeError, source: Path) -> UsageError:
    """A ValueError of the library (it names the argument) as a UsageError naming the file."""
    return UsageError(f"{source}: {exc}")


# ---- solve -----------------------------------------------------------------------------------


def solve(args: Any) -> int:
    if args.gravity is not None and args.ransac:
        raise UsageError("--gravity: the certified solve only (not with --ransac)")
    if args.rig is not None:
        return _solve_rig(args)
    problem, k_given = readers.read_problem(args.file, args.K)
    if args.gravity is not None:
        problem["gravity"] = args.gravity
    if "lines3d" in problem:
        return _solve_lines(problem, args, k_given)
    if args.ransac or args.dist is not None or args.model:
        if args.gravity is not None:  # the camera-model path below solves without a prior
            raise UsageError("--gravity: with points only, not with --dist or --model")
        return _robust(problem, args, k_given)
    if not k_given and "points2d" in problem:
        readers.check_normalised(problem["points2d"], args.file)
    from .. import solve_pnp

    try:
        result, seconds = _timed(solve_pnp, **problem, method=args.method)
    except ValueError as exc:
        raise _library_error(exc, args.file) from None
    rms = _reprojection_rms_px(problem, result.R, result.t) if k_given else None
    if args.json:
        print(reports.to_json(reports.solve_dict(result, seconds, str(args.file), rms_px=rms)))
    else:
        print(reports.solve_text(result, seconds, str(args.file), rms_px=rms))
    return _exit_code(result.status, result.R)


def _solve_lines(problem: dict, args, k_given: bool) -> int:
    """``sospnp solve FILE`` for a JSON problem with lines: the certified PnPL pose."""
    from .. import solve_pnpl

    if args.ransac:
        return _ransac_lines(problem, args, k_given)
    if not k_given and "points2d" in problem:
        both = np.concatenate([problem["points2d"].reshape(-1), problem["lines2d"].reshape(-1)])
        readers.check_normalised(both.reshape(-1, 2), args.file)
    kwargs = dict(problem)
    if args.dist is not None or args.model:
        if "K" not in problem:
            raise UsageError("--dist and --model need pixels with a camera matrix (--K)")
        kwargs["camera"] = _camera(problem, args)
        del kwargs["K"]
    try:
        result, seconds = _timed(solve_pnpl, **kwargs, method=args.method)
    except (ValueError, TypeError) as exc:
        raise _library_error(exc, args.file) from None
    m = len(problem["lines3d"])
    n = len(problem["points3d"])
    if args.json:
        out = reports.solve_dict(result, seconds, str(args.file))
        out["n_lines"] = m
        out["n_point_correspondences"] = n
        print(reports.to_json(out))
    else:
        text = reports.solve_text(result, seconds, str(args.file))
        head = f"sospnp: {args.file} ({result.n_points} points)"
        print(text.replace(head, f"sospnp: {args.file} ({n} points, {m} lines)", 1))
    return _exit_code(result.status, result.R)


def _ransac_lines(problem: dict, args, k_given: bool) -> int:
    """``sospnp solve FILE --ransac`` with lines: sospnp.estimate_pnpl_ransac on the pixels."""
    from ..pnpl import estimate_pnpl_ransac

    if "points2d" not in problem:
        raise UsageError(f"--ransac needs pixels (lines2d), but {args.file} holds line normals")
    if not k_given:
        raise UsageError(
            "--ransac needs the camera matrix: pass --K KFILE (the threshold is in pixels)"
        )
    cam = _camera(problem, args)
    data = (problem["points3d"], problem["points2d"], problem["lines3d"], problem["lines2d"])
    try:
        res, seconds = _timed(
            estimate_pnpl_ransac, *data, camera=cam, threshold_px=args.threshold,
            method=args.method,
        )  # fmt: skip
    except (ValueError, TypeError) as exc:
        raise _library_error(exc, args.file) from None
    if args.json:
        print(reports.to_json(reports.pnpl_ransac_dict(res, seconds, str(args.file))))
    else:
        print(reports.pnpl_ransac_text(res, seconds, str(args.file), args.threshold))
    return _exit_code(res.certificate.status, res.R)


def _camera(problem: dict, args):
    from ..camera import Camera

    dist = args.dist
    K = problem["K"]
    try:
        if args.model == "fisheye":
            return Camera(
                "fisheye",
                fx=K[0, 0],
                fy=K[1, 1],
                cx=K[0, 2],
                cy=K[1, 2],
                skew=K[0, 1],
                dist=dist if dist is not None else [0.0] * 4,
            )
        if args.model == "pinhole" and dist:
            raise UsageError("--model pinhole takes no --dist (use --model opencv)")
        return Camera.from_K(K, dist=dist)
    except ValueError as exc:  # the distortion's length, a bad K
        msg = str(exc)
        flag = "--dist" if dist is not None and ("distortion" in msg or "coeff" in msg) else "--K"
        raise UsageError(f"{flag}: {exc}") from None


def _robust(problem: dict, args, k_given: bool = True) -> int:
    """solve --ransac / --dist / --model: camera from K (+ distortion), LO-RANSAC or solve_pnp."""
    from .. import solve_pnp
    from ..robust import estimate_pose_ransac

    if "points2d" not in problem:
        raise UsageError(
            f"--ransac/--dist/--model need pixels (points2d), but {args.file} holds bearings"
        )
    if not k_given:
        used = [
            o
            for o, v in (
                ("--dist", args.dist is not None),
                ("--model", args.model),
                ("--ransac", args.ransac),
            )
            if v
        ]
        verb = "needs" if len(used) == 1 else "need"
        raise UsageError(
            f"{' and '.join(used)} {verb} the camera matrix: pass --K KFILE "
            "(distortion and the RANSAC threshold are in pixels)"
        )
    cam = _camera(problem, args)
    X, x = problem["points3d"], problem["points2d"]
    try:
        if args.ransac:
            res, seconds = _timed(
                estimate_pose_ransac, X, x, cam, threshold_px=args.threshold, method=args.method
            )
        else:
            res, seconds = _timed(solve_pnp, X, x, camera=cam, method=args.method)
    except ValueError as exc:
        raise _library_error(exc, args.file) from None
    source = str(args.file)
    if args.ransac:
        status = res.certificate.status
        if args.json:
            print(reports.to_json(reports.ransac_dict(res, seconds, source)))
        else:
            print(reports.ransac_text(res, seconds, source, args.threshold))
        return _exit_code(status, res.R)
    rms = None
    if np.all(np.isfinite(res.R)):
        rms = float(np.sqrt(np.mean(np.sum((cam.project_world(X, res.R, res.t) - x) ** 2, axis=1))))
    if args.json:
        print(reports.to_json(reports.solve_dict(res, seconds, source, rms_px=rms)))
    else:
        print(reports.solve_text(res, seconds, source, rms_px=rms))
    return _exit_code(res.status, res.R)


_RIG_POSE = ("pose (world to camera, x_cam = R X + t):", "pose (rig from world, x_rig = R X + t):")


def _solve_rig(args) -> int:
    """``sospnp solve FILE --rig RIGFILE``: the certified rig pose (or LO-RANSAC over rays)."""
    from ..rig import Rig

    try:
        rig = Rig.from_dict(readers.read_json(args.rig, "--rig: a rig (JSON)"))
    except (ValueError, TypeError, KeyError) as exc:
        if isinstance(exc, UsageError):
            raise
        raise UsageError(f"--rig {args.rig}: {exc}") from None
    data = readers.read_json(args.file, "a rig problem (JSON)")
    if isinstance(data, dict) and "lines3d" in data:
        return _solve_rig_lines(rig, data, args)
    missing = [k for k in ("points3d", "points2d", "camera_index") if k not in data]
    if missing:
        raise UsageError(f"{args.file}: with --rig the JSON needs {missing}")
    try:
        X = np.asarray(data["points3d"], dtype=float)
        x = np.asarray(data["points2d"], dtype=float)
        k = np.asarray(data["camera_index"])
        if args.ransac:
            res, seconds = _timed(
                rig.ransac, X, x, k, threshold_px=args.threshold, method=args.method
            )
        else:
            res, seconds = _timed(rig.solve, X, x, k, method=args.method, gravity=args.gravity)
    except (ValueError, TypeError) as exc:
        raise _library_error(exc, args.file) from None
    source = str(args.file)
    if args.ransac:
        status = res.certificate.status
        text = (
            reports.to_json(reports.ransac_dict(res, seconds, source))
            if args.json
            else reports.ransac_text(res, seconds, source, args.threshold)
        )
    else:
        status = res.status
        rms = None
        if rig.observation_dim == 2 and np.all(np.isfinite(res.R)):
            rms = rig.reprojection_rms(X, x, k, res.R, res.t)
        text = (
            reports.to_json(reports.solve_dict(res, seconds, source, rms_px=rms))
            if args.json
            else reports.solve_text(res, seconds, source, rms_px=rms)
        )
    print(text.replace(*_RIG_POSE))
    return _exit_code(status, res.R)


def _rows(data: dict, key: str, shape: tuple, dtype: Any = float) -> np.ndarray:
    """data[key] as an array; absent or [] -> an empty array of `shape` (n = 0 or m = 0)."""
    v = data.get(key, [])
    if isinstance(v, list) and len(v) == 0:
        return np.zeros(shape, dtype=dtype)
    return np.asarray(v, dtype=dtype)


def _solve_rig_lines(rig: Any, data: dict, args: Any) -> int:
    """``sospnp solve FILE --rig RIGFILE`` for a JSON problem with lines: Rig.solve_pnpl
    (lines3d, lines2d, line_camera_index; points3d, points2d, camera_index optional)."""
    missing = [k for k in ("lines2d", "line_camera_index") if k not in data]
    if missing:
        raise UsageError(f"{args.file}: with --rig and lines3d the JSON needs {missing}")
    if args.ransac:
        raise UsageError(
            f"{args.file}: --ransac takes points only; a rig problem with lines is solved by "
            "the certified solve (sospnp.Rig.solve_pnpl)"
        )
    d = rig.observation_dim
    try:
        X, x = _rows(data, "points3d", (0, 3)), _rows(data, "points2d", (0, d))
        k = _rows(data, "camera_index", (0,), int)
        L, l2 = _rows(data, "lines3d", (0, 2, 3)), _rows(data, "lines2d", (0, 2, d))
        lk = _rows(data, "line_camera_index", (0,), int)
        res, seconds = _timed(
            rig.solve_pnpl, X, x, k, L, l2, lk, method=args.method, gravity=args.gravity
        )
    except (ValueError, TypeError) as exc:
        raise _library_error(exc, args.file) from None
    n, m = len(X), len(L)
    if args.json:
        out = reports.solve_dict(res, seconds, str(args.file))
        out["n_lines"], out["n_point_correspondences"] = m, n
        text = reports.to_json(out)
    else:
        text = reports.solve_text(res, seconds, str(args.file))
        head = f"sospnp: {args.file} ({res.n_points} points)"
        text = text.replace(head, f"sospnp: {args.file} ({n} points, {m} lines)", 1)
    print(text.replace(*_RIG_POSE))
    return _exit_code(res.status, res.R)


# ---- demo ------------------------------------------------------------------------------------


def _demo_real():
    """LO-RANSAC on the real SQPnP example shipped in sospnp/data (891 matches, outliers)."""
    from ..camera import Camera
    from ..robust import estimate_pose_ransac

    data = resources.files("sospnp") / "data"
    with (
        resources.as_file(data / "sqpnp_32D.txt") as f,
        resources.as_file(data / "sqpnp_K.txt") as k,
    ):
        problem = readers.load_problem(Path(f), Path(k))
    cam = Camera.from_K(problem["K"])
    return _timed(
        estimate_pose_ransac, problem["points3d"], problem["points2d"], cam, threshold_px=4.0
    )


def demo(args: Any) -> int:
    from .. import solve_pnp

    if args.plot is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print(
                "sospnp: error: --plot needs matplotlib, which is not installed; "
                'install it with: pip install "sospnp[plot]"',
                file=sys.stderr,
            )
            return EXIT_USAGE
        if not args.plot.parent.is_dir():
            raise UsageError(f"--plot {args.plot}: the folder {args.plot.parent} does not exist")
    data = resources.files("sospnp") / "data"
    with resources.as_file(data / "demo.txt") as f, resources.as_file(data / "demo_K.txt") as k:
        problem = readers.load_problem(Path(f), Path(k))
        truth = readers.demo_truth(Path(f))
        truth_text = readers.demo_truth_text(Path(f))
    if truth_text is not None:
        truth_text = "(the pose the pixels were simulated from): " + truth_text
    source = "demo 1/2, synthetic data with 0.5 px noise, sospnp/data/demo.txt"
    result, seconds = _timed(solve_pnp, **problem)
    rms = _reprojection_rms_px(problem, result.R, result.t)
    real, real_seconds = _demo_real()
    real_source = "demo 2/2, real matches with outliers (SQPnP robust example)"
    if args.json:  # one JSON document
        print(
            reports.to_json(
                {
                    "synthetic": reports.solve_dict(
                        result, seconds, source, rms_px=rms, truth=truth
                    ),
                    "real": reports.ransac_dict(real, real_seconds, real_source),
                }
            )
        )
    else:
        print(
            reports.solve_text(
                result, seconds, source, rms_px=rms, truth=truth, truth_text=truth_text
            )
        )
        print()
        print(reports.ransac_text(real, real_seconds, real_source, 4.0))
    if args.plot is None:
        return EXIT_OK
    from ..plot import plot_pose

    title = f"sospnp demo: {result.status} (gap {result.gap:.2g}, relative {result.rel_gap:.2g})"
    R_true = t_true = None
    if truth is not None:
        R_true, t_true = truth
        err = reports.rotation_error_deg(result.R, R_true)
        terr = float(np.linalg.norm(np.asarray(result.t) - t_true))
        title += f"\nvs ground truth: rotation error {err:.3f} deg, |t - t_true| = {terr:.3g}"
    try:
        plot_pose(
            problem["points3d"],
            result,
            args.plot,
            R_true=R_true,
            t_true=t_true,
            title=title,
            points2d=problem["points2d"],
            K=problem["K"],
        )
    except ImportError as exc:
        print(
            f"sospnp: error: --plot needs a working matplotlib ({exc}); "
            'install it with: pip install "sospnp[plot]"',
            file=sys.stderr,
        )
        return EXIT_USAGE
    print(f"sospnp: wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    return EXIT_OK


# ---- batch -----------------------------------------------------------------------------------


def batch(args: Any) -> int:
    from .. import batch as batch_module

    out = args.output
    for path in (args.input, out):  # both checked before anything is solved
        if path.suffix.lower() not in readers.BATCH_SUFFIXES:
            raise UsageError(f"{path}: expected a .npz or .parquet file")
    if out.suffix.lower() != ".npz":
        readers.import_io(out)
    check_output(out, [args.input, args.K], args.force)
    data = readers.read_batch(args.input, args.K)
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
    kw = {"method": args.method, "num_threads": args.threads}
    try:
        for a in range(0, max(m, 1), args.chunk):
            b = min(m, a + args.chunk)
            lo, hi = offsets[a], offsets[b]
            o = offsets[a : b + 1] - lo
            if "bearings" in data:
                res = batch_module.solve_pnp_batch(
                    data["points3d"][lo:hi], offsets=o, bearings=data["bearings"][lo:hi], **kw
                )
            else:
                assert K is not None  # pixels come with K (readers.read_batch)
                Kc = K[a:b] if per_problem_K else K
                res = batch_module.solve_pnp_batch(
                    data["points3d"][lo:hi], data["points2d"][lo:hi], o, Kc, **kw
                )
            parts.append(res)
            if bar is not None:
                bar.update(b - a)
    except ValueError as exc:  # a bad K in the file, ...
        raise _library_error(exc, args.input) from None
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    res = batch_module.BatchResult.concatenate(parts)
    if out.suffix.lower() == ".npz":
        # status as its name, like the Parquet column (and sospnp.STATUS_NAMES); plain unicode,
        # so np.load needs no pickle
        fields = {f: getattr(res, f) for f in batch_module.BatchResult.__dataclass_fields__}
        fields["status"] = np.array(batch_module.STATUS_NAMES)[res.status]
        write_atomic(out, lambda f: np.savez(f, problem=data["ids"], **fields))
    else:
        frame = res.to_frame(data["ids"])

        def parquet(f):
            buf = io.BytesIO()  # pyarrow writes to a file object; the bytes then go to f
            frame.to_parquet(buf, index=False)
            f.write(buf.getvalue())

        write_atomic(out, parquet)
    print(reports.batch_summary(m, seconds, res.status_counts()))
    return EXIT_OK


# ---- bench -----------------------------------------------------------------------------------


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
BENCH_MODULES = {
    "scipy": "scipy",
    "cv2": "opencv-python-headless",
    "poselib": "poselib",
    "sdpap": "sdpa-python",
    "cvxpy": "cvxpy",
    "matplotlib": "matplotlib",
}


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


def bench(args: Any) -> int:
    report = _find_report(args.repo)
    if report is None:
        where = (
            f"in {args.repo}"
            if args.repo is not None
            else ("from the current directory or the package's install source")
        )
        raise UsageError(
            f"bench/report.py not found {where}. The benchmarks live in the "
            "source repository, not in the installed package: run this command "
            "inside a checkout of sospnp, or pass --repo PATH_TO_CHECKOUT."
        )
    missing = _missing_bench_modules()
    if missing:
        raise UsageError(
            "the benchmarks need the test extra (their peers and oracles), "
            f"missing: {', '.join(missing)}. Install it from the checkout with: "
            'python -m pip install ".[test]"   (or: pip install "sospnp[test]")'
        )
    cmd = [sys.executable, str(report), "--full" if args.full else "--quick"]
    if args.out is not None:
        cmd += ["--out", str(args.out)]
    env = dict(os.environ, SOSPNP_BENCH_COMMAND="sospnp bench " + " ".join(cmd[2:]))
    return subprocess.run(cmd, env=env, check=False).returncode
