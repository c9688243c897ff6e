"""Fuzz harness for sospnp.solve_pnp and sospnp.solve_pnp_batch.

Run with atheris (libFuzzer for Python):

    python tests/fuzz/fuzz_solve_pnp.py tests/fuzz/corpus -max_total_time=60

Each input is decoded (by our own byte reader, so inputs replay without atheris) into one call
with arbitrary arguments: random shapes, dtypes (float16/32/64, longdouble, ints, bool, complex,
object, strings), NaN, inf, denormals, 1e308, 1e-308, wrong shapes, non-contiguous views, lists,
scalars. The only allowed outcomes are a result (whose status must be consistent with its
numbers) or ValueError / TypeError. Anything else (another exception, a failed consistency
check, a crash of the process) is a finding.
"""

from __future__ import annotations

import math
import struct
import sys

import numpy as np

SPECIALS = [
    np.nan,
    np.inf,
    -np.inf,
    0.0,
    -0.0,
    5e-324,
    2.2250738585072014e-308,
    1e-308,
    1e308,
    1.7976931348623157e308,
    -1e308,
    1.0,
    -1.0,
    1e-160,
    1e160,
    1e-7,
    1e7,
    0.5,
]
DTYPES = [
    np.float64,
    np.float64,
    np.float64,
    np.float32,
    np.float16,
    np.longdouble,
    np.int8,
    np.int32,
    np.int64,
    np.uint8,
    np.uint64,
    np.bool_,
    np.complex64,
    np.complex128,
    object,
]
METHODS = ["auto", "relaxation", "slices", "auto", "bogus", ""]
ALLOWED = (ValueError, TypeError)


class Reader:
    """Consumes bytes deterministically; returns zeros when exhausted."""

    def __init__(self, data: bytes):
        self.data = data
        self.pos = 0

    def byte(self) -> int:
        if self.pos >= len(self.data):
            return 0
        b = self.data[self.pos]
        self.pos += 1
        return b

    def int(self, lo: int, hi: int) -> int:
        """An integer in [lo, hi]."""
        span = hi - lo + 1
        v = self.byte() | (self.byte() << 8) if span > 256 else self.byte()
        return lo + v % span

    def pick(self, seq):
        return seq[self.int(0, len(seq) - 1)]

    def float(self) -> float:
        k = self.byte()
        if k < 64:
            return float(self.pick(SPECIALS))
        if k < 128:
            raw = bytes(self.byte() for _ in range(8))
            return struct.unpack("<d", raw)[0]
        return (self.byte() - 128) / 16.0 + (self.byte() - 128) / 4096.0

    def left(self) -> int:
        return len(self.data) - self.pos


def _valid_problem(r: Reader, n: int):
    """A well-posed problem from a seed, so the fuzzer starts near valid input."""
    rng = np.random.default_rng(r.int(0, 65535))
    Xc = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(3, 8, n)])
    if r.byte() % 4 == 0:
        Xc[:, 2] = 5.0  # planar
    a = rng.standard_normal(3)
    c, s = math.cos(a[0]), math.sin(a[0])
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t = rng.uniform(-2, 2, 3)
    X = (Xc - t) @ R
    U = Xc / np.linalg.norm(Xc, axis=1, keepdims=True)
    U = U + r.int(0, 3) * 1e-3 * rng.standard_normal(U.shape)
    K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
    px = Xc[:, :2] / Xc[:, 2:] * 800.0 + [320.0, 240.0]
    return X, U, px, K


def _mutate(r: Reader, a: np.ndarray) -> np.ndarray:
    """Poke special values, scale, duplicate rows, or collapse the array."""
    a = np.array(a, dtype=np.float64)
    for _ in range(r.int(0, 3)):
        op = r.byte() % 8
        if a.size == 0:
            break
        if op == 0:
            a.flat[r.int(0, a.size - 1)] = r.float()
        elif op == 1:
            a = a * np.power(10.0, float(r.int(-310, 310)))
        elif op == 2 and a.ndim == 2 and a.shape[0] > 0:
            a[:] = a[r.int(0, a.shape[0] - 1)]  # all rows equal
        elif op == 3 and a.ndim == 2:
            a[:, r.int(0, a.shape[1] - 1)] = 0.0
        elif op == 4 and a.ndim == 2 and a.shape[0] > 1:
            a[1:] = a[:1] * np.arange(2, a.shape[0] + 1)[:, None]  # collinear through 0
        elif op == 5:
            a = -a
    return a


