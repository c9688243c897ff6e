#!/usr/bin/env python
"""Algorithm 2 (slices): Table 1 of Keren, Osadchy, Shahar (Sensors 2023) reproduced, and timings.

    python bench/bench_slices.py             # 10,000 instances (~5-10 min on 2 cores)
    python bench/bench_slices.py --quick     # 200 instances, fewer timing repeats (< 1 min)
    python bench/bench_slices.py --write     # also write bench/results/slices.md

Accuracy (Table 1). The paper: "10,000 instances of real PnP data" (the NPnP data of its ref.
[5], not available here), average and maximum relative error of the slices minimum against the
global minimum, at 50, 100, 200, 400 slices. Here: seeded synthetic instances in our standard
setting -- n = 10 points uniform in the camera-frame box [-2,2]x[-2,2]x[4,8], f = 800, principal
point (320, 240), uniform random rotation, translation ~ N(0, I), 1 px Gaussian pixel noise,
bearings from the noisy pixels. Per instance:

* global_min = ``solve_pnp(..., method="relaxation").cost``, used only when ``certified``
  (uncertified instances are skipped and counted);
* for N in 50, 100, 200, 400: ``solve_pnp(..., method="slices", n_slices=N, num_threads=1)``;
  the raw slices minimum is ``slice_bound`` (best p4 value at a slice minimiser, before the
  Newton polish on S^3); relative error = (slice_bound - global_min) / global_min.

How slices are counted: N = n_slices = SDPs solved (6x6, one per great 2-sphere), on sospnp's
angle grid th_k = k pi / N, k = 0..N-1 (src/sos/slices.h): the slices {q = (s0, s1, cos th s2,
sin th s2)} cover both of the paper's families (q3 = beta q2 for |th| <= pi/4, q2 = beta q3 for
the rest) once each; covering radius pi / (2N). The grids for 50, 100, 200, 400 are nested, so
the error can only fall with N. The paper's own grid (betas in [-1, 1] per family) has covering
radius ~2/N; its text does not say whether "number of slices" counts both families.

Timing. ``method="slices"`` with 100 slices, Python call, on ``num_threads`` = 1 and 2:
median (mean) microseconds per solve over repeats of several instances, after warm-up,
time.perf_counter_ns around each call, garbage collector off; interior-point iterations per
slice from ``slice_iterations``. Warm vs cold start has no Python switch: the C++ test binary
``build/cpp/test_slices`` (built here with CMake + Ninja unless --no-cpp) prints per-sweep
times for both, and its lines are quoted.
"""

from __future__ import annotations

import argparse
import datetime
import multiprocessing as mp
import os
import platform
import re
import shlex
import subprocess
import sys
import time

import numpy as np
import sospnp

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results", "slices.md")
sys.path.insert(0, HERE)

import common  # noqa: E402

F, CX, CY, K_MAT = common.F, common.CX, common.CY, common.K_MAT
N_POINTS = 10
NOISE_PX = 1.0
SLICES = (50, 100, 200, 400)
# Table 1 of the paper: slices -> (average, maximum) relative error
PAPER = {
    50: (0.0014, 0.0022),
    100: (0.00023, 0.00033),
    200: (0.000061, 0.00012),
    400: (0.000017, 0.000028),
}


# --------------------------------------------------------------------------------------------
# Instances
# --------------------------------------------------------------------------------------------


def make_instance(seed: int, index: int, n: int = N_POINTS, noise_px: float = NOISE_PX):
    """(points3d, bearings) of instance ``index``: the standard synthetic setting."""
    return common.slices_instance(seed, index, n, noise_px)


# --------------------------------------------------------------------------------------------
# Accuracy (Table 1)
# --------------------------------------------------------------------------------------------


