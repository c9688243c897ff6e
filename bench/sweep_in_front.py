#!/usr/bin/env python
"""Seeded sweep of hard scenes: every certificate checked by an oracle of exactly its claim.

    python bench/sweep_in_front.py [--scenes 20000] [--rigs 2000] [--procs 2] [--write]

Scenes (tests/python/in_front_oracle.py): hard pixel scenes (quasi-singular, planar, near-planar,
n = 4-10, 1-10 px noise, each point reflected behind the camera with probability 5%) and random
non-central rigs (2-4 cameras, 3-10 rays, 25% of the points reflected). Oracles:
  * in_front: SLSQP of Eq. (1) over (q, t) with every depth >= 0 as constraints, from the
    certified pose and 4 random starts: a feasible pose below lower_bound - tolerance is a
    violation of the claim;
  * relaxation / wedges (all poses): a many-start minimum of Eq. (1) over rotations (2048
    deterministic quaternions, Newton from the best 4) below lower_bound is a violation;
  * behind_camera / depth_near_zero: never certified; the returned pose's least depth decides
    which of the two (1e-6 times the RMS distance of the points).
Prints (and with --write saves bench/results/in_front_sweep.md) the counts per status and
certificate, the violations (must be 0) and the time. With --old PYTHON the same scenes are
also solved by another installation's sospnp (e.g. the previous build) to count the in_front
certificates kept and lost.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "python"))

import in_front_oracle as F  # noqa: E402
import oracles as O  # noqa: E402

NEAR_ZERO = 1e-6


def _all_poses_min(X, U, C=None):
    if C is None:
        P, _ = O.cost_matrix(X, U)
        qs = O.deterministic_quaternions(2048)
        vals = O.p4_values(P, qs)
        return min([vals.min()] + [O.riemannian_newton(P, qs[k])[1] for k in np.argsort(vals)[:4]])
    from scipy.optimize import minimize

    qs = O.deterministic_quaternions(512)

    def f(q):
        R = O.quat_to_rotmat(q)
        return F.eq1(R, F.ls_translation(R, X, U, C), X, U, C)

    vals = np.array([f(q) for q in qs])
    best = vals.min()
    for k in np.argsort(vals)[:4]:
        best = min(best, minimize(f, qs[k], method="BFGS").fun)
    return best


def check(job):
    """One scene: (key, status/certificate, violation message or '', seconds, old key)."""
    import sospnp

    kind, seed = job
    t0 = time.perf_counter()
    if kind == "pixel":
        X, pix, K, _ = F.hard_scene(seed)
        U, C = O.bearings_from_pixels(pix, K), None
        res = sospnp.solve_pnp(X, pix, K)
    else:
        X, U, C = F.random_rig(seed)
        res = sospnp.solve_generalized_pnp(X, U, C)
    solve_s = time.perf_counter() - t0
    key = res.certificate if res.certified else res.status
    tol = 1e-9 * res.cost_scale + 1e-6 * abs(res.cost)
    msg = ""
    if res.certificate == "in_front":
        v, _, _, dm = F.constrained_min(X, U, C, poses=[(res.R, res.t)], n_random=4, seed=seed)
        d = F.depths(res.R, res.t, X, U, C)
        if not np.all(d >= 0):
            msg = f"in_front pose has a depth {d.min():.3g} < 0"
        elif v < res.lower_bound - 1e-9 * abs(res.lower_bound) - 1e-12 * res.cost_scale:
            msg = f"in_front: pose in front at {v!r} < lower_bound {res.lower_bound!r}"
        elif res.cost - res.lower_bound > tol:
            msg = "in_front: gap above tolerance"
    elif res.certified:
        m = _all_poses_min(X, U, C)
        if m < res.lower_bound - 1e-9 * abs(res.lower_bound) - 1e-12 * res.cost_scale:
            msg = f"{res.certificate}: minimum {m!r} < lower_bound {res.lower_bound!r}"
    elif res.status in ("behind_camera", "depth_near_zero"):
        if res.certificate != "none":
            msg = f"{res.status} with certificate {res.certificate}"
        d = F.depths(res.R, res.t, X, U, C)
        if res.n_positive_depth == len(X) or res.status == "depth_near_zero":
            near = not (d.min() >= NEAR_ZERO * F.rms_distance(res.R, res.t, X, C))
            if near != (res.status == "depth_near_zero"):
                ratio = d.min() / F.rms_distance(res.R, res.t, X, C)
                msg = f"{res.status} but least depth / rms {ratio:.3g}"
    return (kind, seed, key, msg, solve_s, time.perf_counter() - t0)


OLD_SCRIPT = r"""
import sys, json
sys.path.insert(0, sys.argv[1])
import in_front_oracle as F, oracles as O, sospnp
out = {}
for line in sys.stdin:
    kind, seed = line.split()
    seed = int(seed)
    if kind == "pixel":
        X, pix, K, _ = F.hard_scene(seed)
        r = sospnp.solve_pnp(X, pix, K)
    else:
        X, U, C = F.random_rig(seed)
        r = sospnp.solve_generalized_pnp(X, U, C)
    out[f"{kind} {seed}"] = r.certificate if r.certified else r.status
