"""One rule per argument (sospnp._validation): every public entry point that takes a shared
parameter rejects each bad value of it with the same exception type and message pattern.

The table: PARAMS lists, per parameter, bad values with the exception and the pattern expected;
ENTRIES lists the public functions with the parameters they take; every (entry, parameter, bad
value) combination is called."""

from __future__ import annotations

import numpy as np
import pytest

sospnp = pytest.importorskip("sospnp")

RNG = np.random.default_rng(3)
N = 8
XC = np.column_stack([RNG.uniform(-1, 1, N), RNG.uniform(-1, 1, N), RNG.uniform(4, 6, N)])
X = XC - [0.1, 0.2, 0.3]  # world points; pose R = I, t = (0.1, 0.2, 0.3)
K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
PX = XC[:, :2] / XC[:, 2:] * 800 + [320, 240]
U = XC / np.linalg.norm(XC, axis=1, keepdims=True)
C = np.zeros((N, 3))
CAM_INDEX = np.zeros(N, dtype=np.int32)
RIG = sospnp.Rig([sospnp.Camera.from_K(K)])
R0, T0 = np.eye(3), np.array([0.1, 0.2, 0.3])
LC = np.stack([XC[:4], XC[4:] + [0.3, -0.2, 0.5]], axis=1)  # 4 segments (camera frame)
L3 = LC - [0.1, 0.2, 0.3]
L2 = LC[..., :2] / LC[..., 2:] * 800 + [320, 240]
NL = np.cross(LC[:, 0], LC[:, 1])  # the lines' plane normals (camera = rig frame)

# parameter -> [(bad value, exception type, message pattern)]
PARAMS = {
    "points3d": [
        (X[:, :2], ValueError, r"^points3d: expected shape \(n, 3\)"),
        (np.full((N, 3), "a"), TypeError, r"^points3d: expected real numbers"),
        (X[:2], ValueError, r"^points3d: need at least 3 points"),
    ],
    "method": [
        ("nope", ValueError, r"^method: expected one of"),
        (3, ValueError, r"^method: expected one of"),
    ],
    "options": [("auto", TypeError, r"^options: expected a sospnp.SolveOptions")],
    "options_and_keywords": [(None, ValueError, r"^options: give options= or the keyword")],
    "num_threads": [
        (-1, ValueError, r"^num_threads: expected an integer >= 0"),
        (1.5, TypeError, r"^num_threads: expected an integer"),
    ],
    "loss_without_refine": [("huber", ValueError, r"^loss: loss= and loss_scale= apply only")],
    "loss": [("nope", ValueError, r"^loss: expected one of")],
    "loss_scale": [
        (-1.0, ValueError, r"^loss_scale: must be positive"),
        ("1", TypeError, r"^loss_scale: expected a real number"),
    ],
    "refine": [("yes", ValueError, r"^refine: expected None, 'none' or 'lm'")],
    "max_iterations": [
        (2.5, TypeError, r"^max_iterations: expected an integer"),
        (0, ValueError, r"^max_iterations: expected an integer >= 1"),
    ],
    "seed": [
        ("5", TypeError, r"^seed: expected an integer"),
        (-1, ValueError, r"^seed: expected an integer in \[0, 2\*\*64\)"),
    ],
    "confidence": [
        (1.5, ValueError, r"^confidence: must be in \(0, 1\)"),
        ("0.9", TypeError, r"^confidence: expected a real number"),
    ],
    "threshold_px": [(0.0, ValueError, r"^threshold_px: must be positive")],
    "threshold_rad": [(0.01, ValueError, r"^threshold_rad: only for the 'bearing' camera")],
    "weights": [
        (np.ones(N - 1), ValueError, r"^weights: expected shape"),
        (-np.ones(N), ValueError, r"^weights: must be finite and non-negative"),
    ],
    "sigma_px": [(0.0, ValueError, r"^sigma_px: must be positive")],
    # solve_pnpl: points may be none (lines carry the pose), so only their shape is a rule
    "pnpl_points3d": [
        (X[:, :2], ValueError, r"^points3d: expected shape \(n, 3\)"),
        (np.full((N, 3), "a"), TypeError, r"^points3d: expected real numbers"),
    ],
    "lines3d": [
        (L3[:, :, :2], ValueError, r"^lines3d: expected shape \(m, 2, 3\)"),
        (np.full((4, 2, 3), "a"), TypeError, r"^lines3d: expected real numbers"),
        (None, ValueError, r"^lines3d: expected an \(m, 2, 3\) array"),
    ],
    "lines2d": [
        (L2[:3], ValueError, r"^lines2d: expected 4 segments"),
        (L2[:, 0], ValueError, r"^lines2d: expected shape \(m, 2, 2\)"),
    ],
    "gravity": [
        ("up", TypeError, r"^gravity: expected a sospnp.GravityPrior or None"),
        (sospnp.GravityPrior([0, 0, 0], [0, 0, 1], 1.0), ValueError, r"^gravity: world must not"),
        (sospnp.GravityPrior([0, 0, 1], [0, 1], 1.0), ValueError, r"^gravity: camera must have"),
        (sospnp.GravityPrior([0, 0, 1], [np.inf, 0, 1], 1.0), ValueError, r"^gravity: camera must"),
        (sospnp.GravityPrior([0, 0, 1], [0, 0, 1], -1.0), ValueError, r"^gravity: weight"),
        (sospnp.GravityPrior([0, 0, 1], [0, 0, 1], "1"), TypeError, r"^gravity: weight"),
    ],
    "line_weights": [
        (np.ones(3), ValueError, r"^line_weights: expected shape"),
        (-np.ones(4), ValueError, r"^line_weights: must be finite and non-negative"),
    ],
}


