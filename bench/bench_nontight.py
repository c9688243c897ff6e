#!/usr/bin/env python
"""Time of the proofs beyond Algorithm 1 on the repo's non-tight fixtures (issue 14).

    python bench/bench_nontight.py            # print the table
    python bench/bench_nontight.py --write    # also write bench/results/nontight.md

Inputs: the 8 instances of tests/python/data/nontight.json (Algorithm 1 not tight; 5 of them
have Eq. (1)'s global minimum behind the camera). Each is solved with ``method="auto"`` (the
default); the table gives the certificate, the SDPs solved (``n_sdps``), the best-of-R wall time
and that time in "Algorithm 1 solve equivalents": divided by the time of one
``method="relaxation"`` solve (Algorithm 1 alone) measured in the same run, both on the fixture
itself and on an ordinary scene (n = 10, 1 px, the box scene of bench_core).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import common  # noqa: E402

DATA = os.path.join(HERE, "..", "tests", "python", "data", "nontight.json")


def load():
    with open(DATA) as f:
        doc = json.load(f)
    return [
        (d["seed"], d["n"], np.asarray(d["points3d"], float), np.asarray(d["bearings"], float))
        for d in doc["instances"]
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write bench/results/nontight.md")
    ap.add_argument("--repeats", type=int, default=5, help="best of R for each fixture")
    args = ap.parse_args(argv)
    import sospnp

    inst = common.bench_core_instance(10, np.random.default_rng(0))
    alg1_plain = common.best_of(
        lambda: sospnp.solve_pnp(inst.points3d, bearings=inst.bearings, method="relaxation"),
        max(50, 10 * args.repeats),
    )
    rows = []
    for seed, n, X, U in load():
        res = sospnp.solve_pnp(X, bearings=U)
        t = common.best_of(lambda X=X, U=U: sospnp.solve_pnp(X, bearings=U), args.repeats)
        a1 = common.best_of(
            lambda X=X, U=U: sospnp.solve_pnp(X, bearings=U, method="relaxation"), 10 * args.repeats
        )
        rows.append((seed, n, res.status, res.certificate, res.n_sdps, t, a1))
    lines = [
        f'Non-tight fixtures (tests/python/data/nontight.json), method="auto", best of '
        f"{args.repeats}; {common.cpu_model()}, load {common.loadavg()}, "
        f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC.",
        f'One Algorithm 1 solve (method="relaxation", box scene n = 10, 1 px): '
        f"{alg1_plain * 1e3:.3f} ms.",
        "",
        "| fixture | status | certificate | SDPs | time (ms) | Alg. 1 solve on it (ms) "
        "| x Alg. 1 (fixture) | x Alg. 1 (n = 10 scene) |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for seed, n, st, cert, nsdp, t, a1 in rows:
        lines.append(
            f"| seed{seed}-n{n} | {st} | {cert} | {nsdp} | {t * 1e3:.2f} | {a1 * 1e3:.3f} "
            f"| {t / a1:.1f} | {t / alg1_plain:.1f} |"
        )
    text = "\n".join(lines)
    print(text)
    if args.write:
        out = os.path.join(HERE, "results", "nontight.md")
        with open(out, "w") as f:
            f.write(
                "# Non-tight and behind-camera fixtures: time of the proofs\n\n"
                "Command: `python bench/bench_nontight.py --write`.\n\n" + text + "\n"
            )
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
