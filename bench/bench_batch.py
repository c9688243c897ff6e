"""Throughput of many poses: sospnp.solve_pnp_batch (native threads) vs Python loops over
sospnp.solve_pnp and cv2.solvePnP(SQPNP); and peak memory of a large batch.

    python bench/bench_batch.py [--quick] [--write] [--memory-problems 1000000]

The memory run happens in a child process (resident set from /proc/self/statm, peak from
getrusage), so that the throughput runs do not pollute it.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import sospnp

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

K = common.K_MAT
make_batch = common.camera_frame_batch


def throughput(m, n, threads):
    X, x, off = make_batch(np.random.default_rng(1), m, n)
    sospnp.solve_pnp_batch(X[: 10 * n], x[: 10 * n], off[:11], K, num_threads=threads)  # warm-up
    t0 = time.perf_counter()
    res = sospnp.solve_pnp_batch(X, x, off, K, num_threads=threads)
    dt = time.perf_counter() - t0
    return res.certified.sum() / dt, res.certified.mean()


def loop_sospnp(m, n):
    X, x, off = make_batch(np.random.default_rng(2), m, n)
    t0 = time.perf_counter()
    ok = 0
    for i in range(m):
        ok += sospnp.solve_pnp(X[off[i] : off[i + 1]], x[off[i] : off[i + 1]], K).certified
    return ok / (time.perf_counter() - t0)


def loop_sqpnp(m, n):
    import cv2

    X, x, off = make_batch(np.random.default_rng(3), m, n)
    t0 = time.perf_counter()
    for i in range(m):
        cv2.solvePnP(
            X[off[i] : off[i + 1]], x[off[i] : off[i + 1]], K, None, flags=cv2.SOLVEPNP_SQPNP
        )
    return m / (time.perf_counter() - t0)


def current_rss_mib() -> float:
    """Resident set size now (Linux /proc), MiB; peak RSS from getrusage otherwise."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory_child(m):
    rss0 = current_rss_mib()
    # Inputs filled in chunks, so that no large temporary inflates the peak.
    n, chunk = 10, 10000
    X = np.empty((m * n, 3))
    x = np.empty((m * n, 2))
    off = np.arange(0, m * n + 1, n, dtype=np.int64)
    rng = np.random.default_rng(4)
    for s in range(0, m, chunk):
        k = min(chunk, m - s)
        Xc, xc, _ = make_batch(rng, k, n)
        X[s * n : (s + k) * n] = Xc
        x[s * n : (s + k) * n] = xc
    del Xc, xc
    rss_in = current_rss_mib()
    t0 = time.perf_counter()
    res = sospnp.solve_pnp_batch(X, x, off, K)
    dt = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rss1 = current_rss_mib()
    input_mb = (X.nbytes + x.nbytes + off.nbytes) / 2**20
    out_mb = sum(getattr(res, f).nbytes for f in res.__dataclass_fields__) / 2**20
    print(
        f"{m} {rss0:.1f} {rss_in:.1f} {rss1:.1f} {peak:.1f} {input_mb:.1f} {out_mb:.1f} {dt:.2f} "
        f"{res.certified.mean():.6f}"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--memory-problems", type=int, default=None)
    ap.add_argument("--memory-child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory_child:
        memory_child(args.memory_child)
        return 0
    m_batch = 2000 if args.quick else 20000
    m_loop = 300 if args.quick else 3000
    cores = os.cpu_count()
    lines = [
        "| n | batch, all cores (certified poses/s) | batch, 1 thread | Python loop over solve_pnp "
        "| Python loop over cv2 SQPNP (poses/s) | batch / SQPNP loop | certified |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in (10, 100):
        b_all, frac = throughput(m_batch, n, None)
        b_one, _ = throughput(m_batch // 2, n, 1)
        l_ours = loop_sospnp(m_loop, n)
        l_cv = loop_sqpnp(m_loop, n)
        lines.append(
            f"| {n} | {b_all:,.0f} | {b_one:,.0f} | {l_ours:,.0f} | {l_cv:,.0f} "
            f"| {b_all / l_cv:.2f}x | {frac:.4f} |"
        )
        print(lines[-1], flush=True)
    table = "\n".join(lines)
    mem_m = args.memory_problems or (20000 if args.quick else 1_000_000)
    out = subprocess.run(
        [sys.executable, __file__, "--memory-child", str(mem_m)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    m, rss0, rss_in, rss1, peak, in_mb, out_mb, dt, frac = out
    extra = float(peak) - float(rss_in) - float(out_mb)
    mem = (
        f"Memory for {int(m):,} problems of n = 10 (one call, all cores): {rss0} MiB resident "
        f"before the inputs (interpreter, numpy, sospnp); {rss_in} MiB with the inputs "
        f"({in_mb} MiB); peak {peak} MiB, after the solve {rss1} MiB (outputs {out_mb} MiB). "
        f"Peak minus inputs minus outputs: {extra:.1f} MiB, "
        f"{max(extra, 0.0) * 2**20 / int(m):.1f} bytes per problem, i.e. O(threads) scratch "
        f"and no per-problem overhead beyond the outputs "
        f"({float(out_mb) * 2**20 / int(m):.0f} bytes per problem). "
        f"Solve time {dt} s ({int(m) / float(dt):,.0f} poses/s), certified fraction {frac}."
    )
    print(table)
    print(mem)
    if args.write:
        path = Path(__file__).parent / "results" / "batch.md"
        path.write_text(
            "# Batch throughput and memory\n\n"
            "Generated by `python bench/bench_batch.py --write` "
            f"({'quick' if args.quick else 'default'} mode). "
            f"{m_batch:,} problems per batch run, {m_loop:,} per Python loop; "
            "1 px noise, f = 800.\n\n" + table + "\n\n" + mem + "\n\n"
            f"Machine: {platform.processor() or platform.machine()}, {cores} logical cores, "
            f"Python {sys.version.split()[0]}, sospnp {sospnp.__version__}.\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