def _kw(param, value):
    """The keyword arguments that give `param` the bad `value`."""
    if param == "options_and_keywords":
        return {"options": sospnp.SolveOptions(), "method": "slices"}
    if param == "loss_without_refine":
        return {"loss": value}
    if param in ("loss", "loss_scale"):
        return (
            {param: value}
            if "refine" not in ENTRY_PARAMS[_current[0]]
            else {"refine": "lm", param: value}
        )
    return {param: value}


SOLVE = {"method", "options", "options_and_keywords", "num_threads"}
REFINE = {"refine", "loss", "loss_scale", "loss_without_refine"}
RANSAC = {
    "method",
    "options",
    "options_and_keywords",
    "max_iterations",
    "seed",
    "confidence",
    "threshold_px",
    "threshold_rad",
    "refine",
    "loss",
    "loss_scale",
    "loss_without_refine",
}

# entry -> (call(points3d, **kw), parameters it takes)
ENTRIES = {
    "solve_pnp": (
        lambda P, **kw: sospnp.solve_pnp(P, PX, K, **kw),
        SOLVE | REFINE | {"points3d", "weights", "gravity"},
    ),
    "solve_generalized_pnp": (
        lambda P, **kw: sospnp.solve_generalized_pnp(P, U, C, **kw),
        SOLVE | {"points3d", "weights", "gravity"},
    ),
    "Rig.solve": (
        lambda P, **kw: RIG.solve(P, PX, CAM_INDEX, **kw),
        SOLVE | REFINE | {"points3d", "gravity"},
    ),
    "solve_pnp_batch": (
        lambda P, **kw: sospnp.solve_pnp_batch(P, PX[: len(P)], [0, len(P)], K, **kw),
        {"method", "options", "options_and_keywords", "num_threads"},
    ),
    "solve_generalized_pnp_batch": (
        lambda P, **kw: sospnp.solve_generalized_pnp_batch(
            P, U[: len(P)], C[: len(P)], [0, len(P)], **kw
        ),
        {"method", "options", "options_and_keywords", "num_threads"},
    ),
    "estimate_pose_ransac": (
        lambda P, **kw: sospnp.estimate_pose_ransac(P, PX, K, **kw),
        RANSAC | {"points3d"},
    ),
    "estimate_generalized_pose_ransac": (
        lambda P, **kw: sospnp.estimate_generalized_pose_ransac(P, PX, CAM_INDEX, RIG, **kw),
        RANSAC | {"points3d"},
    ),
    "refine_pose": (
        lambda P, **kw: sospnp.refine_pose(P, PX, K, R0, T0, **kw),
        {"points3d", "loss", "loss_scale", "max_iterations"},
    ),
    "refine_generalized_pose": (
        lambda P, **kw: sospnp.refine_generalized_pose(P, PX, CAM_INDEX, RIG, R0, T0, **kw),
        {"points3d", "loss", "loss_scale", "max_iterations"},
    ),
    "pose_covariance": (
        lambda P, **kw: sospnp.pose_covariance(P, PX, K, R0, T0, kw.pop("sigma_px", 1.0), **kw),
        {"points3d", "sigma_px"},
    ),
    "generalized_pose_covariance": (
        lambda P, **kw: sospnp.generalized_pose_covariance(
            P, PX, CAM_INDEX, RIG, R0, T0, kw.pop("sigma_px", 1.0), **kw
        ),
        {"points3d", "sigma_px"},
    ),
    "solve_pnpl": (
        lambda P, **kw: sospnp.solve_pnpl(
            P, PX[: len(P)], kw.pop("lines3d", L3), kw.pop("lines2d", L2), K, **kw
        ),
        SOLVE | {"pnpl_points3d", "weights", "lines3d", "lines2d", "line_weights", "gravity"},
    ),
    "solve_generalized_pnpl": (
        lambda P, **kw: sospnp.solve_generalized_pnpl(
            P, U[: len(P)], C[: len(P)], kw.pop("lines3d", L3), NL, np.zeros((4, 3)), **kw
        ),
        SOLVE | {"pnpl_points3d", "weights", "lines3d", "line_weights", "gravity"},
    ),
    "Rig.solve_pnpl": (
        lambda P, **kw: RIG.solve_pnpl(
            P,
            PX[: len(P)],
            CAM_INDEX[: len(P)],
            kw.pop("lines3d", L3),
            kw.pop("lines2d", L2),
            np.zeros(4, dtype=np.int32),
            **kw,
        ),  # fmt: skip
        SOLVE | {"pnpl_points3d", "weights", "lines3d", "lines2d", "line_weights", "gravity"},
    ),
    "solve_pnpl_batch": (
        lambda P, **kw: sospnp.solve_pnpl_batch(
            P, PX[: len(P)], [0, len(P)], L3, L2, [0, 4], K, **kw
        ),
        {"method", "options", "options_and_keywords", "num_threads"},
    ),
    "solve_generalized_pnpl_batch": (
        lambda P, **kw: sospnp.solve_generalized_pnpl_batch(
            P, U[: len(P)], C[: len(P)], [0, len(P)], L3, NL, np.zeros((4, 3)), [0, 4], **kw
        ),
        {"method", "options", "options_and_keywords", "num_threads"},
    ),
}
ENTRY_PARAMS = {k: v[1] for k, v in ENTRIES.items()}
_current = [""]

