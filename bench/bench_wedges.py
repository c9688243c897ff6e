#!/usr/bin/env python
"""Where Algorithm 1 is not tight: how often the wedge branch and bound closes (docs/wedges.md).

    python bench/bench_wedges.py [--wide 20] [--ns 20 30 40] [--rigs 500] [--save FILE]
    python bench/bench_wedges.py --load FILE       # the same instances again (another build)

Two seeded families of instances, solved with method="auto" (the default options, so the
default budget SolveOptions.max_wedges = 64):

(a) wide-FOV non-tight scenes: data fitted to a rotated Choi-Lam form plus beta |q|^4 plus a small
    random sum of squares (tests/python/nontight.py's construction, its fit, but no oracle),
    bearings inside a 120 x 120 degree field of view (|u_x / u_z|, |u_y / u_z| <= tan 60 deg);
    beta ~ U(0.8, 2), n from --ns. Algorithm 1 is not tight on them. The SOS weight is
    log-uniform in [1e-5, 1e-2]: it splits the Choi-Lam form's equal minima apart by about that
    much, so most instances have several local minima within 1e-6 to 1e-3 (relative) of the
    global one, often with different counts of points in front (the hard case: a tie within the
    certificate tolerance that has more points in front is the pose returned).
(b) random rigs as in bench_generalized.py's certified share: 2-4 cameras, n = 10-50, 0-10 px,
    every 4th rig with 20-50% random rays.

Per group: the statuses (status (certificate)), how many solves ran the wedges and how many of
those closed (the returned global minimum proven: rel. gap within the certificate tolerance), the
SDPs of those solves and their time. --save writes every instance on which the wedges ran (data
and result) to a JSON file; --load solves a saved file's instances again (the before/after of a
change on the same data: run it with each build's Python).
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests" / "python"))

import bench_generalized as BG  # noqa: E402
import common  # noqa: E402
import nontight as NT  # noqa: E402
import oracles as O  # noqa: E402
import sospnp  # noqa: E402

FOV_TAN = float(np.tan(np.radians(60.0)))  # 120 x 120 degrees


def wide_fov_instance(n, seed):
    """A non-tight instance with bearings in a 120-degree field of view (seeded)."""
    rng = np.random.default_rng(O.stable_seed("bench_wedges", n, seed))
    beta = float(rng.uniform(0.8, 2.0))
    eps = float(10.0 ** rng.uniform(-5.0, -2.0))
    f = NT.choi_lam_coefficients()
    target = NT.rotate_form(f, NT.random_rotation4(rng)) / np.linalg.norm(f) + beta * NT.H4
    if eps > 0:
        target = target + eps * NT.random_sos_quartic(rng)
    X, U, resid = NT.fit_data_to_quartic(target, n, rng, fov_tan=FOV_TAN, max_nfev=300)
    return dict(
        kind="central",
        group=f"wide-FOV n={n}",
        seed=seed,
        n=n,
        beta=beta,
        eps=eps,
        fit_residual=resid,
        points3d=X,
        bearings=U,
    )


def rig_instances(count, seed=0):
    rng = np.random.default_rng(seed)
    for k in range(count):
        n = int(rng.integers(10, 51))
        s = BG.rig_scene(
            rng,
            n,
            noise_px=rng.uniform(0, 10),
            random_share=rng.uniform(0.2, 0.5) if k % 4 == 0 else 0.0,
        )
        yield dict(
            kind="rig", group="rigs", seed=k, n=n, points3d=s["X"], bearings=s["U"], origins=s["C"]
        )


def solve(inst):
    t0 = time.perf_counter()
    if inst["kind"] == "rig":
        r = sospnp.solve_generalized_pnp(inst["points3d"], inst["bearings"], inst["origins"])
    else:
        r = sospnp.solve_pnp(inst["points3d"], bearings=inst["bearings"])
    return r, time.perf_counter() - t0


def wedges_ran(r):
    """The wedges over all poses ran where Algorithm 1's bound does not close on the global
    minimum in front (then certificate "wedges" or status best_found). Behind the camera the
    in-front proof runs instead (its own wedges, not told apart in the result)."""
    return r.certificate == "wedges" or r.status == "best_found"


def closed(r):
    """The global minimum found (upper_bound) proven to the default certificate tolerance."""
    tol = 1e-9 * r.cost_scale + 1e-6 * r.upper_bound
    return bool(np.isfinite(r.lower_bound) and r.upper_bound - r.lower_bound <= tol)


def saved_worthy(r):
    return wedges_ran(r) or r.status in ("best_found", "multiple_minima")


def run(instances):
    groups = collections.OrderedDict()
    saved = []
    for inst in instances:
        r, dt = solve(inst)
        g = groups.setdefault(
            inst["group"],
            dict(
                count=0, statuses=collections.Counter(), ran=0, closed=0, sdps=[], times=[], open=[]
            ),
        )
        g["count"] += 1
        g["statuses"][f"{r.status} ({r.certificate})"] += 1
        if not saved_worthy(r):
            continue
        g["ran"] += 1
        g["sdps"].append(r.n_sdps)
        g["times"].append(dt)
        if closed(r):
            g["closed"] += 1
        else:
            gap = (r.upper_bound - r.lower_bound) / r.upper_bound
            g["open"].append((inst["seed"], inst["n"], r.status, r.n_sdps, float(gap)))
        rec = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in inst.items()}
        rec.update(
            status=r.status,
            certificate=r.certificate,
            n_sdps=int(r.n_sdps),
            cost=float(r.cost),
            lower_bound=float(r.lower_bound),
            rel_gap=float(r.rel_gap),
        )
        saved.append(rec)
    return groups, saved


def report(groups):
    lines = [
        f"sospnp {sospnp.__file__}; {common.cpu_model()}, load {common.loadavg()}",
        "",
        "| group | instances | wedges ran | closed | open | SDPs (median, max) "
        "| time (ms, median) |",
        "|---|---:|---:|---:|---:|---|---:|",
    ]
    for name, g in groups.items():
        sd = (f"{int(np.median(g['sdps']))}, {max(g['sdps'])}") if g["sdps"] else "-"
        tm = f"{np.median(g['times']) * 1e3:.1f}" if g["times"] else "-"
        lines.append(
            f"| {name} | {g['count']} | {g['ran']} | {g['closed']} "
            f"| {g['ran'] - g['closed']} | {sd} | {tm} |"
        )
    lines.append("")
    for name, g in groups.items():
        lines.append(f"{name}: {dict(g['statuses'])}")
        for row in g["open"]:
            lines.append(
                f"  open: seed {row[0]} n {row[1]} {row[2]} SDPs {row[3]} rel gap {row[4]:.2e}"
            )
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wide", type=int, default=20, help="wide-FOV instances per n")
    ap.add_argument("--ns", type=int, nargs="*", default=[20, 30, 40])
    ap.add_argument("--rigs", type=int, default=500)
    ap.add_argument("--save", help="write the instances where the wedges ran to this JSON file")
    ap.add_argument("--load", help="solve the instances of a --save file instead")
    args = ap.parse_args(argv)
    if args.load:
        with open(args.load) as f:
            insts = json.load(f)["instances"]
        for d in insts:
            for k in ("points3d", "bearings", "origins"):
                if k in d:
                    d[k] = np.asarray(d[k], float)
        gen = iter(insts)
    else:

        def gen_all():
            for n in args.ns:
                for s in range(args.wide):
                    yield wide_fov_instance(n, s)
            yield from rig_instances(args.rigs)

        gen = gen_all()
    groups, saved = run(gen)
    print(report(groups))
    if args.save:
        with open(args.save, "w") as f:
            json.dump({"generator": "bench/bench_wedges.py", "instances": saved}, f)
        print(f"wrote {len(saved)} instances to {args.save}")


if __name__ == "__main__":
    main()