print(json.dumps(out))
"""


def old_keys(python, jobs):
    """The old build's status/certificate of the given scenes (another interpreter)."""
    inp = "".join(f"{k} {s}\n" for k, s in jobs)
    r = subprocess.run(
        [python, "-c", OLD_SCRIPT, str(HERE.parent / "tests" / "python")],
        input=inp,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(r.stdout)


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--scenes", type=int, default=20000)
    ap.add_argument("--rigs", type=int, default=2000)
    ap.add_argument("--procs", type=int, default=2)
    ap.add_argument("--old", help="python of another sospnp installation (kept / lost counts)")
    ap.add_argument("--write", action="store_true", help="save bench/results/in_front_sweep.md")
    a = ap.parse_args(argv)
    jobs = [("pixel", s) for s in range(a.scenes)] + [("rig", s) for s in range(a.rigs)]
    t0 = time.time()
    rows = []
    with Pool(a.procs) as pool:
        for r in pool.imap(check, jobs, chunksize=16):
            rows.append(r)
            if len(rows) % 1000 == 0:
                print(
                    f"{len(rows)} / {len(jobs)} in {time.time() - t0:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
    wall = time.time() - t0
    counts = {"pixel": {}, "rig": {}}
    for kind, _, key, _, _, _ in rows:
        counts[kind][key] = counts[kind].get(key, 0) + 1
    bad = [r for r in rows if r[3]]
    lines = [
        "# In-front sweep (bench/sweep_in_front.py)",
        "",
        f"`python bench/sweep_in_front.py --scenes {a.scenes} --rigs {a.rigs} "
        f"--procs {a.procs}{' --old ...' if a.old else ''}`: {a.scenes} hard pixel scenes "
        "(quasi-singular, planar, "
        "near-planar, n = 4-10, 1-10 px, 5% of the points reflected behind the camera) and "
        f"{a.rigs} random rigs (25% reflected). Every certificate checked by an oracle of "
        "exactly its claim "
        "(in_front: SLSQP over (q, t) with every depth >= 0, from the pose + 4 random starts; "
        "relaxation / wedges: a many-start minimum over rotations).",
        "",
        "| scenes | status / certificate | count |",
        "|---|---|---|",
    ]
    for kind in ("pixel", "rig"):
        for key, c in sorted(counts[kind].items(), key=lambda kv: -kv[1]):
            lines.append(f"| {kind} | {key} | {c} |")
    lines += ["", f"Violations (must be 0): **{len(bad)}**"]
    for r in bad[:20]:
        lines.append(f"- {r[0]} seed {r[1]}: {r[3]}")
    if a.old:
        old = old_keys(a.old, jobs)
        kept = lost = gained = 0
        for kind, seed, key, *_ in rows:
            o = old[f"{kind} {seed}"]
            kept += o == "in_front" and key == "in_front"
            lost += o == "in_front" and key != "in_front"
            gained += o != "in_front" and key == "in_front"
        lines += [
            "",
            f"in_front certificates against the old build: kept {kept}, lost {lost}, new {gained}",
        ]
    solve = sum(r[4] for r in rows)
    lines += [
        "",
        f"Time: {wall:.0f} s wall on {a.procs} processes (solves {solve:.0f} s of CPU, "
        f"oracles {sum(r[5] for r in rows) - solve:.0f} s); machine load: "
        f"{os.getloadavg()[0]:.1f}.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.write:
        (HERE / "results" / "in_front_sweep.md").write_text(text)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
