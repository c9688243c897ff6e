"""The ``sospnp`` command-line tool (docs/cli.md: commands, flags, exit codes, file formats).

    sospnp solve FILE --K KFILE [--json]     solve one PnP problem from a file
    sospnp solve FILE --rig RIGFILE [--json] the pose of a multi-camera rig (JSON files)
    sospnp demo [--json] [--plot PNG]        solve the examples shipped with the package: 12
                                             synthetic points (certified, vs ground truth),
                                             then LO-RANSAC on 891 real matches with outliers
    sospnp batch IN OUT [--K KFILE] [--force] solve many problems (NPZ or Parquet in and out)
    sospnp bench [--quick|--full] [--out D]  run the benchmarks, write REPORT.md (source checkout,
                                             test extras; --quick, the default, takes < 2 min)
    sospnp --version

FILE is either whitespace-separated text with one correspondence ``X Y Z x y`` per line
(``#`` starts a comment), or JSON with ``points3d`` and ``points2d`` (and optionally ``K``), or
``points3d`` and ``bearings``. KFILE holds a 3x3 camera matrix (text, 3 rows). Without a camera
matrix the 2D points must be normalised image coordinates (K = identity): coordinates beyond
+-10 cannot be normalised ones (pixels), and ``solve`` refuses them, naming ``--K``; ``--dist``,
``--model`` and ``--ransac`` (a threshold in pixels) need ``--K`` too.

Exit codes: 0 done; 1 failed (an output could not be written, or ``solve`` found no pose: status
degenerate, invalid_input or numerical_error); 2 a wrong flag or input file (also: the output is
the input, or exists without ``--force``); 130 Ctrl-C; 141 stdout closed (``| head``). Errors
are one line ``sospnp: error: ...`` naming the file or flag, never a traceback.

The package: ``readers`` (input files), ``reports`` (text and strict JSON), ``writers`` (atomic
outputs), ``commands`` (one function per command), ``errors`` (exit codes); this module parses
the command line.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from pathlib import Path
from typing import Any

from .errors import EXIT_BROKEN_PIPE, EXIT_FAILURE, EXIT_INTERRUPTED, CliError, Failure, UsageError
from .readers import NORMALISED_LIMIT, demo_truth, load_problem
from .reports import rotation_error_deg

# Names kept from the one-module cli.py (tests and scripts import them).
_demo_truth = demo_truth
_rotation_error_deg = rotation_error_deg

__all__ = ["main", "load_problem", "NORMALISED_LIMIT", "CliError", "UsageError", "Failure"]

METHODS = ["auto", "relaxation", "slices", "lasserre"]

#: Distortion lengths the camera models take (sospnp.Camera): opencv k1,k2,p1,p2[,k3[,k4,k5,k6
#: [,s1,s2,s3,s4[,tx,ty]]]], fisheye k1..k4.
DIST_LENGTHS = (4, 5, 8, 12, 14)


def _int_at_least(text: str, minimum: int, expected: str, rule: str) -> int:
    """The integer `text`, at least `minimum`; else argparse's error, saying what was expected."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if v < minimum:
        raise argparse.ArgumentTypeError(f"must be {rule}, got {v}")
    return v


def _positive_int(text: str) -> int:
    return _int_at_least(text, 1, "a positive integer", ">= 1")


def _threads(text: str) -> int:
    return _int_at_least(text, 0, "an integer", ">= 0 (0: all cores)")


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of pixels, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def _dist(text: str) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers k1,k2,p1,p2[,...], got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"coefficients must be finite, got {text!r}")
    if len(values) not in DIST_LENGTHS:
        raise argparse.ArgumentTypeError(
            f"expected {', '.join(map(str, DIST_LENGTHS[:-1]))} or {DIST_LENGTHS[-1]} "
            f"coefficients (fisheye: 4), got {len(values)}"
        )
    return values


def _gravity(text: str) -> Any:
    """``WX,WY,WZ:CX,CY,CZ:W`` -> sospnp.GravityPrior (its values checked by the solve's rule)."""
    from ..gravity import GravityPrior

    parts = text.split(":")
    try:
        world, camera = ([float(v) for v in p.split(",")] for p in parts[:2])
        weight = float(parts[2])
        if len(parts) != 3 or len(world) != 3 or len(camera) != 3:
            raise ValueError
    except (ValueError, IndexError):
        raise argparse.ArgumentTypeError(
            f"expected WX,WY,WZ:CX,CY,CZ:W (gravity in the world frame, in the camera frame, "
            f"the weight), got {text!r}"
        ) from None
    return GravityPrior(world, camera, weight)


