"""Options of a certified solve, grouped as the C++ ``sospnp::SolveOptions`` groups them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from . import _core
from ._validation import (
    check_bool,
    check_count,
    check_formulation,
    check_gravity_call,
    check_method,
    check_num_threads,
    check_real,
)


@dataclass(frozen=True)
class SdpOptions:
    """The interior-point solver's settings (C++ ``sospnp::SdpOptions``): ``max_iterations``
    (>= 1, default 50), ``gap_tolerance`` (> 0, default 1e-12: stop when the duality gap of the
    normalised problem is below it), ``stall_tolerance`` (> 0, default 1e-8: a breakdown below
    this gap counts as converged), ``step_fraction`` (in (0, 1), default 0.98: the fraction of
    the step to the boundary of the PSD cone)."""

    max_iterations: int = 50
    gap_tolerance: float = 1e-12
    stall_tolerance: float = 1e-8
    step_fraction: float = 0.98

    def __post_init__(self) -> None:
        check_count(self.max_iterations, "sdp.max_iterations", 1)
        check_real(self.gap_tolerance, "sdp.gap_tolerance", positive=True)
        check_real(self.stall_tolerance, "sdp.stall_tolerance", positive=True)
        check_real(self.step_fraction, "sdp.step_fraction", lo=0.0, hi=1.0)


@dataclass(frozen=True)
class SolveOptions:
    """How the certified solvers solve: every field of the C++ ``sospnp::SolveOptions``
    (include/sospnp/types.h), accepted as ``options=`` by :func:`sospnp.solve_pnp`,
    :func:`sospnp.solve_pnp_batch`, :func:`sospnp.solve_generalized_pnp` and its batch,
    :meth:`sospnp.Rig.solve` and both LO-RANSACs (their certified re-solves). Immutable; checked
    once, here (sospnp._validation's rules).

    * ``method``: ``"auto"`` (default), ``"relaxation"``, ``"slices"`` or ``"lasserre"`` (see
      :func:`sospnp.solve_pnp`);
    * ``n_slices`` (>= 2, default 100): slices of Algorithm 2 (auto, slices);
    * ``num_threads`` (None: all cores): native threads for the slices; the result does not
      depend on it (in a batch: threads over problems);
    * ``fast_certificate`` (default True): certify-first (relaxation, auto); False runs the
      interior-point method the paper's way. The bound is rigorous either way;
    * ``formulation``: the SDP form of Algorithm 1's interior-point method, ``"image"`` (21
      variables, default) or ``"moment"`` (34 variables, the paper's); same bound;
    * ``certify_abs_tolerance`` (>= 0, default 1e-9), ``certify_rel_tolerance`` (>= 0, default
      1e-6): certified iff ``gap <= abs * cost_scale + rel * cost``;
    * ``max_wedges`` (>= 0, default 64): SDPs at most in the wedge branch and bound (auto, where
      Algorithm 1 is not tight); ``max_depth_constraints`` (>= 0, default 7): depth constraints
      at most in the in-front bound (auto, global minimum behind the camera);
    * ``sdp``: a :class:`SdpOptions` (the interior-point solver).

    ``solve_pnp(X, x, K, options=opts)`` is ``solve_pnp(X, x, K, method=opts.method, ...)``; use
    ``dataclasses.replace(opts, method="slices")`` for a variant.
    """

    method: str = "auto"
    n_slices: int = 100
    num_threads: int | None = None
    fast_certificate: bool = True
    formulation: str = "image"
    certify_abs_tolerance: float = 1e-9
    certify_rel_tolerance: float = 1e-6
    max_wedges: int = 64
    max_depth_constraints: int = 7
    sdp: SdpOptions = field(default_factory=SdpOptions)
    _native: ClassVar[Any]  # the checked C++ struct, set per instance in __post_init__

    def __post_init__(self) -> None:
        check_method(self.method)
        check_count(self.n_slices, "n_slices", 2)
        threads = check_num_threads(self.num_threads)
        check_bool(self.fast_certificate, "fast_certificate")
        check_formulation(self.formulation)
        abs_tol = check_real(self.certify_abs_tolerance, "certify_abs_tolerance", nonnegative=True)
        rel_tol = check_real(self.certify_rel_tolerance, "certify_rel_tolerance", nonnegative=True)
        check_count(self.max_wedges, "max_wedges", 0)
        check_count(self.max_depth_constraints, "max_depth_constraints", 0)
        if not isinstance(self.sdp, SdpOptions):
            raise TypeError(f"sdp: expected a sospnp.SdpOptions, got {type(self.sdp).__name__}")
        s = self.sdp
        native = _core.SolveOptionsNative(
            self.method,
            self.formulation,
            int(self.n_slices),
            threads,
            bool(self.fast_certificate),
            abs_tol,
            rel_tol,
            int(self.max_wedges),
            int(self.max_depth_constraints),
            int(s.max_iterations),
            float(s.gap_tolerance),
            float(s.stall_tolerance),
            float(s.step_fraction),
        )
        object.__setattr__(self, "_native", native)

    def __reduce__(self):  # the native struct does not pickle; it is rebuilt
        return (
            SolveOptions,
            (
                self.method,
                self.n_slices,
                self.num_threads,
                self.fast_certificate,
                self.formulation,
                self.certify_abs_tolerance,
                self.certify_rel_tolerance,
                self.max_wedges,
                self.max_depth_constraints,
                self.sdp,
            ),
        )


DEFAULT = SolveOptions()
_DEFAULT_NATIVE = DEFAULT._native
_AUTO, _N_SLICES = "auto", 100  # the default objects themselves ("auto" interned, 100 a small int)
_cache: dict = {(DEFAULT.method, DEFAULT.n_slices, None, True): _DEFAULT_NATIVE}


def native_options(
    options: SolveOptions | None,
    method: str = "auto",
    n_slices: int = 100,
    num_threads: int | None = None,
    fast_certificate: bool = True,
) -> Any:
    """The native options of a call (a ``_core.SolveOptionsNative``): ``options`` (a
    SolveOptions) or the keyword form, checked once per distinct combination (a small cache
    keyed by exact types, so 100.0 or True never pass for an integer). The keywords must keep
    their defaults when ``options`` is given."""
    if (
        options is None
        and method is _AUTO
        and n_slices is _N_SLICES
        and num_threads is None
        and fast_certificate is True
    ):
        return _DEFAULT_NATIVE  # every default, by identity (the call of most solves)
    if options is None:
        if (
            type(method) is str
            and type(n_slices) is int
            and type(fast_certificate) is bool
            and (num_threads is None or type(num_threads) is int)
        ):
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
    if not (
        type(method) is str
        and method == "auto"
        and type(n_slices) is int
        and n_slices == 100
        and num_threads is None
        and fast_certificate is True
    ):
        raise ValueError(
            "options: give options= or the keyword arguments method=, n_slices=, "
            "num_threads=, fast_certificate=, not both"
        )
    return options._native


def native_gravity(gravity: Any, refine: Any = None) -> Any:
    """``gravity`` of a solve by its rule (sospnp._validation.check_gravity_call: None, or a
    GravityPrior, not with refine='lm') -> a GravityPriorNative, or None."""
    g = check_gravity_call(gravity, refine)
    return None if g is None else _core.GravityPriorNative(*g)