def accuracy_one(args):
    """Per instance: (certified, global_min, [rel_err per N], [status per N], [polished ok],
    [slice iterations per N])."""
    seed, index = args
    X, U = make_instance(seed, index)
    rel = sospnp.solve_pnp(X, bearings=U, method="relaxation")
    if not rel.certified:
        return (False, float(rel.cost), str(rel.status), None, None, None, None)
    gmin = float(rel.cost)
    scale = float(rel.cost_scale)
    errs, stats, polished, iters = [], [], [], []
    for N in SLICES:
        r = sospnp.solve_pnp(X, bearings=U, method="slices", n_slices=N, num_threads=1)
        errs.append(((float(r.slice_bound) - gmin) / gmin, (float(r.slice_bound) - gmin) / scale))
        stats.append(str(r.status))
        polished.append(abs(float(r.cost) - gmin) <= 1e-9 * gmin)
        iters.append(int(r.slice_iterations))
    return (True, gmin / scale, "certified", errs, stats, polished, iters)


def run_accuracy(n_instances: int, seed: int, procs: int):
    jobs = [(seed, i) for i in range(n_instances)]
    t0 = time.perf_counter()
    if procs > 1:
        ctx = mp.get_context("fork")
        with ctx.Pool(procs) as pool:
            out = list(pool.imap(accuracy_one, jobs, chunksize=50))
    else:
        out = [accuracy_one(j) for j in jobs]
    wall = time.perf_counter() - t0
    kept = [o for o in out if o[0]]
    skipped = {}
    for o in out:
        if not o[0]:
            skipped[o[2]] = skipped.get(o[2], 0) + 1
    EE = np.array([o[3] for o in kept])  # (m, 4, 2)
    E, EN = EE[:, :, 0], EE[:, :, 1]
    min_over_scale = np.array([o[1] for o in kept])
    S = [o[4] for o in kept]
    Pz = np.array([o[5] for o in kept])
    It = np.array([o[6] for o in kept])
    return {
        "n_instances": n_instances,
        "n_kept": len(kept),
        "skipped": skipped,
        "errors": E,
        "errors_scaled": EN,
        "min_over_scale": min_over_scale,
        "statuses": S,
        "polished_ok": Pz,
        "iterations": It,
        "wall_s": wall,
    }


def verdict(ours: float, paper: float) -> str:
    if ours <= paper:
        return f"ours lower ({paper / max(ours, 1e-300):.2g}x)"
    if ours <= 2 * paper:
        return f"comparable ({ours / paper:.2f}x paper)"
    return f"ours higher ({ours / paper:.2g}x)"


def accuracy_tables(acc) -> list[str]:
    E = acc["errors"]
    lines = []
    lines.append(
        "| slices N | ours: average | ours: maximum | paper: average | paper: maximum | "
        "verdict (average) | verdict (maximum) | ours avg / previous N | paper avg / previous N |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|")
    prev_o = prev_p = None
    for j, N in enumerate(SLICES):
        avg, mx = float(E[:, j].mean()), float(E[:, j].max())
        pa, pm = PAPER[N]
        ro = "" if prev_o is None else f"{avg / prev_o:.3f}"
        rp = "" if prev_p is None else f"{pa / prev_p:.3f}"
        lines.append(
            f"| {N} | {avg:.2g} | {mx:.2g} | {pa:g} | {pm:g} | {verdict(avg, pa)} | "
            f"{verdict(mx, pm)} | {ro} | {rp} |"
        )
        prev_o, prev_p = avg, pa
    lines.append("")
    lines.append(
        "Relative error = (slice_bound - global_min) / global_min; slice_bound is the raw "
        "slices minimum (before polish). O(1/N^2) predicts 0.25 per doubling of N (docs/slices.md)."
    )
    lines.append("")
    EN = acc["errors_scaled"]
    mos = acc["min_over_scale"]
    lines.append(
        "Scale-free view: the same excess divided by cost_scale (the mean of Eq. (1) over all "
        "rotations, i.e. the cost of a random pose) instead of by the minimum. With 1 px noise "
        "the minimum is tiny next to that scale "
        f"(global_min / cost_scale: median {np.median(mos):.2g}, "
        f"range {mos.min():.2g} .. {mos.max():.2g}), and the relative error above is this "
        "normalised excess times cost_scale / global_min."
    )
    lines.append("")
    lines.append(
        "| slices N | average (excess / cost_scale) | maximum | average / previous N | "
        "4 r^2 = pi^2 / N^2 (the docs/slices.md factor) |"
    )
    lines.append("|---|---|---|---|---|")
    prev = None
    for j, N in enumerate(SLICES):
        a = float(EN[:, j].mean())
        lines.append(
            f"| {N} | {a:.2g} | {float(EN[:, j].max()):.2g} | "
            f"{'' if prev is None else f'{a / prev:.3f}'} | {np.pi**2 / N**2:.2g} |"
        )
        prev = a
    lines.append("")
    # checks
    lines.append(
        "| slices N | median error | min error (>= 0: one-sided) | error < 0 | "
        "status != upper_bound | polished cost = global min | iterations per slice |"
    )
    lines.append("|---|---|---|---|---|---|---|")
    for j, N in enumerate(SLICES):
        e = E[:, j]
        bad_status = sum(1 for s in acc["statuses"] if s[j] != "upper_bound")
        neg = int(np.sum(e < -1e-12))
        lines.append(
            f"| {N} | {np.median(e):.2g} | {e.min():.2g} | {neg} | {bad_status} | "
            f"{int(acc['polished_ok'][:, j].sum())}/{len(e)} | "
            f"{acc['iterations'][:, j].mean() / N:.2f} |"
        )
    lines.append("")
    sk = ", ".join(f"{k}: {v}" for k, v in sorted(acc["skipped"].items())) or "none"
    lines.append(
        f"Instances: {acc['n_instances']}, certified by method='relaxation' and used: "
        f"{acc['n_kept']}; skipped (not certified): {sk}. 'error < 0' counts errors below "
        f"-1e-12 (the slices value below the certified minimum: never expected). Wall time "
        f"{acc['wall_s']:.0f} s."
    )
    return lines