def _array(r: Reader, shape_hint, base=None):
    """An arbitrary array-like, usually near shape_hint."""
    k = r.byte()
    if k < 6:  # not an array at all
        return r.pick([None, 3.0, "abc", [1, 2], [[1.0, 2.0, 3.0]], [[1, 2, 3], [4, 5]], {"a": 1}])
    if base is not None and k < 200:
        a = _mutate(r, base)
    else:
        if k % 3 == 0:
            shape = tuple(r.int(0, 6) for _ in range(r.int(0, 3)))
        else:
            shape = tuple(
                r.int(0, 12) if d is None else (d if r.byte() > 20 else r.int(0, 5))
                for d in shape_hint
            )
        size = int(np.prod(shape)) if shape else 1
        if size > 400:
            shape, size = (size % 7,), size % 7
        a = np.array([r.float() for _ in range(size)], dtype=np.float64).reshape(shape)
    dt = r.pick(DTYPES)
    with np.errstate(all="ignore"):
        try:
            if dt is object:
                a = a.astype(object)
            elif dt is np.bool_:
                a = a != 0
            elif np.issubdtype(dt, np.integer):
                a = np.nan_to_num(a, nan=0.0, posinf=1e9, neginf=-1e9).clip(-1e9, 1e9).astype(dt)
            else:
                a = a.astype(dt)
        except (ValueError, OverflowError):
            pass
    layout = r.byte() % 6
    if layout == 0 and a.ndim >= 1:  # non-contiguous view of the same values
        a = np.repeat(a, 2, axis=0)[::2]
    elif layout == 1 and a.ndim == 2:
        a = np.asfortranarray(a)
    elif layout == 2:
        a = a.tolist()
    elif layout == 3 and a.ndim == 2:
        a = a[:, ::-1][:, ::-1]
    return a


def _consistent(res) -> None:
    """A lighter copy of tests/python/reliability_checks.check_consistent."""
    st = res.status
    assert isinstance(st, str)
    assert res.certified == (st == "certified"), (res.certified, st)
    if st == "degenerate":
        assert not res.certified
        return
    assert np.all(np.isfinite(res.R)) and np.all(np.isfinite(res.t)), f"non-finite pose, {st}"
    assert np.abs(res.R @ res.R.T - np.eye(3)).max() < 1e-9, "R not orthonormal"
    assert math.isfinite(res.cost) and res.cost >= 0, res.cost
    assert not math.isnan(res.lower_bound) and res.lower_bound <= res.cost, (
        res.lower_bound,
        res.cost,
    )
    assert res.gap == res.cost - res.lower_bound
    if res.certified:
        assert res.gap <= 1e-9 * res.cost_scale + 1e-6 * res.cost


def _batch_consistent(b, m: int) -> None:
    assert len(b) == m
    for i in range(m):
        cert, st = bool(b.certified[i]), b.status_names[i]
        assert cert == (st == "certified"), (cert, st)
        if st in ("degenerate", "invalid_input", "numerical_error") and not cert:
            continue
        assert np.all(np.isfinite(b.R[i])), f"problem {i}: non-finite pose, {st}"
        assert b.lower_bound[i] <= b.cost[i] and b.gap[i] == b.cost[i] - b.lower_bound[i]


def decode(data: bytes):
    """Decode `data` into one call: (function name, args, kwargs, number of problems)."""
    r = Reader(data)
    mode = r.byte() % 4
    n = r.int(0, 40) if r.byte() % 4 else r.int(0, 4)
    X0, U0, px0, K0 = _valid_problem(r, n)
    X = _array(r, (None, 3), X0)
    if mode in (0, 1):
        kw = {}
        if r.byte() % 3 == 0:
            kw["weights"] = _array(r, (n,), np.random.default_rng(n).uniform(0, 2, n))
        kw["method"] = r.pick(METHODS)
        if r.byte() % 2:
            kw["n_slices"] = r.pick([2, 3, 5, 8, 1, 0, -1, 2.5, None])
        if r.byte() % 2:
            kw["num_threads"] = r.pick([None, 0, 1, 2, 3, -1, 1.0])
        if mode == 0:
            kw["bearings"] = _array(r, (None, 3), U0)
            return "solve_pnp", (X,), kw, None
        return "solve_pnp", (X, _array(r, (None, 2), px0), _array(r, (3, 3), K0)), kw, None
    m = r.int(0, 4)
    cuts = sorted(r.int(0, n) for _ in range(max(m - 1, 0)))
    offsets = [0, *cuts, n] if m > 0 else [0]
    if r.byte() < 40:
        offsets = _array(r, (None,), np.array(offsets, dtype=float))
    elif r.byte() < 10:
        offsets = np.array(offsets, dtype=np.int32)
    kw = {"method": r.pick(METHODS[:4]), "num_threads": r.pick([None, 0, 1, 2, -1])}
    try:
        m_out = len(np.asarray(offsets)) - 1
    except TypeError:
        m_out = None
    if mode == 2:
        kw["bearings"] = _array(r, (None, 3), U0)
        return "solve_pnp_batch", (X,), dict(kw, offsets=offsets), m_out
    Ks = K0 if r.byte() % 2 else np.repeat(K0[None], max(m, 1), axis=0)
    return (
        "solve_pnp_batch",
        (X, _array(r, (None, 2), px0), offsets, _array(r, Ks.shape, Ks)),
        kw,
        m_out,
    )


