"""Ctrl-C stops a long native call promptly (python/bindings/interruptible.h): SIGINT during a
batch (or a slices solve with its threads) raises KeyboardInterrupt long before the call would
have ended, and the process stays usable: the next calls give the results of a fresh process.

The bound is behavioural, not a timing test: the call is sized to run for several seconds and the
interrupt must arrive within 1.5 s of the signal (the design polls every 20 ms and stops after
the problem or slice in progress, a few ms)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child: POSIX")

MARGIN_S = 1.5

# The child: builds the problems, says "go", runs the long call; on KeyboardInterrupt prints when
# it caught it (time.monotonic: one clock for parent and child on Linux and macOS) and the
# results of a short batch and of a slices solve (threads), run after it in the same process.
CHILD = r"""
import json, sys, time
import numpy as np
import sospnp

def problems(m, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (m * 8, 3))
    x = rng.uniform(200, 440, (m * 8, 2))
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    return X, x, np.arange(0, 8 * m + 1, 8), K

def after():
    X, x, off, K = problems(40, 1)
    b = sospnp.solve_pnp_batch(X, x, off, K, method="slices", num_threads=2)
    s = sospnp.solve_pnp(X[:8], x[:8], K, method="slices", num_threads=2)
    return {"batch_R": b.R.tolist(), "batch_cost": b.cost.tolist(),
            "batch_status": b.status.tolist(), "slices_R": s.R.tolist(), "slices_cost": s.cost}

mode = sys.argv[1]
if mode == "fresh":
    print(json.dumps(after()))
    sys.exit(0)
if mode == "own_handler":  # a handler of the program's own: the call runs to its end
    import signal
    seen = []
    signal.signal(signal.SIGINT, lambda *a: seen.append(time.monotonic()))
    X, x, off, K = problems(40000, 0)
    print("go", flush=True)
    res = sospnp.solve_pnp_batch(X, x, off, K, method="relaxation", num_threads=2)
    print(json.dumps({"n": len(res), "unsolved": int((res.status == 5).sum()), "seen": len(seen)}))
    sys.exit(0)
X, x, off, K = problems(200000, 0)
print("go", flush=True)
t0 = time.monotonic()
try:
    if mode == "batch":
        sospnp.solve_pnp_batch(X, x, off, K, method="slices", num_threads=2)
    elif mode == "ransac":  # pure outliers, a tight threshold: every iteration (3-10 s)
        from sospnp.robust import estimate_pose_ransac
        estimate_pose_ransac(X[:200] + [0, 0, 5], x[:200], K, threshold_px=0.5,
                             max_iterations=300_000)
    else:  # one slices solve, a huge number of slices over the pool's threads
        sospnp.solve_pnp(X[:8], x[:8], K, method="slices", n_slices=3_000_000, num_threads=2)
    print(json.dumps({"finished": time.monotonic() - t0}))
except KeyboardInterrupt:
    print(json.dumps({"caught": time.monotonic(), "after": after()}))
"""


def _run(mode, signal_after=1.0):
    p = subprocess.Popen(
        [sys.executable, "-c", CHILD, mode],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout.readline().strip() == "go", p.stderr.read()
        time.sleep(signal_after)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    return sent, json.loads(out)


def _fresh():
    out = subprocess.run(
        [sys.executable, "-c", CHILD, "fresh"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    return json.loads(out)


# ransac: the LO-RANSAC loop checks interruption_point() once per sample (lo_ransac.cc).
@pytest.mark.parametrize("mode", ["batch", "slices", "ransac"])
def test_ctrl_c_stops_a_long_call_and_the_process_stays_usable(mode):
    sent, got = _run(mode)
    assert "caught" in got, f"the call ran to its end ({got}) instead of stopping"
    assert got["caught"] - sent < MARGIN_S, f"KeyboardInterrupt {got['caught'] - sent:.2f} s late"
    fresh = _fresh()
    after = got["after"]
    assert after["batch_status"] == fresh["batch_status"]
    np.testing.assert_allclose(after["batch_R"], fresh["batch_R"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(after["batch_cost"], fresh["batch_cost"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(after["slices_R"], fresh["slices_R"], rtol=0, atol=1e-12)
    assert after["slices_cost"] == pytest.approx(fresh["slices_cost"], rel=1e-12)


def test_ctrl_c_in_sospnp_batch_writes_nothing_and_exits_130(tmp_path):
    rng = np.random.default_rng(3)
    m = 100_000
    fin = tmp_path / "big.npz"
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    np.savez(
        fin,
        points3d=rng.uniform(-1, 1, (8 * m, 3)),
        points2d=rng.uniform(200, 440, (8 * m, 2)),
        offsets=np.arange(0, 8 * m + 1, 8),
        K=K,
    )
    out = tmp_path / "out.npz"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sospnp",
            "batch",
            str(fin),
            str(out),
            "--method",
            "slices",
            "--threads",
            "2",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(2.0)  # the import, the read, then well inside the solve
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        ended = time.monotonic()
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err
    assert ended - sent < 5.0, f"exited {ended - sent:.1f} s after Ctrl-C"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["big.npz"]  # no output, no .part


def test_a_handler_of_the_program_s_own_still_runs_and_the_call_completes():
    """Only Python's default SIGINT handler (KeyboardInterrupt) stops a call; a program with a
    handler of its own gets its handler called and the complete result."""
    _, got = _run("own_handler", signal_after=0.5)
    assert got == {"n": 40000, "unsolved": 0, "seen": 1}
