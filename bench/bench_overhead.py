#!/usr/bin/env python
"""The Python call's overhead: sospnp.solve_pnp against the same solve in a C++ loop.

    python bench/bench_overhead.py                  # print the table (~1 min)
    python bench/bench_overhead.py --quick          # fewer repeats (~15 s)
    python bench/bench_overhead.py --write          # also write bench/results/python_overhead.md
    python bench/bench_overhead.py --before DIR     # also time the package found in DIR (a
                                                    # PYTHONPATH entry) in a subprocess
    python bench/bench_overhead.py --before DIR --before-label "4c233ff"  # says what DIR is

Instances: bench_core's scene (``common.core_instance``: camera-frame points uniform in
[-2,2]x[-2,2]x[4,8], f = 800, principal point (320, 240), 1 px noise), n = 10, 100, 1000, two
instances per n, method "auto" (all certified in closed form; n = 10, 50, 100, 1000). Rows, per
call, median of
``time.perf_counter_ns`` around each call (garbage collector off), calls interleaved round by
round so that load on the machine hits every row alike:

* ``solve_pnp(X, x, K)``: the public call, pixels and a pinhole K, result object included;
* ``solve_pnp(X, bearings=U)``: the public call from bearings;
* ``solve_pnp(X, x, camera=cam)``: the public call through a ``Camera`` (``Camera.from_K(K)``);
* ``_core.solve(...)``: the binding alone, arguments already converted (no Python layer);
* ``C++ loop (pixels)`` / ``C++ loop (bearings)``: ``_bench.bench_solve_loop``, the same C++ work
  (unprojection through ``Camera::to_bearings`` and ``solve_pnp``) in a native loop: no
  Python, no conversion, no result object. Its rows are the mean over each batch of calls.
* ``cv2.solvePnP(SQPNP)``: OpenCV's SQPnP on the same pixels and K;
* ``solve_pnp(X, x, K) + .R .t``: the public call and a read of ``R`` and ``t`` (what a caller
  does with the result: each read makes a numpy array);
* ``estimate_pose_ransac(X, x, K)``: LO-RANSAC (no outliers, 4 px), the public call;
  ``_core.ransac(X, x, cam)``: the same through the binding alone (a prebuilt ``CameraNative``,
  arguments converted); their difference is the Python layer of the RANSAC call.

Overhead = public call - C++ loop on the same input.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import common  # noqa: E402

SIZES = (10, 50, 100, 1000)
OUT = common.RESULTS / "python_overhead.md"


def _rows(sospnp, inst, K):
    """name -> zero-argument callable; one solve each."""
    X, x, U = inst.points3d, inst.points2d, inst.bearings
    core = sospnp._core
    rows = {
        "solve_pnp(X, x, K)": lambda: sospnp.solve_pnp(X, x, K),
        "solve_pnp(X, bearings=U)": lambda: sospnp.solve_pnp(X, bearings=U),
    }
    cam = sospnp.Camera.from_K(K)
    opts = sospnp.SolveOptions()._native
    rows["solve_pnp(X, x, camera=cam)"] = lambda: sospnp.solve_pnp(X, x, camera=cam)
    if hasattr(core, "solve"):  # this tree: one binding for every input
        rows["_core.solve(X, x, K)"] = lambda: core.solve(X, x, K, None, opts)
    elif hasattr(core, "solve_pixels"):  # before: one binding per input kind
        rows["_core.solve(X, x, K)"] = lambda: core.solve_pixels(X, x, K, None, "auto")
    cv2 = common.load_cv2()
    if cv2 is not None:
        rows["cv2.solvePnP(SQPNP)"] = lambda: cv2.solvePnP(X, x, K, None, flags=cv2.SOLVEPNP_SQPNP)

    def solve_read():
        r = sospnp.solve_pnp(X, x, K)
        return r.R, r.t

    rows["solve_pnp(X, x, K) + .R .t"] = solve_read
    rows["estimate_pose_ransac(X, x, K)"] = lambda: sospnp.estimate_pose_ransac(X, x, K)
    nat = cam._native
    rows["_core.ransac(X, x, cam)"] = lambda: core.ransac(
        X, x, nat, 4.0, 0.9999, 10000, 0, opts, False, "none", 1.0, 0
    )
    return rows


def _loops(sospnp, inst, K):
    """C++-loop rows: name -> callable(repeats) -> seconds per solve."""
    X, x, U = inst.points3d, inst.points2d, inst.bearings
    f = sospnp._bench.bench_solve_loop
    loops = {"C++ loop (bearings)": lambda r: f(X, U, r, "image", "auto", True)}
    try:
        f(X, x, 1, "image", "auto", True, K)
        loops["C++ loop (pixels)"] = lambda r: f(X, x, r, "image", "auto", True, K)
    except TypeError:  # a build without the pixel loop
        pass
    return loops


def measure(quick: bool) -> dict:
    import sospnp
    import sospnp._bench  # noqa: F401  (the native timing loops: not imported by the package)

    rng = np.random.default_rng(20261218)
    K = common.K_MAT.copy()
    rounds, per_round = (20, 10) if quick else (60, 20)
    out = {"sizes": {}, "version": sospnp.__version__}
    for n in SIZES:
        samples: dict[str, list] = {}
        for _ in range(2):
            inst = common.core_instance(n, rng)
            rows, loops = _rows(sospnp, inst, K), _loops(sospnp, inst, K)
            reps = max(1, per_round // (1 + n // 200))
            for fn in rows.values():
                for _ in range(3):
                    fn()
            for _ in range(rounds):
                for name, fn in rows.items():
                    samples.setdefault(name, []).extend(common.time_calls(fn, reps))
                for name, loop in loops.items():
                    samples.setdefault(name, []).append(loop(reps) * 1e9)
        out["sizes"][str(n)] = {k: float(np.median(v)) / 1e3 for k, v in samples.items()}
    return out


def table(res: dict, before: dict | None) -> str:
    names = list(res["sizes"][str(SIZES[0])])
    if before is not None:
        names += [k for k in before["sizes"][str(SIZES[0])] if k not in names]
    head = "| call |" + "".join(f" n = {n} |" for n in SIZES)
    lines = [head, "|---|" + "---:|" * len(SIZES)]

    def add(label, d):
        for name in names:
            cells = []
            for n in SIZES:
                v = d["sizes"][str(n)].get(name)
                cells.append("n/a" if v is None else common.fmt_us(v))
            if any(c != "n/a" for c in cells):
                lines.append(f"| {label}{name} |" + "".join(f" {c} |" for c in cells))

    add("", res)
    if before is not None:
        add("before: ", before)
    lines.append("")
    lines.append(
        "Overhead of the public call over the C++ loop on the same input, and the public "
        "call as a multiple of SQPnP, median microseconds:"
    )
    lines.append("")
    lines.append("| | " + " | ".join(f"n = {n}" for n in SIZES) + " |")
    lines.append("|---|" + "---:|" * len(SIZES))
    for label, d in (("", res), ("before: ", before)):
        if d is None:
            continue
        for call, loop in (
            ("solve_pnp(X, x, K)", "C++ loop (pixels)"),
            ("solve_pnp(X, bearings=U)", "C++ loop (bearings)"),
        ):
            cells = []
            for n in SIZES:
                s = d["sizes"][str(n)]
                ref = s.get(
                    loop, s.get("C++ loop (bearings)") if loop.endswith("(pixels)") else None
                )
                if call not in s or ref is None:
                    cells.append("n/a")
                    continue
                cells.append(f"{s[call] - ref:+.2f}")
            tag = "" if loop in d["sizes"][str(SIZES[0])] else " (vs the bearings loop)"
            lines.append(f"| {label}{call} - {loop}{tag} |" + "".join(f" {c} |" for c in cells))
        for call, base in (
            ("solve_pnp(X, x, K) + .R .t", "C++ loop (pixels)"),
            ("estimate_pose_ransac(X, x, K)", "_core.ransac(X, x, cam)"),
        ):
            cells = []
            for n in SIZES:
                s = d["sizes"][str(n)]
                cells.append(
                    "n/a" if call not in s or base not in s else f"{s[call] - s[base]:+.2f}"
                )
            lines.append(f"| {label}{call} - {base} |" + "".join(f" {c} |" for c in cells))
        for call in ("solve_pnp(X, x, K)", "solve_pnp(X, bearings=U)"):
            cells = []
            for n in SIZES:
                s = d["sizes"][str(n)]
                sq = s.get("cv2.solvePnP(SQPNP)")
                cells.append("n/a" if sq is None or call not in s else f"{s[call] / sq:.2f}x")
            lines.append(f"| {label}{call} / SQPnP |" + "".join(f" {c} |" for c in cells))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--json", action="store_true", help="print raw medians as JSON only")
    ap.add_argument("--before", type=Path, help="PYTHONPATH entry of a package to compare")
    ap.add_argument(
        "--before-label",
        default="the build before the single dispatch",
        help="what the --before package is (for the header of --write)",
    )
    args = ap.parse_args(argv)
    before = None
    t0 = time.time()
    load0 = common.loadavg()
    if args.json:
        print(json.dumps(measure(args.quick)))
        return 0
    if args.before is not None:
        # the two packages alternately, each twice, in subprocesses (load drifts hit both);
        # each row: the mean of its two medians
        cmd = [sys.executable, __file__, "--json"] + (["--quick"] if args.quick else [])
        envs = {"before": dict(os.environ, PYTHONPATH=str(args.before)), "this": dict(os.environ)}
        runs: dict[str, list] = {"before": [], "this": []}
        for _ in range(2):
            for key, env in envs.items():
                out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
                runs[key].append(json.loads(out.stdout))

        def merged(rs):
            m = {"version": rs[0]["version"], "sizes": {}}
            for n in rs[0]["sizes"]:
                m["sizes"][n] = {
                    k: float(np.mean([r["sizes"][n][k] for r in rs])) for k in rs[0]["sizes"][n]
                }
            return m

        before, res = merged(runs["before"]), merged(runs["this"])
    else:
        res = measure(args.quick)
    load1 = common.loadavg()
    text = table(res, before)
    print(text)
    print(f"({time.time() - t0:.0f} s)")
    if args.write:
        cmd = "python bench/bench_overhead.py" + (" --quick" if args.quick else "")
        if args.before is not None:
            cmd += f" --before DIR --before-label {args.before_label!r}"
        head = (
            f"# The Python call's overhead\n\n"
            f"`{cmd}` on {datetime.date.today()}, {platform.machine()}, "
            f"{os.cpu_count()} logical cores, Python {platform.python_version()}, "
            f"sospnp {res['version']}. Scene: bench_core's (`common.core_instance`), "
            "pinhole K (f = 800), method auto; median microseconds per call. "
            "See the docstring of bench/bench_overhead.py for the rows. "
            f"Load average (1 / 5 / 15 min) {load0} at the start, {load1} at the end "
            "(a shared machine).\n\n"
        )
        if before is not None:
            head += (
                f"Rows marked *before* time the package in DIR ({args.before_label}), "
                "and the other rows this package, each in two subprocess runs, the "
                "two packages alternately; each cell is the mean of its two runs' "
                "medians.\n\n"
            )
        OUT.write_text(head + text)
        print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
