"""Options of a certified solve, grouped as the C++ ``sospnp::SolveOptions`` groups them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from . import _core
from ._validation import FORMULATIONS, check_bool, check_count, check_method


@dataclass(frozen=True)
class SolveOptions:
    """How :func:`sospnp.solve_pnp` (and :func:`sospnp.solve_pnp_batch`) solve: the fields of the
    C++ ``sospnp::SolveOptions`` (include/sospnp/types.h). Immutable; checked once, here.

    * ``method``: ``"auto"`` (default), ``"relaxation"``, ``"slices"`` or ``"lasserre"`` (see
      :func:`sospnp.solve_pnp`);
    * ``n_slices`` (>= 2, default 100): slices of Algorithm 2 (auto, slices);
    * ``num_threads`` (None: all cores): native threads for the slices; the result does not
      depend on it (in the batch: threads over problems);
    * ``fast_certificate`` (default True): certify-first (relaxation, auto); False runs the
      interior-point method the paper's way. The bound is rigorous either way;
    * ``formulation``: the SDP form of Algorithm 1's interior-point method, ``"image"`` (21
      variables, default) or ``"moment"`` (34 variables, the paper's); same bound.

    ``solve_pnp(X, x, K, options=opts)`` is ``solve_pnp(X, x, K, method=opts.method, ...)``; use
    ``dataclasses.replace(opts, method="slices")`` for a variant.
    """

    method: str = "auto"
    n_slices: int = 100
    num_threads: int | None = None
    fast_certificate: bool = True
    formulation: str = "image"
    _native: ClassVar[Any]  # the checked C++ struct, set per instance in __post_init__

    def __post_init__(self) -> None:
        check_method(self.method)
        check_count(self.n_slices, "n_slices", 2)
        threads = check_count(self.num_threads, "num_threads", 0, allow_none=True)
        check_bool(self.fast_certificate, "fast_certificate")
        if not isinstance(self.formulation, str) or self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation: expected one of {FORMULATIONS}, "
                             f"got {self.formulation!r}")
        native = _core.SolveOptionsNative(self.method, self.formulation, int(self.n_slices),
                                          threads, bool(self.fast_certificate))
        object.__setattr__(self, "_native", native)

    def __reduce__(self):  # the native struct does not pickle; it is rebuilt
        return (SolveOptions, (self.method, self.n_slices, self.num_threads,
                               self.fast_certificate, self.formulation))


DEFAULT = SolveOptions()
_cache: dict = {(DEFAULT.method, DEFAULT.n_slices, None, True): DEFAULT._native}


def native_options(options, method, n_slices, num_threads, fast_certificate):
    """The native options of a call: ``options`` (a SolveOptions) or the keyword form, checked
    once per distinct combination (a small cache keyed by exact types, so 100.0 or True never
    pass for an integer)."""
    if options is None:
        if (type(method) is str and type(n_slices) is int and type(fast_certificate) is bool
                and (num_threads is None or type(num_threads) is int)):
            key = (method, n_slices, num_threads, fast_certificate)
            native = _cache.get(key)
            if native is None:
                native = SolveOptions(method, n_slices, num_threads, fast_certificate)._native
                if len(_cache) < 256:
                    _cache[key] = native
            return native
        return SolveOptions(method, n_slices, num_threads, fast_certificate)._native
    if not isinstance(options, SolveOptions):
        raise TypeError(f"options: expected a sospnp.SolveOptions, got {type(options).__name__}")
    if not (type(method) is str and method == "auto" and type(n_slices) is int and n_slices == 100
            and num_threads is None and fast_certificate is True):
        raise ValueError("options: give options= or the keyword arguments method=, n_slices=, "
                         "num_threads=, fast_certificate=, not both")
    return options._native
