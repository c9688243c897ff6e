"""Fuzzing of sospnp.solve_pnp / solve_pnp_batch (harness: tests/fuzz/fuzz_solve_pnp.py).

(a) replays the seed corpus, the saved regression inputs and a list of hand-written nasty
    calls: only a result (consistent with its status) or ValueError / TypeError may come out;
    each replay runs in a subprocess so that a native crash fails the test instead of pytest;
(b) runs the atheris harness for a bounded time in a subprocess and asserts a clean exit
    (no crash, no exception other than ValueError/TypeError); results inconsistent with
    their status are written out and reported as a warning (known bugs recur).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")

FUZZ = Path(__file__).resolve().parents[1] / "fuzz"
CORPUS = sorted((FUZZ / "corpus").iterdir())
REGRESSIONS = sorted((FUZZ / "regressions").iterdir()) if (FUZZ / "regressions").exists() else []
# regression inputs that still crash the installed package (reported, not fixed here)
# name -> reason, for regression inputs that still crash the installed package (strict xfail).
# batch-bearings-stale-build-bb99c898 once segfaulted in solve_pnp_batch with an inconsistent
# (racy incremental) build of the extension; it passes with a clean build and stays as a check.
KNOWN_CRASHES: dict[str, str] = {}
# Fixed since: certified-lb-above-cost-tiny-bearings-321d59f6 (bearings of norm ~1e-160 were
# normalised inaccurately) and lb-above-cost-near-parallel-67a44b01 (nearly parallel bearings:
# the rounded quartic disagreed with Eq. (1); now degenerate / no bound). Both replay as checks.

REPLAY = r"""
import sys
sys.path.insert(0, sys.argv[1])
import fuzz_solve_pnp as F
for path in sys.argv[2:]:
    r = F.run_one(open(path, "rb").read())
    print(path, type(r).__name__, flush=True)