def _join_dist(argv: list[str]) -> list[str]:
    """``--dist -0.25,0.1`` -> ``--dist=-0.25,0.1`` (and ``--gravity``): argparse takes a value
    that starts with '-' and is not a single number for an option."""
    out, i = [], 0
    while i < len(argv):
        if (
            argv[i] in ("--dist", "--gravity")
            and i + 1 < len(argv)
            and re.match(r"-[\d.]", argv[i + 1])
        ):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="sospnp",
        description="Certified globally optimal PnP.",
        epilog="exit codes: 0 done, 1 failed (write failed, or solve found no pose), 2 wrong "
        "flag or input file, 130 Ctrl-C. See docs/cli.md.",
    )
    parser.add_argument("--version", action="version", version=f"sospnp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_solve(sub)
    _add_demo(sub)
    _add_batch(sub)
    _add_bench(sub)
    return parser


def _add_solve(sub: Any) -> None:
    about = (
        "Solve one PnP problem. Pixels need the camera matrix (--K): without it the "
        "2D points must be normalised image coordinates (K = identity), and "
        f"coordinates beyond +-{NORMALISED_LIMIT:g} (pixels) are refused. --dist, "
        "--model and --ransac need --K too. Exit code 1 when no pose is found "
        "(status degenerate, invalid_input or numerical_error)."
    )
    p_solve = sub.add_parser("solve", help="solve a PnP problem from a file", description=about)
    p_solve.add_argument(
        "file",
        type=Path,
        help="text 'X Y Z x y' per line, or JSON (points3d, points2d or bearings, K, weights; "
        "with lines: lines3d m x 2 x 3 and lines2d m x 2 x 2, docs/cli.md)",
    )
    p_solve.add_argument(
        "--K", type=Path, default=None, help="3x3 camera matrix file (text); needed for pixels"
    )
    p_solve.add_argument(
        "--json", action="store_true", help="print JSON (strict: NaN and infinities as null)"
    )
    p_solve.add_argument(
        "--method",
        default="auto",
        choices=METHODS,
        help="solver of sospnp.solve_pnp (default: auto)",
    )
    p_solve.add_argument(
        "--ransac", action="store_true", help="robust: LO-RANSAC (outliers; points and lines)"
    )
    p_solve.add_argument(
        "--threshold",
        type=_positive_float,
        default=4.0,
        help="RANSAC inlier threshold, px (> 0; default 4)",
    )
    p_solve.add_argument(
        "--model",
        default=None,
        choices=["pinhole", "opencv", "fisheye"],
        help="camera model with --K (default: opencv when --dist is given, "
        "else pinhole); fisheye takes --dist k1,k2,k3,k4",
    )
    p_solve.add_argument(
        "--dist",
        default=None,
        type=_dist,
        help="distortion, comma-separated: OpenCV k1,k2,p1,p2[,k3[,k4,k5,k6"
        "[,s1,s2,s3,s4[,tx,ty]]]] (4, 5, 8, 12 or 14 numbers), fisheye "
        "k1,k2,k3,k4; negative values too: --dist -0.25,0.1,0,0",
    )
    p_solve.add_argument(
        "--gravity",
        default=None,
        type=_gravity,
        metavar="WX,WY,WZ:CX,CY,CZ:W",
        help="a gravity prior (docs/gravity.md): the vertical in the world frame, the same "
        "direction measured in the camera frame (with --rig: in the rig frame), and the weight "
        "of W |R g_w - g_c|^2 (>= 0); certified solve only (points, or points and lines)",
    )
    p_solve.add_argument(
        "--rig",
        type=Path,
        default=None,
        metavar="RIGFILE",
        help="multi-camera rig (JSON): FILE is then JSON with points3d, "
        "points2d (pixels of each observation's camera) and camera_index; "
        "the pose printed is rig-from-world, x_rig = R X + t. RIGFILE: "
        '{"cameras": [{"model": "pinhole", "fx": 800, "fy": 800, "cx": 320, '
        '"cy": 240, "dist": [...], "cam_from_rig": {"R": 3x3 or "q": '
        '[w, x, y, z], "t": [x, y, z]}}, ...]} (x_cam = R x_rig + t, as '
        "pycolmap's and PoseLib's cam_from_rig); --ransac works with it",
    )


def _add_demo(sub: Any) -> None:
    p_demo = sub.add_parser("demo", help="solve the example shipped with the package")
    p_demo.add_argument("--json", action="store_true", help="print JSON")
    p_demo.add_argument(
        "--plot",
        type=Path,
        default=None,
        metavar="PNG",
        help="also draw the points and cameras (estimate, truth) to a PNG (needs matplotlib)",
    )


def _add_batch(sub: Any) -> None:
    about = (
        "Solve many problems. The output is written atomically (a temporary file, "
        "then renamed: a failed write keeps the previous file), under exactly the "
        "name given; it may not be the input, and an existing output needs --force."
    )
    p_batch = sub.add_parser(
        "batch", help="solve many problems: NPZ or Parquet in and out", description=about
    )
    p_batch.add_argument("input", type=Path)
    p_batch.add_argument("output", type=Path)
    p_batch.add_argument(
        "--K", type=Path, default=None, help="3x3 camera matrix shared by all problems"
    )
    p_batch.add_argument("--method", default="auto", choices=METHODS)
    p_batch.add_argument(
        "--threads", type=_threads, default=None, help="native threads (default or 0: all cores)"
    )
    p_batch.add_argument(
        "--chunk", type=_positive_int, default=20000, help="problems per native call (>= 1)"
    )
    p_batch.add_argument("--force", action="store_true", help="replace an existing output")
    p_batch.add_argument("--progress", action="store_true", help="progress bar even when not a tty")


def _add_bench(sub: Any) -> None:
    bench_help = (
        "run the benchmarks of a source checkout, write REPORT.md (needs the test "
        'extra: python -m pip install ".[test]")'
    )
    p_bench = sub.add_parser("bench", help=bench_help, description=bench_help + ".")
    mode = p_bench.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick", action="store_true", help="small settings (< 2 min), a smoke test (default)"
    )
    mode.add_argument(
        "--full",
        action="store_true",
        help="the benchmarks' defaults, the committed figures (about 18 min on 2 cores)",
    )
    p_bench.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: bench/results, or bench/results/quick)",
    )
    p_bench.add_argument("--repo", type=Path, default=None, help="the source checkout")


