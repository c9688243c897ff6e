"""Every field of the C++ option structs (include/sospnp/types.h: SolveOptions, SdpOptions) is a
field of the Python dataclass of the same name and reaches C++ with the value set in Python.

The field list is read from the header itself, so a field added in C++ and forgotten in
python/sospnp/options.py fails here. The numeric fields are read back from the native struct
(SolveOptionsNative.fields); method and formulation (enumerations, not in ``fields``) and the
two budgets max_wedges / max_depth_constraints are checked by what the solve then does."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")

TYPES_H = Path(__file__).resolve().parents[2] / "include" / "sospnp" / "types.h"


def cpp_fields(struct):
    """The data members of ``struct`` in types.h: (type, name) in declaration order."""
    text = TYPES_H.read_text()
    body = re.search(r"struct\s+" + struct + r"\s*\{(.*?)\n\};", text, re.S).group(1)
    out = []
    for line in body.splitlines():
        line = line.split("//")[0].strip()
        m = re.match(r"^([A-Za-z_][\w:<>]*)\s+([A-Za-z_]\w*)\s*(=[^;]*)?;$", line)
        if m:
            out.append((m.group(1), m.group(2)))
    return out


def test_header_parse_sees_the_fields():
    """The parser itself: the header's known fields are found (else the test below is empty)."""
    names = [n for _, n in cpp_fields("SolveOptions")]
    assert {"method", "sdp", "max_wedges", "max_depth_constraints"} <= set(names)
    assert [n for _, n in cpp_fields("SdpOptions")] == [
        "max_iterations",
        "gap_tolerance",
        "stall_tolerance",
        "step_fraction",
    ]


@pytest.mark.parametrize(
    "struct,cls", [("SolveOptions", "SolveOptions"), ("SdpOptions", "SdpOptions")]
)
def test_every_cpp_field_is_a_python_field(struct, cls):
    py = {f.name for f in dataclasses.fields(getattr(sospnp, cls))}
    missing = [n for _, n in cpp_fields(struct) if n not in py]
    assert not missing, f"C++ {struct} fields not settable from Python: {missing}"


# A non-default value per numeric field, and the name it has in SolveOptionsNative.fields.
NUMERIC = {
    "n_slices": 37,
    "num_threads": 3,
    "fast_certificate": False,
    "certify_abs_tolerance": 3e-8,
    "certify_rel_tolerance": 2e-5,
    "max_wedges": 11,
    "max_depth_constraints": 2,
}
SDP = {"max_iterations": 17, "gap_tolerance": 3e-11, "stall_tolerance": 2e-7, "step_fraction": 0.9}


def test_every_numeric_field_reaches_the_native_struct():
    handled = set(NUMERIC) | {"method", "formulation", "sdp"}
    assert {n for _, n in cpp_fields("SolveOptions")} == handled  # a new field: add it here
    assert {n for _, n in cpp_fields("SdpOptions")} == set(SDP)
    opts = sospnp.SolveOptions(**NUMERIC, sdp=sospnp.SdpOptions(**SDP))
    f = opts._native.fields
    for name, value in NUMERIC.items():
        assert f[name] == value, name
    for name, value in SDP.items():
        assert f["sdp_" + name] == value, name
    # the defaults are the header's
    d = sospnp.SolveOptions()._native.fields
    assert (d["n_slices"], d["max_wedges"], d["max_depth_constraints"]) == (100, 64, 7)
    assert (d["certify_abs_tolerance"], d["certify_rel_tolerance"]) == (1e-9, 1e-6)


def _scene(seed, n=12):
    rng = np.random.default_rng(seed)
    Xc = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(4, 7, n)])
    U = Xc + rng.normal(0, 0.01, Xc.shape)
    return Xc - [0.2, -0.1, 0.3], U


def test_method_and_formulation_reach_cpp():
    X, U = _scene(1)
    slices = sospnp.solve_pnp(X, bearings=U, options=sospnp.SolveOptions(method="slices"))
    assert slices.lower_bound == -np.inf and slices.n_slices == 100 and slices.iterations == 0
    base = dict(method="relaxation", fast_certificate=False)
    image = sospnp.solve_pnp(X, bearings=U, options=sospnp.SolveOptions(**base))
    moment = sospnp.solve_pnp(
        X, bearings=U, options=sospnp.SolveOptions(**base, formulation="moment")
    )
    assert image.certified and moment.certified and image.n_slices == 0
    # two different SDPs (21 vs 34 variables): same optimum, not the same iterates
    assert abs(image.cost - moment.cost) <= 1e-9 * image.cost_scale
    assert (image.iterations, image.gamma) != (moment.iterations, moment.gamma)


def _behind_scene():
    """A scene whose Eq. (1) minimum is behind the camera and whose in-front proof needs a
    depth constraint (the first of the sweep's hard scenes with an in_front certificate)."""
    import in_front_oracle as F

    for seed in range(200):
        X, pix, K, _ = F.hard_scene(seed)
        res = sospnp.solve_pnp(X, pix, K)
        if res.certificate == "in_front" and res.n_sdps > 1:
            return X, pix, K, res
    pytest.fail("no in_front scene among the first 200 hard scenes")


def test_max_depth_constraints_and_max_wedges_reach_cpp():
    X, pix, K, res = _behind_scene()
    none = sospnp.solve_pnp(X, pix, K, options=sospnp.SolveOptions(max_depth_constraints=0))
    assert not none.certified and none.status in ("behind_camera", "depth_near_zero")
    assert none.n_sdps < res.n_sdps
    # wedges: a non-tight fixture instance that the default budget certifies by wedges
    doc = json.loads((Path(__file__).resolve().parent / "data" / "nontight.json").read_text())
    for inst in doc["instances"]:
        Xn, Un = np.asarray(inst["points3d"], float), np.asarray(inst["bearings"], float)
        full = sospnp.solve_pnp(Xn, bearings=Un)
        if full.certificate != "wedges":
            continue
        zero = sospnp.solve_pnp(Xn, bearings=Un, options=sospnp.SolveOptions(max_wedges=0))
        assert zero.certificate != "wedges" and zero.n_sdps < full.n_sdps
        return
    pytest.fail("no wedges certificate on the non-tight fixture")
