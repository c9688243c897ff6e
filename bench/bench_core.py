#!/usr/bin/env python
"""Core timing benchmark: sospnp vs OpenCV (SQPnP, EPnP) vs Algorithm 1 solved by SDPA.

    python bench/bench_core.py            # default run (~1-2 minutes on 2 cores)
    python bench/bench_core.py --quick    # few repeats (< 30 s)
    python bench/bench_core.py --write    # also write bench/results/core.md

Instances: points uniform in the camera-frame box [-2,2]x[-2,2]x[4,8], f = 800, principal point
(320, 240), random rotation and translation (world = R^T (X_cam - t)), 1 px Gaussian pixel noise,
seeded.  Times are per solve, in microseconds, from time.perf_counter_ns around each call, after
warm-up, pooled over all repeats of all instances (median and mean).  The C++ loop row times the
loop inside C++ (``sospnp._bench.bench_solve_loop``): its median/mean are over the per-batch
averages it returns.  The SDPA column times only building sdpap's input from the 35 quartic
coefficients plus ``sdpap.solve`` (P and the coefficients are computed beforehand, untimed).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from dataclasses import dataclass

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import common  # noqa: E402
import sdpa_formulation as sf  # noqa: E402
from common import Stat, fmt_us, pick_repeats, time_calls  # noqa: E402,F401

F, CX, CY, K_MAT = common.F, common.CX, common.CY, common.K_MAT
SIZES = (10, 100, 1000)

# Instances: common.bench_core_instance (the box scene of the module docstring).
make_instance = common.bench_core_instance


# --------------------------------------------------------------------------------------------
# The contenders
# --------------------------------------------------------------------------------------------


def load_sospnp():
    try:
        import sospnp  # noqa: WPS433
    except Exception as exc:  # ImportError, or a broken extension
        return None, None, f"import sospnp failed: {exc!r}"
    try:
        import sospnp._bench as core  # the native timing loops (not imported by the package)
    except ImportError:
        core = None
    loop = getattr(core, "bench_solve_loop", None) if core is not None else None
    return sospnp, loop, None


def rotation_of(result) -> np.ndarray | None:
    """Best-effort: the rotation matrix in a sospnp result (field names not fixed yet)."""
    for name in ("R", "rotation", "rotation_matrix"):
        val = getattr(result, name, None)
        if val is not None:
            val = np.asarray(val, float)
            if val.shape == (3, 3):
                return val
    for name in ("q", "quaternion", "quat"):
        val = getattr(result, name, None)
        if val is not None:
            val = np.asarray(val, float).ravel()
            if val.shape == (4,):
                return sf.quat_to_rotation(val)  # published as (w, x, y, z), Hamilton
    pose = getattr(result, "pose", None)
    return rotation_of(pose) if pose is not None else None


def cv2_rotation(rvec) -> np.ndarray:
    import cv2

    return common.cv2_rotation(cv2, rvec)


# --------------------------------------------------------------------------------------------
# Benchmark
# --------------------------------------------------------------------------------------------


@dataclass
class Config:
    instances: int
    budget_s: float  # per method, per instance
    rmin: int
    rmax: int
    sdpa_budget_s: float
    sdpa_rmax: int
    warmup: int
    loop_batches: int


QUICK = Config(
    instances=2,
    budget_s=0.25,
    rmin=10,
    rmax=2000,
    sdpa_budget_s=0.15,
    sdpa_rmax=30,
    warmup=5,
    loop_batches=3,
)
DEFAULT = Config(
    instances=6,
    budget_s=1.0,
    rmin=50,
    rmax=20000,
    sdpa_budget_s=0.8,
    sdpa_rmax=400,
    warmup=20,
    loop_batches=7,
)


# Zero-argument solves of one instance, for the timing loops: each binds its instance when it is
# built, so nothing refers to the loop variables of bench_size.
def _opencv_call(cv2, p3, p2, K, flag):
    def call():
        return cv2.solvePnP(p3, p2, K, None, flags=flag)

    return call


def _sdpa_call(coeffs, tr):
    def call():
        return sf.solve_alg1_sdpa(coeffs, scale=tr)

    return call


def _sospnp_call(sospnp, p3, p2, K):
    def call_py():
        return sospnp.solve_pnp(p3, p2, K)

    return call_py


def bench_size(n: int, cfg: Config, seed: int, sospnp, loop, log) -> dict:
    import cv2

    rng = np.random.default_rng([seed, n])
    insts = [make_instance(n, rng) for _ in range(cfg.instances)]
    rows: dict = {"n": n}
    samples = {k: [] for k in ("py", "sqpnp", "epnp", "sdpa")}
    loop_samples: list[int] = []
    certified = []
    gamma_rel = []  # |gamma_sdpa - gamma_sospnp| / trace(P)
    cost_rel = []  # |result.cost - p4(R_result)| / trace(P)  (does sospnp's cost match Eq. (1)?)
    sqpnp_excess = []  # (p4(R_sqpnp) - sospnp cost) / sospnp cost
    epnp_excess = []
    sdpa_vs_min = []  # (gamma_sdpa - best known minimum) / trace(P)
    sdpa_phase = set()
    sdpa_inner = []  # sdpap's own timeinfo['sdpa']: the C++ SDPA call only (time.time resolution)

    for inst in insts:
        p3, p2, K, br = inst.points3d, inst.points2d, K_MAT.copy(), inst.bearings
        P, _ = sf.cost_matrices(p3, br)
        tr = float(np.trace(P))
        coeffs = sf.quartic_coeffs(P)
        ref_costs = {}

        # --- OpenCV
        for key, flag in (("sqpnp", cv2.SOLVEPNP_SQPNP), ("epnp", cv2.SOLVEPNP_EPNP)):
            call = _opencv_call(cv2, p3, p2, K, flag)
            reps = pick_repeats(call, cfg.budget_s, cfg.rmin, cfg.rmax, cfg.warmup)
            samples[key] += time_calls(call, reps)
            ok, rvec, tvec = call()
            ref_costs[key] = (
                sf.p4_value(P, sf.rotation_to_quat(cv2_rotation(rvec))) if ok else np.nan
            )

        # --- SDPA, Algorithm 1 (P normalised to unit trace)
        res_sdpa = sf.solve_alg1_sdpa(coeffs, scale=tr)  # warm-up + the value we check
        sdpa_phase.add(res_sdpa.phase)
        reps = pick_repeats(_sdpa_call(coeffs, tr), cfg.sdpa_budget_s, 3, cfg.sdpa_rmax, 2)
        for _ in range(reps):
            r_ = sf.solve_alg1_sdpa(coeffs, scale=tr)
            samples["sdpa"].append(int(r_.seconds * 1e9))
            sdpa_inner.append(int(r_.info["time"]["sdpa"] * 1e9))
        best_known = min(v for v in ref_costs.values() if np.isfinite(v))

        # --- sospnp, Python call
        if sospnp is not None:
            call_py = _sospnp_call(sospnp, p3, p2, K)
            reps = pick_repeats(call_py, cfg.budget_s, cfg.rmin, cfg.rmax, cfg.warmup)
            samples["py"] += time_calls(call_py, reps)
            res = call_py()
            certified.append(bool(res.certified))
            cost = float(res.cost)
            best_known = min(best_known, cost)
            g = getattr(res, "gamma", None)
            if g is not None:
                gamma_rel.append(abs(res_sdpa.gamma - float(g)) / tr)
            Rres = rotation_of(res)
            if Rres is not None:
                cost_rel.append(abs(cost - sf.p4_value(P, sf.rotation_to_quat(Rres))) / tr)
            if cost > 0:
                sqpnp_excess.append((ref_costs["sqpnp"] - cost) / cost)
                epnp_excess.append((ref_costs["epnp"] - cost) / cost)

        # --- sospnp, C++ loop
        if loop is not None:
            loop(p3, br, 10)  # warm-up
            per = float(loop(p3, br, 10))
            reps = int(np.clip(cfg.budget_s / cfg.loop_batches / max(per, 1e-8), 10, 10**6))
            for _ in range(cfg.loop_batches):
                loop_samples.append(int(float(loop(p3, br, reps)) * 1e9))

        sdpa_vs_min.append((res_sdpa.gamma - best_known) / tr)
        log(".", end="", flush=True)

    rows["stats"] = {k: (Stat.from_ns(v) if v else None) for k, v in samples.items()}
    rows["stats"]["loop"] = Stat.from_ns(loop_samples) if loop_samples else None
    rows["certified"] = (sum(certified), len(certified))
    rows["gamma_rel_max"] = max(gamma_rel) if gamma_rel else None
    rows["gamma_checked"] = len(gamma_rel)
    rows["cost_rel_max"] = max(cost_rel) if cost_rel else None
    rows["sqpnp_excess_median"] = float(np.median(sqpnp_excess)) if sqpnp_excess else None
    rows["sqpnp_below"] = sum(e < -1e-9 for e in sqpnp_excess)
    rows["epnp_excess_median"] = float(np.median(epnp_excess)) if epnp_excess else None
    rows["sdpa_vs_min_max"] = float(np.max(np.abs(sdpa_vs_min)))
    rows["sdpa_phase"] = ",".join(sorted(sdpa_phase))
    rows["sdpa_inner"] = Stat.from_ns(sdpa_inner)
    rows["instances"] = len(insts)
    return rows


def ratio(a: Stat | None, b: Stat | None) -> str:
    if a is None or b is None or b.median_us <= 0:
        return "n/a"
    return f"{a.median_us / b.median_us:.2f}x"


def render_table(results: list[dict]) -> str:
    head = (
        "| n | sospnp Python call (us) | sospnp C++ loop (us) | OpenCV SQPNP (us) | "
        "OpenCV EPNP (us) | SDPA Alg.1 (us) | SQPNP / sospnp-py | SDPA / sospnp-py "
        "| certified |"
    )
    sep = "|" + "---|" * 9
    lines = [head, sep]
    for r in results:
        s = r["stats"]
        cell = {
            k: (s[k].cell() if s.get(k) is not None else "n/a")
            for k in ("py", "loop", "sqpnp", "epnp", "sdpa")
        }
        c, tot = r["certified"]
        cert = f"{c}/{tot}" if tot else "n/a"
        lines.append(
            f"| {r['n']} | {cell['py']} | {cell['loop']} | {cell['sqpnp']} | {cell['epnp']} | "
            f"{cell['sdpa']} | {ratio(s['sqpnp'], s['py'])} | {ratio(s['sdpa'], s['py'])} "
            f"| {cert} |"
        )
    lines.append("")
    lines.append("Cells: median (mean) microseconds per solve; ratios from medians.")
    return "\n".join(lines)


def render_checks(results: list[dict]) -> str:
    lines = [
        "| n | max abs(gamma_SDPA - gamma_sospnp) / tr P | max abs(sospnp cost - p4(R)) / tr P | "
        "SQPNP cost above sospnp (median rel.) | EPNP cost above sospnp (median rel.) | "
        "max abs(gamma_SDPA - best cost) / tr P | SDPA phase | SDPA C++ core only (us) |",
        "|" + "---|" * 8,
    ]

    def e(x, fmt="{:.1e}"):
        return "n/a" if x is None else fmt.format(x)

    for r in results:
        below = f" ({r['sqpnp_below']} below!)" if r["sqpnp_below"] else ""
        lines.append(
            f"| {r['n']} | {e(r['gamma_rel_max'])} | {e(r['cost_rel_max'])} | "
            f"{e(r['sqpnp_excess_median'])}{below} | {e(r['epnp_excess_median'])} | "
            f"{e(r['sdpa_vs_min_max'])} | {r['sdpa_phase']} | {r['sdpa_inner'].cell()} |"
        )
    lines.append("")
    lines.append(
        "Costs are Eq. (1), r^T P r with P from the noisy bearings (this script's own numpy code); "
        "gamma_SDPA is SDPA's bound on the unit-trace P scaled back by trace(P); "
        "'best cost' is the lowest of sospnp's cost and Eq. (1) at the OpenCV rotations. "
        "'SDPA C++ core only' is "
        "sdpap's own timeinfo['sdpa'] (the compiled SDPA call, without sdpap's Python-side "
        "conversion, free-variable split and result checks), median (mean)."
    )
    return "\n".join(lines)


def machine_info(sospnp, load_before=None) -> str:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()

    def ver(mod):
        try:
            from importlib.metadata import version

            return version(mod)
        except Exception:
            return "not installed"

    import cv2

    sospnp_version = (
        getattr(sospnp, "__version__", ver("sospnp")) if sospnp is not None else "not importable"
    )
    lines = [
        f"- date: {datetime.datetime.now().astimezone().isoformat(timespec='seconds')}",
        f"- CPU: {cpu}; logical cores: {os.cpu_count()} (usable by this process: {usable})",
        f"- OS: {platform.platform()}; Python {platform.python_version()}",
        f"- numpy {np.__version__}, scipy {ver('scipy')}, "
        f"opencv-python-headless {ver('opencv-python-headless')} "
        f"(cv2 {cv2.__version__}, {cv2.getNumThreads()} threads), sdpa-python {ver('sdpa-python')}",
        f"- load average (1 min) before / after the run: "
        f"{load_before[0] if load_before else float('nan'):.2f} / {os.getloadavg()[0]:.2f} "
        "(other processes compete for the cores when this is above ~0.2)",
        f"- sospnp: {sospnp_version}",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="few repeats (< 30 s)")
    ap.add_argument("--write", action="store_true", help="write bench/results/core.md")
    ap.add_argument("--seed", type=int, default=2023)
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    args = ap.parse_args(argv)
    cfg = QUICK if args.quick else DEFAULT

    sospnp, loop, why = load_sospnp()
    if sospnp is None:
        print(f"[bench_core] sospnp not available ({why}); its columns are n/a", file=sys.stderr)
    elif loop is None:
        print(
            "[bench_core] sospnp._bench.bench_solve_loop missing; C++ loop column is n/a",
            file=sys.stderr,
        )

    load_before = os.getloadavg()
    t_start = time.perf_counter()
    results = []
    for n in args.sizes:
        print(f"n = {n} ", end="", flush=True)
        t0 = time.perf_counter()
        results.append(bench_size(n, cfg, args.seed, sospnp, loop, print))
        print(f" {time.perf_counter() - t0:.1f} s")
    elapsed = time.perf_counter() - t_start

    table = render_table(results)
    checks = render_checks(results)
    print()
    print(table)
    print()
    print(checks)
    agree = [r["gamma_rel_max"] for r in results if r["gamma_rel_max"] is not None]
    if agree:
        worst = max(agree)
        verdict = "OK" if worst <= 1e-6 else "DISAGREE"
        print(
            f"\nSDPA gamma vs sospnp gamma: max |diff|/trace(P) = {worst:.2e} "
            f"over {sum(r['gamma_checked'] for r in results)} instances -> {verdict} (tol 1e-6)"
        )
    print(f"total {elapsed:.1f} s ({'quick' if args.quick else 'default'} mode)")

    if args.write:
        out_dir = os.path.join(HERE, "results")
        os.makedirs(out_dir, exist_ok=True)
        path = os.path.join(out_dir, "core.md")
        mode = "--quick" if args.quick else "default"
        with open(path, "w") as fh:
            fh.write("# Core timing: sospnp vs OpenCV vs SDPA (Algorithm 1)\n\n")
            fh.write(
                f"Generated by `python bench/bench_core.py{' --quick' if args.quick else ''} "
                f"--write` ({mode} mode, seed {args.seed}, {cfg.instances} instances per n, "
                f"total {elapsed:.0f} s).\n\n"
            )
            fh.write(table + "\n\n")
            fh.write("## Accuracy cross-checks\n\n" + checks + "\n\n")
            fh.write("## Method\n\n" + __doc__.split("\n\n", 2)[2].strip() + "\n\n")
            fh.write("## Machine\n\n" + machine_info(sospnp, load_before) + "\n")
        print(f"wrote {os.path.relpath(path)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