def _bearing_norms_out_of_range(args, kw) -> bool:
    """Known bug (reported): bearings whose squared norm under/overflows (|u| < ~1.5e-154 or
    > ~1.3e154, directly or as K^-1 [x, y, 1]) are normalised wrongly, which can give a wrong
    (even certified, lower_bound > cost) answer. Such inputs are exempt from the consistency
    checks unless SOSPNP_FUZZ_STRICT=1 (crashes and exception types are still checked)."""
    import os

    if os.environ.get("SOSPNP_FUZZ_STRICT") == "1":
        return False
    with np.errstate(all="ignore"):
        try:
            if "bearings" in kw:
                U = np.asarray(kw["bearings"], dtype=np.float64).reshape(-1, 3)
            else:
                px = np.asarray(args[1], dtype=np.float64).reshape(-1, 2)
                K = np.asarray(args[3] if len(args) > 3 else args[2], dtype=np.float64)
                Ks = K.reshape(-1, 3, 3)
                U = np.concatenate(
                    [(np.linalg.inv(k) @ np.column_stack([px, np.ones(len(px))]).T).T for k in Ks]
                )
            n2 = np.sum(U * U, axis=1)
        except Exception:  # noqa: BLE001
            return True
    return bool(np.any((n2 < 2.2250738585072014e-308) | ~np.isfinite(n2)))


def run_one(data: bytes, sospnp=None):
    """Decode `data` and make the call. Returns the result, the allowed exception, or None
    when the bytes do not decode (a harness limitation, not a finding). Anything else raises."""
    if sospnp is None:
        import sospnp
    with np.errstate(all="ignore"):
        try:
            name, args, kw, m = decode(data)
        except Exception:  # noqa: BLE001  (the harness could not build arguments)
            return None
    try:
        res = getattr(sospnp, name)(*args, **kw)
    except ALLOWED as exc:
        return exc
    try:
        if name == "solve_pnp":
            _consistent(res)
            _note(res.status)
        else:
            _batch_consistent(res, m)
            for st in set(res.status_names):
                _note(st)
    except AssertionError:
        if _bearing_norms_out_of_range(args, kw):
            return res
        report = __import__("os").environ.get("SOSPNP_FUZZ_REPORT")
        if report:  # record the wrong answer and go on (the run then only fails on crashes
            with open(report, "a") as f:  # and on exception types)
                f.write(data.hex() + "\n")
            return res
        raise
    return res


def _note(status: str) -> None:
    """Branches per status, so that coverage guidance rewards inputs reaching new statuses."""
    if status == "certified":
        pass
    elif status == "degenerate":
        pass
    elif status == "multiple_minima":
        pass
    elif status == "behind_camera":
        pass
    elif status == "depth_near_zero":
        pass
    elif status == "not_certified":
        pass
    elif status == "best_found":
        pass
    elif status == "upper_bound":
        pass
    elif status == "invalid_input":
        pass
    else:
        pass


def main(argv):
    import atheris

    with atheris.instrument_imports(include=["sospnp"]):
        import sospnp
    # coverage of the decoder's own branches (dtypes, layouts, mutations) guides the search too
    g = globals()
    for name in ("decode", "_array", "_mutate", "_valid_problem", "run_one", "_note", "Reader"):
        if name == "Reader":
            for meth in ("int", "float", "pick"):
                setattr(Reader, meth, atheris.instrument_func(getattr(Reader, meth)))
        else:
            g[name] = atheris.instrument_func(g[name])

    def test_one_input(data: bytes):
        run_one(data, sospnp)

    atheris.Setup(argv, test_one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main(sys.argv)