# --------------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------------


def time_calls(fn, repeats: int) -> list[float]:
    """Microseconds per call after one warm-up call (common.time_calls)."""
    fn()  # warm-up
    return [ns / 1e3 for ns in common.time_calls(fn, repeats)]


def run_timing(n_inst: int, repeats: int, seed: int):
    insts = [make_instance(seed + 1, i) for i in range(n_inst)]
    rows = {}
    for label, kw in [
        ("relaxation (Algorithm 1), for reference", {"method": "relaxation"}),
        ("slices, 100 slices, 1 thread", {"method": "slices", "n_slices": 100, "num_threads": 1}),
        ("slices, 100 slices, 2 threads", {"method": "slices", "n_slices": 100, "num_threads": 2}),
    ]:
        ts, its = [], []
        # interleave instances so that machine-load drift spreads over all of them
        for X, U in insts:
            ts += time_calls(lambda X=X, U=U, kw=kw: sospnp.solve_pnp(X, bearings=U, **kw), repeats)
            r = sospnp.solve_pnp(X, bearings=U, **kw)
            its.append(r.slice_iterations / kw["n_slices"] if "n_slices" in kw else r.iterations)
        # per instance, the best of its repeats (other jobs on a shared machine only add time),
        # then the median over instances
        best = np.asarray(ts).reshape(len(insts), -1).min(axis=1)
        rows[label] = (
            float(np.median(ts)),
            float(np.mean(ts)),
            float(np.median(best)),
            float(np.mean(its)),
        )
    return rows


def timing_tables(rows) -> list[str]:
    lines = [
        "| solve | median us | mean us | best-of-repeats us (median over instances) | "
        "interior-point iterations (per slice for slices) |",
        "|---|---|---|---|---|",
    ]
    for label, (med, mean, best, it) in rows.items():
        lines.append(f"| {label} | {med:,.0f} | {mean:,.0f} | {best:,.0f} | {it:.2f} |")
    t1, _, b1, _ = rows["slices, 100 slices, 1 thread"]
    t2, _, b2, _ = rows["slices, 100 slices, 2 threads"]
    lines.append("")
    lines.append(
        f"Speed-up 1 -> 2 threads: {t1 / t2:.2f}x (medians), {b1 / b2:.2f}x (best of repeats); "
        f"per slice (1 thread): {t1 / 100:.2f} us (median), {b1 / 100:.2f} us (best)."
    )
    return lines