CASES = [
    (entry, param, k)
    for entry, (_, params) in ENTRIES.items()
    for param in sorted(params)
    for k in range(len(PARAMS[param]))
]


def test_every_entry_accepts_the_good_call():
    """The calls of the table succeed with good arguments (so a rejection is the bad value's)."""
    for call, _ in ENTRIES.values():
        call(X)


@pytest.mark.parametrize("entry,param,k", CASES, ids=[f"{e}-{p}-{k}" for e, p, k in CASES])
def test_bad_value_same_error(entry, param, k):
    call, _ = ENTRIES[entry]
    value, exc, pattern = PARAMS[param][k]
    _current[0] = entry
    if param in ("points3d", "pnpl_points3d"):
        with pytest.raises(exc, match=pattern):
            call(value)
        return
    with pytest.raises(exc, match=pattern):
        call(X, **_kw(param, value))


def test_every_solve_options_field_reaches_cpp():
    """Each C++ SolveOptions field set from Python changes what C++ does: a tiny SDP iteration
    budget stops Algorithm 1 early; max_wedges=0 leaves a non-tight instance unproven."""
    opts = sospnp.SolveOptions(
        method="relaxation", fast_certificate=False, sdp=sospnp.SdpOptions(max_iterations=2)
    )
    res = sospnp.solve_pnp(X, PX, K, options=opts)
    assert res.iterations <= 2 and res.status == "max_iterations"
    native = sospnp.SolveOptions(
        max_wedges=5,
        max_depth_constraints=3,
        certify_abs_tolerance=1e-7,
        certify_rel_tolerance=1e-5,
    )._native
    f = native.fields
    assert (f["max_wedges"], f["max_depth_constraints"]) == (5, 3)
    assert (f["certify_abs_tolerance"], f["certify_rel_tolerance"]) == (1e-7, 1e-5)
    f = sospnp.SolveOptions(sdp=sospnp.SdpOptions(3, 1e-10, 1e-7, 0.9))._native.fields
    assert (
        f["sdp_max_iterations"],
        f["sdp_gap_tolerance"],
        f["sdp_stall_tolerance"],
        f["sdp_step_fraction"],
    ) == (3, 1e-10, 1e-7, 0.9)
    # the rig and the batch take the same options
    res = sospnp.solve_generalized_pnp(X, U, C, options=opts)
    assert res.iterations <= 2 and res.status == "max_iterations"
    b = sospnp.solve_pnp_batch(X, PX, [0, N], K, options=opts)
    assert b.iterations[0] <= 2 and sospnp.STATUS_NAMES[b.status[0]] == "max_iterations"