def main(argv: list[str] | None = None) -> int:
    """The ``sospnp`` command; returns the exit status (docs/cli.md, "Exit codes"). A closed
    pipe (``sospnp demo | head``) ends it quietly with status 141 (128 + SIGPIPE, as the shell
    reports for other tools); Ctrl-C with 130."""
    try:
        status = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except BrokenPipeError:
        # Python flushes stdout again at exit: point it at /dev/null so nothing else is printed.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print("sospnp: interrupted (nothing written)", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: list[str] | None) -> int:
    from . import commands

    argv = _join_dist(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)  # flag errors: argparse's message naming it, exit 2
    run = {
        "solve": commands.solve,
        "demo": commands.demo,
        "batch": commands.batch,
        "bench": commands.bench,
    }[args.command]
    try:
        return run(args)
    except (BrokenPipeError, KeyboardInterrupt):
        raise  # handled in main()
    except CliError as exc:
        print(f"sospnp: error: {exc}", file=sys.stderr)
        return exc.code
    except OSError as exc:  # e.g. a file that vanished between the checks and the read
        name = f"{exc.filename}: " if exc.filename else ""
        print(f"sospnp: error: {name}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAILURE
    except (ValueError, TypeError) as exc:  # the library's message names the argument
        print(f"sospnp: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as exc:  # a bug: one line, and the traceback on request
        if os.environ.get("SOSPNP_DEBUG"):
            raise
        print(
            f"sospnp: error: unexpected {type(exc).__name__}: {exc} (run with "
            "SOSPNP_DEBUG=1 for the traceback; please report it)",
            file=sys.stderr,
        )
        return EXIT_FAILURE