def run_cpp(build: bool):
    """Build (incremental) and run build/cpp/test_slices; return (lines, note)."""
    bdir = os.path.join(ROOT, "build", "cpp")
    exe = os.path.join(bdir, "test_slices")
    note = ""
    if build:
        cmds = [
            ["cmake", "-S", ROOT, "-B", bdir, "-DSOSPNP_BUILD_TESTS=ON", "-G", "Ninja"],
            ["cmake", "--build", bdir, "--target", "test_slices"],
        ]
        for c in cmds:
            p = subprocess.run(c, capture_output=True, text=True, check=False)
            if p.returncode != 0:
                note = f"build failed ({' '.join(c)}): {p.stderr.strip()[-300:]}"
                break
    if not os.path.exists(exe):
        return [], note or "build/cpp/test_slices not found (run without --no-cpp)"
    p = subprocess.run([exe], capture_output=True, text=True, check=False)
    lines = [
        ln
        for ln in p.stdout.splitlines()
        if "us per sweep" in ln or "passed" in ln or "warm vs cold" in ln
    ]
    if p.returncode != 0:
        note += f" test_slices exited with {p.returncode}"
    return lines, note.strip()


def cpp_table(lines) -> list[str]:
    pat = re.compile(
        r"n=(\d+), (\d+) slices \((\w+) grid\), (\d+) threads?, (\w+) start: "
        r"([\d.]+) us per sweep, ([\d.]+) iterations per slice"
    )
    rows = {}
    for ln in lines:
        m = pat.search(ln)
        if m:
            _, _N, grid, th, ws, us, it = m.groups()
            rows[(grid, int(th), ws)] = (float(us), float(it))
    if not rows:
        return []
    out = [
        (
            "| grid | threads | cold us/sweep | cold it/slice | warm us/sweep | warm it/slice | "
            "warm/cold time | warm/cold iterations | certify-first us/sweep | "
            "certify-first it/slice |"
        ),
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for grid in ("angle", "beta"):
        for th in (1, 2):
            c, w = rows.get((grid, th, "cold")), rows.get((grid, th, "warm"))
            f = rows.get((grid, th, "certify"))
            if not c or not w:
                continue
            fc = f"{f[0]:,.0f} | {f[1]:.2f}" if f else "n/a | n/a"
            out.append(
                f"| {grid} | {th} | {c[0]:,.0f} | {c[1]:.2f} | {w[0]:,.0f} | {w[1]:.2f} | "
                f"{w[0] / c[0]:.2f} | {w[1] / c[1]:.2f} | {fc} |"
            )
    return out


# --------------------------------------------------------------------------------------------


def machine() -> str:
    cpu = common.cpu_model()
    return (
        f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"sospnp {sospnp.__version__}"
    )


loadavg = common.loadavg


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="200 instances, few timing repeats")
    ap.add_argument("--write", action="store_true", help="write bench/results/slices.md")
    ap.add_argument(
        "--instances", type=int, default=None, help="accuracy instances (default 10000)"
    )
    ap.add_argument("--procs", type=int, default=2, help="processes for the accuracy run")
    ap.add_argument("--seed", type=int, default=2023)
    ap.add_argument("--no-cpp", action="store_true", help="do not build/run build/cpp/test_slices")
    args = ap.parse_args(argv)
    n_inst = args.instances or (200 if args.quick else 10_000)
    t_start = time.perf_counter()
    load0 = loadavg()

    print(f"machine: {machine()}; load average {load0}", flush=True)
    print(f"accuracy: {n_inst} instances, {args.procs} processes ...", flush=True)
    acc = run_accuracy(n_inst, args.seed, args.procs)
    acc_lines = accuracy_tables(acc)
    print("\n".join(acc_lines), flush=True)

    print("\ntiming ...", flush=True)
    rows = run_timing(3 if args.quick else 8, 5 if args.quick else 30, args.seed)
    tim_lines = timing_tables(rows)
    print("\n".join(tim_lines), flush=True)

    cpp_lines, cpp_note = ([], "skipped (--no-cpp)") if args.no_cpp else run_cpp(build=True)
    cpp_tab = cpp_table(cpp_lines)
    print("\nC++ test_slices (warm vs cold start):")
    print("\n".join(cpp_tab or cpp_lines) or "n/a", cpp_note, flush=True)
    total = time.perf_counter() - t_start
    load1 = loadavg()
    print(f"\ntotal {total:.0f} s; load average at end {load1}")

    if args.write:
        cmd = "python bench/bench_slices.py " + " ".join(
            shlex.quote(a) for a in (argv or sys.argv[1:])
        )
        ncpu = os.cpu_count() or 1
        busy = (
            max(float(load0.split(" / ")[0]), float(load1.split(" / ")[0]))
            if "?" not in load0 + load1
            else 0
        )
        overload = (
            f"\n**Machine load:** the 1-minute load average reached {busy:.1f} on {ncpu} "
            "CPUs during this run (other jobs were running): timings are noisy and "
            "likely pessimistic, the 2-thread speed-up especially.\n"
            if busy > 0.75 * ncpu
            else ""
        )
        doc = [
            "# Algorithm 2 (slices): Table 1 reproduced, and timings",
            "",
            (
                f"Generated by `{cmd.strip()}` "
                f"on {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')} (total {total:.0f} s)."
            ),
            "",
            f"Machine: {machine()}. Load average (1/5/15 min) at start {load0}, at end {load1}.",
            overload,
            "## Table 1: relative error of the slices minimum",
            "",
            (
                f"Data: {n_inst} seeded synthetic instances (seed {args.seed}), "
                f"n = {N_POINTS} points uniform in the camera-frame box [-2,2]x[-2,2]x[4,8], "
                "f = 800, principal point (320, 240), uniform random rotation, translation "
                f"~ N(0, I), {NOISE_PX:g} px Gaussian pixel noise. The paper used 10,000 "
                "instances of real PnP data (the NPnP data set of its ref. [5]), not available "
                "here, so the comparison is of orders of magnitude and rates, not of digits. "
                "global_min = cost of method='relaxation' when certified."
            ),
            "",
            (
                "Slice count: N = n_slices = 6x6 SDPs solved, "
                "angle grid th_k = k pi / N (src/sos/slices.h), "
                "which covers both of the paper's families (q3 = beta q2 and q2 = beta q3) "
                "once each, covering radius pi / (2N); the grids for 50..400 are nested. The "
                "paper's beta grid has covering radius about 2/N, and its text does not say "
                "whether its count includes both families."
            ),
            "",
            *acc_lines,
            "",
            "## Time per solve, 100 slices",
            "",
            (
                "Python call `sospnp.solve_pnp(X, bearings=U, method='slices', n_slices=100, "
                "num_threads=k)`, n = 10, same synthetic setting; median (mean) over "
                f"{3 if args.quick else 8} instances x {5 if args.quick else 30} repeats after "
                "warm-up, time.perf_counter_ns, gc off; and the median over the instances of each "
                "instance's best repeat (the least disturbed by other jobs on a shared machine)."
            ),
            "",
            *tim_lines,
            "",
            "## Warm vs cold start (C++ `build/cpp/test_slices`)",
            "",
            (
                "There is no Python switch for a cold start; the C++ test binary times one n = 10 "
                "instance (1 px noise), 100 slices, the best of 5 batches of 20 sweeps, interior-"
                "point method only, cold start vs warm start (4 chains of consecutive slices, 25 "
                "each at N = 100, the first of each chain cold), and the default certify-first "
                "path (src/sos/slices.h), both grids, 1 and 2 threads:"
            ),
            "",
            *(cpp_tab or ["n/a"]),
            "",
            *(["Raw lines:", "", "```", *cpp_lines, "```"] if cpp_lines else []),
            *([f"Note: {cpp_note}"] if cpp_note else []),
            "",
        ]
        os.makedirs(os.path.dirname(RESULTS), exist_ok=True)
        with open(RESULTS, "w") as f:
            f.write("\n".join(doc))
        print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
