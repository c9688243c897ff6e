#!/usr/bin/env python
"""The paper's comparison (Keren, Osadchy, Shahar, Sensors 2023, Section 4 / Figure 3):
Algorithm 1 (10x10 SOS relaxation) vs the NPnP baseline (Jubran et al., IROS 2022: the 15x15
degree-4 Lasserre relaxation of min p4(q) s.t. |q|^2 = 1).

    python bench/bench_paper.py            # default: the same 10,000 instances for all (~20 min)
    python bench/bench_paper.py --quick    # small (< 1 minute)
    python bench/bench_paper.py --write    # also write bench/results/paper.md + PNG histograms

Claims checked:

* speed, "Algorithm 1 is ~10x faster than NPnP" (Figure 3 histograms): both relaxations timed
  (a) with OUR interior-point solver, through the C++ front door in a native loop
  (``sospnp._bench.bench_solve_loop(..., method=...)``: "relaxation" = Algorithm 1 image form
  (21 variables), "relaxation"/"moment" (34 variables), "lasserre" = the 15x15 form, 66
  variables; each includes extraction, Newton polish and the certificate early stop), one
  repeat per instance, methods interleaved per instance; and (b) with SDPA (sdpa-python,
  ``bench/sdpa_formulation.py``: building sdpap's input from the 35 coefficients + sdpap.solve,
  timed by perf_counter_ns), the two forms interleaved per instance.
* accuracy, "identical results to four decimals": Algorithm 1 vs Lasserre (both ours) vs the
  many-start oracle (tests/python/oracles.global_min_oracle): max differences of costs, bounds
  and rotations; and the two SDPA bounds against each other.

Instances: common.bench_core_instance (points uniform in the camera box [-2,2]^2 x [4,8], f = 800,
1 px pixel noise, random pose), n points (default 10), seeded.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests", "python"))

import common  # noqa: E402

fmt_us = common.fmt_us
import sdpa_formulation as sf  # noqa: E402

OURS = (  # label, formulation, method
    ("Alg. 1, image form (21 vars)", "image", "relaxation"),
    ("Alg. 1, moment form (34 vars)", "moment", "relaxation"),
    ("NPnP 15x15 Lasserre (66 vars)", "image", "lasserre"),
)


def instances(count: int, n: int, noise: float, seed: int):
    rng = np.random.default_rng(seed)
    return [common.bench_core_instance(n, rng, noise_px=noise) for _ in range(count)]


def time_ours(insts, core):
    """Seconds per solve, one native-loop call (repeats = 1) per instance and method."""
    out = {label: np.empty(len(insts)) for label, _, _ in OURS}
    for inst in insts[:20]:  # warm-up
        for _, form, meth in OURS:
            core.bench_solve_loop(inst.points3d, inst.bearings, 1, form, meth, False)
    for k, inst in enumerate(insts):
        for label, form, meth in OURS:
            out[label][k] = core.bench_solve_loop(
                inst.points3d, inst.bearings, 1, form, meth, False
            )
    return out


def time_sdpa(insts):
    res = {
        "alg1": [],
        "npnp": [],
        "alg1_core": [],
        "npnp_core": [],
        "alg1_phase": [],
        "npnp_phase": [],
        "alg1_gamma": [],
        "npnp_gamma": [],
    }
    for inst in insts[:3]:  # warm-up
        P, _ = sf.cost_matrices(inst.points3d, inst.bearings)
        sf.solve_alg1_sdpa(sf.quartic_coeffs(P), np.trace(P))
        sf.solve_npnp_sdpa(sf.quartic_coeffs(P), np.trace(P))
    for inst in insts:
        P, _ = sf.cost_matrices(inst.points3d, inst.bearings)
        tr = float(np.trace(P))
        cf = sf.quartic_coeffs(P)
        a = sf.solve_alg1_sdpa(cf, tr)
        b = sf.solve_npnp_sdpa(cf, tr)
        res["alg1"].append(a.seconds)
        res["npnp"].append(b.seconds)
        res["alg1_core"].append(a.info["time"]["sdpa"])
        res["npnp_core"].append(b.info["time"]["sdpa"])
        res["alg1_phase"].append(a.phase)
        res["npnp_phase"].append(b.phase)
        res["alg1_gamma"].append(a.gamma_normalised)
        res["npnp_gamma"].append(b.gamma_normalised)
    return {k: np.asarray(v) for k, v in res.items()}


def rot_angle_deg(R1, R2):
    c = (np.trace(R1.T @ R2) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def accuracy(insts, sospnp):
    import oracles

    rows = []
    for inst in insts:
        a = sospnp.solve_pnp(inst.points3d, bearings=inst.bearings, method="relaxation")
        b = sospnp.solve_pnp(inst.points3d, bearings=inst.bearings, method="lasserre")
        o = oracles.global_min_oracle(inst.points3d, inst.bearings)
        s = a.cost_scale
        Pm, _ = sf.cost_matrices(inst.points3d, inst.bearings)
        rows.append(
            {
                "cost_tr": a.cost / float(np.trace(Pm)),
                "cost_a": a.cost / s,
                "cost_b": b.cost / s,
                "cost_o": o["cost"] / s,
                "gamma_a": a.gamma / s,
                "gamma_b": b.gamma / s,
                "lb_a": a.lower_bound / s,
                "lb_b": b.lower_bound / s,
                "rel_ab": abs(a.cost - b.cost) / max(a.cost, 1e-300),
                "rel_ao": (a.cost - o["cost"]) / max(o["cost"], 1e-300),
                "ang_ab": rot_angle_deg(a.R, b.R),
                "ang_ao": rot_angle_deg(a.R, o["R"]),
                "ang_gt": rot_angle_deg(a.R, inst.R),
                "dR_ab": float(np.abs(a.R - b.R).max()),
                "dR_ao": float(np.abs(a.R - o["R"]).max()),
                "dt_ab": float(np.abs(a.t - b.t).max()),
                "dt_ao": float(np.abs(a.t - o["t"]).max()),
                "cert_a": a.certified,
                "cert_b": b.certified,
                "it_a": a.iterations,
                "it_b": b.iterations,
            }
        )
    return rows


def stat(a):
    a = np.asarray(a) * 1e6
    return float(np.median(a)), float(np.mean(a)), float(np.percentile(a, 90))


def histograms(ours, sdpa, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    ax = axes[0]
    allv = np.concatenate([v for v in ours.values()]) * 1e6
    bins = np.geomspace(max(allv.min() * 0.9, 1e-1), allv.max() * 1.1, 80)
    for label, v in ours.items():
        ax.hist(
            v * 1e6, bins=bins, alpha=0.55, label=f"{label} (median {np.median(v) * 1e6:.0f} us)"
        )
    ax.set_xscale("log")
    ax.set_xlabel("time per solve (us), sospnp's solver, C++ front door")
    ax.set_ylabel("instances")
    ax.set_title(f"Our interior-point solver, {len(next(iter(ours.values())))} instances")
    ax.legend(fontsize=8)
    ax = axes[1]
    v1, v2 = sdpa["alg1"] * 1e3, sdpa["npnp"] * 1e3
    bins = np.geomspace(min(v1.min(), v2.min()) * 0.9, max(v1.max(), v2.max()) * 1.1, 60)
    ax.hist(v1, bins=bins, alpha=0.6, label=f"Alg. 1 10x10 (median {np.median(v1):.2f} ms)")
    ax.hist(v2, bins=bins, alpha=0.6, label=f"NPnP 15x15 (median {np.median(v2):.2f} ms)")
    ax.set_xscale("log")
    ax.set_xlabel("time per solve (ms), SDPA via sdpa-python")
    ax.set_title(f"SDPA, {len(v1)} instances")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--write", action="store_true")
    ap.add_argument(
        "--n-ours", type=int, default=None, help="instances timed with our solver (10000)"
    )
    ap.add_argument("--n-sdpa", type=int, default=None, help="instances timed with SDPA (10000)")
    ap.add_argument(
        "--n-accuracy", type=int, default=None, help="instances for the accuracy check (10000)"
    )
    ap.add_argument("--points", type=int, default=10)
    ap.add_argument("--noise", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=2023)
    args = ap.parse_args(argv)
    n_ours = args.n_ours or (300 if args.quick else 10000)
    n_sdpa = args.n_sdpa or (30 if args.quick else 10000)
    n_acc = args.n_accuracy or (30 if args.quick else 10000)

    import sospnp
    from sospnp import _bench

    t_start = time.time()
    insts = instances(max(n_ours, n_sdpa, n_acc), args.points, args.noise, args.seed)
    ours = time_ours(insts[:n_ours], _bench)
    t_ours = time.time() - t_start
    sdpa = time_sdpa(insts[:n_sdpa])
    t_sdpa = time.time() - t_start - t_ours
    acc = accuracy(insts[:n_acc], sospnp)
    total = time.time() - t_start

    lines = []
    P = lines.append
    mode = "quick" if args.quick else "default"
    P("# The paper's comparison: Algorithm 1 (10x10) vs the NPnP 15x15 Lasserre relaxation")
    P("")
    P(
        f"Generated by `python bench/bench_paper.py{' --quick' if args.quick else ''} --write` "
        f"({mode} mode, seed {args.seed}, n = {args.points} points, {args.noise:g} px noise; "
        f"{n_ours} instances with our solver, {n_sdpa} with SDPA, {n_acc} for accuracy; "
        f"total {total:.0f} s: ours {t_ours:.0f} s, SDPA {t_sdpa:.0f} s)."
    )
    P("")
    P("## Speed (the paper: Algorithm 1 about 10x faster than NPnP, Figure 3)")
    P("")
    P(
        "| solver | formulation | median (us) | mean (us) | p90 (us) | median / Alg. 1 image "
        "| mean / Alg. 1 image |"
    )
    P("|---|---|---|---|---|---|---|")
    base = stat(ours[OURS[0][0]])
    for label, _, _ in OURS:
        s = stat(ours[label])
        P(
            f"| sospnp (ours) | {label} | {fmt_us(s[0])} | {fmt_us(s[1])} "
            f"| {fmt_us(s[2])} | "
            f"{s[0] / base[0]:.2f}x | {s[1] / base[1]:.2f}x |"
        )
    sa, sb = stat(sdpa["alg1"]), stat(sdpa["npnp"])
    P(
        f"| SDPA | Alg. 1 10x10 (CLP, 35 equalities) | {fmt_us(sa[0])} | {fmt_us(sa[1])} "
        f"| {fmt_us(sa[2])} | 1.00x | 1.00x |"
    )
    P(
        f"| SDPA | NPnP 15x15 (CLP, 70 equalities) | {fmt_us(sb[0])} | {fmt_us(sb[1])} "
        f"| {fmt_us(sb[2])} | "
        f"{sb[0] / sa[0]:.2f}x | {sb[1] / sa[1]:.2f}x |"
    )
    ca, cb = stat(sdpa["alg1_core"]), stat(sdpa["npnp_core"])
    P(
        f"| SDPA, C++ core only | Alg. 1 10x10 | {fmt_us(ca[0])} | {fmt_us(ca[1])} "
        f"| {fmt_us(ca[2])} | 1.00x | 1.00x |"
    )
    P(
        f"| SDPA, C++ core only | NPnP 15x15 | {fmt_us(cb[0])} | {fmt_us(cb[1])} "
        f"| {fmt_us(cb[2])} | "
        f"{cb[0] / ca[0]:.2f}x | {cb[1] / ca[1]:.2f}x |"
    )
    P("")
    P(
        "Ratios of rows with the same solver; 'SDPA, C++ core only' is sdpap's "
        "timeinfo['sdpa'] (the compiled SDPA call, without sdpap's Python-side conversion "
        "and checks)."
    )
    P("")
    per = sdpa["npnp"] / sdpa["alg1"]
    per_ours = ours[OURS[2][0]] / ours[OURS[0][0]]
    P(
        f"Per-instance ratio NPnP / Alg. 1: ours median {np.median(per_ours):.2f}x "
        f"(p10 {np.percentile(per_ours, 10):.2f}x, p90 {np.percentile(per_ours, 90):.2f}x); "
        f"SDPA median {np.median(per):.2f}x "
        f"(p10 {np.percentile(per, 10):.2f}x, p90 {np.percentile(per, 90):.2f}x); "
        f"SDPA core only median {np.median(sdpa['npnp_core'] / sdpa['alg1_core']):.2f}x."
    )
    P("")
    P("![histograms](paper_histograms.png)")
    P("")
    ph_a = ", ".join(
        f"{p} {int((sdpa['alg1_phase'] == p).sum())}" for p in sorted(set(sdpa["alg1_phase"]))
    )
    ph_b = ", ".join(
        f"{p} {int((sdpa['npnp_phase'] == p).sum())}" for p in sorted(set(sdpa["npnp_phase"]))
    )
    P(f"SDPA phases (all solves are timed, failed ones included): Alg. 1: {ph_a}; NPnP: {ph_b}.")
    ok = (sdpa["alg1_phase"] == "pdOPT") & (sdpa["npnp_phase"] == "pdOPT")
    dg = np.abs(sdpa["alg1_gamma"] - sdpa["npnp_gamma"])[ok]
    P(
        f"SDPA bounds (unit-trace P), both pdOPT ({int(ok.sum())} instances): "
        f"max |gamma_10 - gamma_15| = {dg.max() if len(dg) else float('nan'):.2e} "
        "(SDPA's default tolerance; against the minimum: see below)."
    )
    P("")
    P("## Accuracy (the paper: identical results to four decimals)")
    P("")
    A = {k: np.array([r[k] for r in acc]) for k in acc[0]}
    P(
        "Costs and bounds divided by cost_scale (the mean of Eq. (1) over all rotations); rotation "
        "differences as angles; "
        "'oracle' = many-start global search (40,000 samples + 30 Newton polishes)."
    )
    P("")
    P("| quantity | max | median |")
    P("|---|---|---|")
    rows = [
        ("abs(cost Alg.1 - cost NPnP) / cost_scale", np.abs(A["cost_a"] - A["cost_b"])),
        ("abs(cost Alg.1 - cost NPnP) / cost", A["rel_ab"]),
        ("(cost Alg.1 - cost oracle) / cost_scale", A["cost_a"] - A["cost_o"]),
        ("(cost Alg.1 - cost oracle) / cost", A["rel_ao"]),
        (
            "abs(gamma Alg.1 - gamma NPnP) / cost_scale (SDP objectives)",
            np.abs(A["gamma_a"] - A["gamma_b"]),
        ),
        ("abs(LB Alg.1 - LB NPnP) / cost_scale (rigorous bounds)", np.abs(A["lb_a"] - A["lb_b"])),
        (
            "(cost oracle - LB NPnP) / cost_scale (>= 0: bound below the minimum)",
            A["cost_o"] - A["lb_b"],
        ),
        ("rotation angle Alg.1 vs NPnP (deg)", A["ang_ab"]),
        ("rotation angle Alg.1 vs oracle (deg)", A["ang_ao"]),
        ("max abs entry R Alg.1 - R NPnP", A["dR_ab"]),
        ("max abs entry t Alg.1 - t NPnP", A["dt_ab"]),
        ("max abs entry R Alg.1 - R oracle", A["dR_ao"]),
        ("rotation error vs ground truth, Alg.1 (deg; 1 px noise)", A["ang_gt"]),
    ]
    for name, v in rows:
        P(f"| {name} | {np.max(v):.2e} | {np.median(v):.2e} |")
    P("")
    four = bool((A["dR_ab"] < 5e-5).all() and (A["dt_ab"] < 5e-5).all())
    P(
        f"Certified: Alg. 1 {int(A['cert_a'].sum())}/{len(acc)}, "
        f"NPnP {int(A['cert_b'].sum())}/{len(acc)}; "
        "mean interior-point iterations (with the certificate early stop) "
        f"Alg. 1 {A['it_a'].mean():.1f}, NPnP {A['it_b'].mean():.1f}. "
        "Poses identical to four decimals (all |dR|, |dt| entries < 5e-5): "
        f"{'yes' if four else 'NO'}."
    )
    m = min(n_sdpa, n_acc)
    if m:
        okm = ok[:m]
        e10 = np.abs(sdpa["alg1_gamma"][:m] - A["cost_tr"][:m])
        e15 = np.abs(sdpa["npnp_gamma"][:m] - A["cost_tr"][:m])
        P("")
        P(
            f"SDPA's bounds against the certified minimum (unit-trace P, first {m} instances): "
            f"max |gamma_SDPA,10 - min| = {e10[okm].max():.2e} (median {np.median(e10[okm]):.2e}), "
            f"max |gamma_SDPA,15 - min| = {e15[okm].max():.2e} "
            f"(median {np.median(e15[okm]):.2e}) over the "
            f"{int(okm.sum())} instances where both are pdOPT; relative to the minimum: median "
            f"{np.median(e10[okm] / A['cost_tr'][:m][okm]):.1e} "
            f"and {np.median(e15[okm] / A['cost_tr'][:m][okm]):.1e} "
            f"(raw SDPA gamma is not four-decimal accurate relative to f*; extraction + polish is)."
        )
    P("")
    P("## Notes")
    P("")
    P(
        "- Same bound: docs/gram.md shows the 10x10 bound provably equals the 15x15 degree-4 "
        "Lasserre bound; the table above and tests/cpp/sos/test_lasserre.cc (random instances and "
        "the non-tight Choi-Lam form, both bounds -0.0341880342) agree."
    )
    P(
        "- Our 15x15 form is the 66-variable IMAGE form (Gram side strictly feasible). The "
        "54-variable moment form cannot be started strictly feasibly: every moment matrix with "
        "L(m(|q|^2-1)) = 0 is singular (u = coefficients of |q|^2 - 1 in z(q) gives u^T M u = "
        "L((|q|^2-1)^2) = 0). The same missing interior is what SDPA's occasional 'cholesky miss' "
        "/ pdFEAS / dFEAS phases on the NPnP form point at."
    )
    P(
        "- Our timings are the whole front door (cost, SDP with the certificate early stop, "
        "extraction, polish, certificate); SDPA's are one SDP solve (plus building its input) at "
        "SDPA's default tolerance."
    )
    P("")
    P("## Environment")
    P("")
    P(
        f"- date: {datetime.datetime.now().isoformat(timespec='seconds')}; "
        f"python {platform.python_version()}; "
        f"{platform.machine()}, {os.cpu_count()} cores; load average at the end "
        f"{', '.join(f'{x:.1f}' for x in os.getloadavg())} "
        "(a shared machine: absolute times are noisy, "
        "ratios interleaved per instance are the robust numbers)"
    )
    try:
        from importlib.metadata import version

        import sdpap  # noqa: F401

        P(
            f"- sospnp {sospnp.__version__}; sdpa-python {version('sdpa-python')}; "
            f"numpy {np.__version__}"
        )
    except Exception:
        P(f"- sospnp {sospnp.__version__}; numpy {np.__version__}")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
        histograms(ours, sdpa, os.path.join(HERE, "results", "paper_histograms.png"))
        with open(os.path.join(HERE, "results", "paper.md"), "w") as f:
            f.write(text)
        print("wrote bench/results/paper.md and bench/results/paper_histograms.png")


if __name__ == "__main__":
    main()