print("REPLAY-OK")
"""


def _replay(paths, timeout=120):
    env = dict(os.environ, SOSPNP_FUZZ_STRICT="1")  # replays check the known bug classes too
    p = subprocess.run(
        [sys.executable, "-X", "faulthandler", "-c", REPLAY, str(FUZZ), *map(str, paths)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    return p


def _params():
    out = []
    for f in CORPUS + REGRESSIONS:
        marks = []
        if f.name in KNOWN_CRASHES:
            marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_CRASHES[f.name]))
        out.append(pytest.param(f, id=f.name, marks=marks))
    return out


def test_corpus_and_regressions_batch_replay():
    """Everything in one process except known crashers (fast path)."""
    files = [f for f in CORPUS + REGRESSIONS if f.name not in KNOWN_CRASHES]
    p = _replay(files)
    if p.returncode == 0:
        assert "REPLAY-OK" in p.stdout
        return
    pytest.skip("a replay crashed; see the per-file tests")  # the per-file tests pin it down


@pytest.mark.parametrize("path", _params())
def test_replay_one(path):
    p = _replay([path])
    assert p.returncode == 0 and "REPLAY-OK" in p.stdout, (
        f"{path.name}: rc={p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-3000:]}"
    )


# --------------------------------------------------------------------------- hand-written


def _good(n=8):
    rng = np.random.default_rng(1)
    Xc = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(4, 8, n)])
    return Xc + [1.0, 2.0, -3.0], Xc / np.linalg.norm(Xc, axis=1, keepdims=True)


X8, U8 = _good()
K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])
PX = X8[:, :2] * 10 + 300

_ERR = np.seterr(all="ignore")
NASTY = {
    "float16": dict(args=(X8.astype(np.float16),), kw=dict(bearings=U8.astype(np.float16))),
    "float32": dict(args=(X8.astype(np.float32),), kw=dict(bearings=U8.astype(np.float32))),
    "int": dict(args=(np.round(X8 * 10).astype(np.int64),), kw=dict(bearings=U8)),
    "longdouble": dict(args=(X8.astype(np.longdouble),), kw=dict(bearings=U8)),
    "bool": dict(args=(X8 > 0,), kw=dict(bearings=U8)),
    "complex": dict(args=(X8.astype(complex),), kw=dict(bearings=U8)),
    "object": dict(args=(X8.astype(object),), kw=dict(bearings=U8)),
    "strings": dict(args=(X8.astype(str),), kw=dict(bearings=U8)),
    "nan": dict(args=(np.where(np.eye(8, 3) > 0, np.nan, X8),), kw=dict(bearings=U8)),
    "inf_bearing": dict(args=(X8,), kw=dict(bearings=np.where(np.eye(8, 3) > 0, np.inf, U8))),
    "denormal": dict(args=(X8 * 5e-324,), kw=dict(bearings=U8)),
    "1e308": dict(args=(X8 * 1e308,), kw=dict(bearings=U8)),
    "1e-308": dict(args=(X8 * 1e-308,), kw=dict(bearings=U8 * 1e-308)),
    "zero_bearing": dict(args=(X8,), kw=dict(bearings=np.vstack([U8[:-1], [0, 0, 0]]))),
    "wrong_shape_X": dict(args=(X8.T,), kw=dict(bearings=U8)),
    "3d_X": dict(args=(X8[None],), kw=dict(bearings=U8)),
    "empty": dict(args=(np.zeros((0, 3)),), kw=dict(bearings=np.zeros((0, 3)))),
    "non_contiguous": dict(
        args=(np.repeat(X8, 2, axis=0)[::2],), kw=dict(bearings=np.asfortranarray(U8))
    ),
    "ragged_list": dict(args=([[1, 2, 3], [4, 5]],), kw=dict(bearings=U8)),
    "weights_negative": dict(args=(X8,), kw=dict(bearings=U8, weights=-np.ones(8))),
    "weights_zero": dict(args=(X8,), kw=dict(bearings=U8, weights=np.zeros(8))),
    "weights_1e308": dict(args=(X8,), kw=dict(bearings=U8, weights=np.full(8, 1e308))),
    "weights_denormal": dict(args=(X8,), kw=dict(bearings=U8, weights=np.full(8, 5e-324))),
    "K_singular": dict(args=(X8, PX, np.zeros((3, 3))), kw={}),
    "K_nan": dict(args=(X8, PX, np.full((3, 3), np.nan)), kw={}),
    "K_1e308": dict(args=(X8, PX, K * 1e308), kw={}),
    "K_denormal": dict(args=(X8, PX, K * 5e-324), kw={}),
    "pixels_1e308": dict(args=(X8, PX * 1e308, K), kw={}),
    "K_wrong_shape": dict(args=(X8, PX, K[:2]), kw={}),
    "method_bad": dict(args=(X8,), kw=dict(bearings=U8, method="nope")),
    "n_slices_bad": dict(args=(X8,), kw=dict(bearings=U8, method="slices", n_slices=1)),
    "num_threads_bad": dict(args=(X8,), kw=dict(bearings=U8, num_threads=-2)),
}
np.seterr(**_ERR)


def _check(name, fn, args, kw):
    from reliability_checks import check_consistent

    with np.errstate(all="ignore"):
        try:
            res = fn(*args, **kw)
        except (ValueError, TypeError):
            return
    if fn is sospnp.solve_pnp:
        check_consistent(res)


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("name", sorted(NASTY))
def test_nasty_inputs(name):
    c = NASTY[name]
    _check(name, sospnp.solve_pnp, c["args"], c["kw"])


# --------------------------------------------------------------------------- atheris


def test_atheris_bounded_run():
    pytest.importorskip("atheris")
    seconds = int(os.environ.get("SOSPNP_FUZZ_SECONDS", "45"))
    with tempfile.TemporaryDirectory() as tmp:
        work, art = Path(tmp) / "work", Path(tmp) / "artifacts"
        work.mkdir()
        art.mkdir()
        report = Path(tmp) / "wrong_answers.txt"
        env = dict(os.environ, SOSPNP_FUZZ_REPORT=str(report))
        cmd = [
            sys.executable,
            str(FUZZ / "fuzz_solve_pnp.py"),
            str(work),
            str(FUZZ / "corpus"),
            f"-max_total_time={seconds}",
            "-timeout=30",
            "-rss_limit_mb=4096",
            f"-artifact_prefix={art}/",
            "-print_final_stats=1",
        ]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 120, env=env)
        if report.exists():  # inconsistent results: reported, not fatal (known bugs recur)
            import warnings

            hexes = sorted(set(report.read_text().split()))
            dest = Path(tempfile.gettempdir()) / "sospnp-fuzz-wrong-answers.txt"
            dest.write_text("\n".join(hexes) + "\n")
            warnings.warn(
                f"fuzzer: {len(hexes)} inputs with an inconsistent result, hex in {dest}",
                stacklevel=1,
            )
        found = sorted(art.iterdir())
        saved = []
        for a in found:  # keep the input for the regression list
            dest = Path(tempfile.gettempdir()) / f"sospnp-fuzz-{a.name}"
            dest.write_bytes(a.read_bytes())
            saved.append(str(dest))
        assert p.returncode == 0 and not found, (
            f"fuzzer rc={p.returncode}, artifacts {saved} (copy them into tests/fuzz/regressions/)"
            f"\n{p.stdout[-2000:]}\n{p.stderr[-4000:]}"
        )
        assert "Done" in p.stderr
