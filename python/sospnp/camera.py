"""Camera models: pixels <-> unit bearings (OpenCV camera frame: x right, y down, z forward).

Models:

* ``"pinhole"``: ``fx, fy, cx, cy`` [, ``skew``], no distortion;
* ``"opencv"``: pinhole + OpenCV's distortion ``dist`` in OpenCV's order, as
  ``cv2.projectPoints``: 4 (k1, k2, p1, p2), 5 (+ k3), 8 (+ k4, k5, k6: rational), 12
  (+ s1, s2, s3, s4: thin prism) or 14 (+ tauX, tauY: tilted sensor) coefficients;
* ``"fisheye"``: pinhole intrinsics + OpenCV's equidistant model, ``dist`` = (k1, k2, k3, k4),
  as ``cv2.fisheye.projectPoints`` (fields of view beyond 180 degrees are allowed);
* ``"thin_prism_fisheye"``: COLMAP's THIN_PRISM_FISHEYE, ``dist`` = (k1, k2, p1, p2, k3, k4,
  sx1, sy1);
* ``"fov"`` (``dist`` = (omega,)), ``"division"`` ((k,)), ``"eucm"`` ((alpha, beta)) and
  ``"rad_tan_thin_prism_fisheye"`` ((k0..k5, p0, p1, s0..s3)): COLMAP's FOV, (SIMPLE_)DIVISION,
  EUCM and RAD_TAN_THIN_PRISM_FISHEYE with COLMAP's formulas (include/sospnp/camera.h);
* ``"bearing"``: the observations are unit bearing vectors (n, 3) of any central camera.

COLMAP cameras: :meth:`Camera.from_colmap` (model name and params as in ``cameras.txt``) and
:meth:`Camera.from_pycolmap`.

Pixel -> bearing inverts the distortion in C++: a first-order start, then Newton steps in
blocks of points until the residual is below 1e-15 (normalised coordinates), with sospnp's
damped Newton as the fallback; points where no inverse exists (beyond the fold of the
distortion) give NaN bearings.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

_F64 = np.dtype(np.float64)  # compared by identity: a dtype == type comparison costs ~0.3 us

MODELS = (
    "pinhole",
    "opencv",
    "fisheye",
    "thin_prism_fisheye",
    "fov",
    "division",
    "eucm",
    "rad_tan_thin_prism_fisheye",
    "bearing",
)


def _rows(a: ArrayLike, name: str, cols: int | tuple[int, ...]) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if a.ndim == 1 and a.shape[0] in (cols if isinstance(cols, tuple) else (cols,)):
        a = a[None, :]
    ok = cols if isinstance(cols, tuple) else (cols,)
    if a.ndim != 2 or a.shape[1] not in ok:
        want = " or ".join(f"(n, {c})" for c in ok)
        raise ValueError(f"{name}: expected shape {want}, got {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


class Camera:
    """A camera model (value object): ``Camera(model, fx=, fy=, cx=, cy=, skew=0, dist=None)``.

    >>> cam = Camera("opencv", fx=800, fy=800, cx=320, cy=240, dist=[-0.2, 0.05, 1e-3, 0, 0])
    >>> U = cam.pixels_to_bearings(px)        # (n, 2) pixels -> (n, 3) unit bearings
    >>> px = cam.project(points_cam)          # (n, 3) camera-frame points -> (n, 2) pixels
    """

    __slots__ = ("_native",)

    def __init__(
        self,
        model: str = "pinhole",
        *,
        fx: float | None = None,
        fy: float | None = None,
        cx: float = 0.0,
        cy: float = 0.0,
        skew: float = 0.0,
        dist: ArrayLike | None = None,
    ) -> None:
        if not isinstance(model, str) or model not in MODELS:
            raise ValueError(f"camera: model must be one of {MODELS}, got {model!r}")
        if model == "bearing":
            if dist is not None and np.size(dist):
                raise ValueError("camera: the 'bearing' model takes no distortion")
            self._native = _core.CameraNative("bearing")
            return
        if fx is None or fy is None:
            raise ValueError(f"camera: the {model!r} model needs fx and fy")
        d = [] if dist is None else np.asarray(dist, dtype=np.float64).ravel().tolist()
        if model == "pinhole" and any(v != 0 for v in d):
            raise ValueError("camera: the 'pinhole' model takes no distortion (use 'opencv')")
        if model == "pinhole":
            d = []
        self._native = _core.CameraNative(
            model, float(fx), float(fy), float(cx), float(cy), float(skew), d
        )

    @classmethod
    def from_K(cls, K: ArrayLike, dist: ArrayLike | None = None) -> Camera:
        """Pinhole camera from a 3x3 camera matrix K; with ``dist`` an ``"opencv"`` camera.

        K is ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`` up to scale: upper-triangular, with
        positive focal lengths (checked in C++ by ``check_camera_matrix``, the one check of a K
        in sospnp; a transposed K is a ValueError)."""
        from ._validation import as_camera_matrix

        d = [] if dist is None else np.asarray(dist, dtype=np.float64).ravel().tolist()
        cam = cls.__new__(cls)
        cam._native = _core.CameraNative.from_K(as_camera_matrix(K), d)
        return cam

    @classmethod
    def from_colmap(cls, model: Any, width: int, height: int, params: ArrayLike) -> Camera:
        """A COLMAP camera: ``model`` as in ``cameras.txt`` (e.g. ``"SIMPLE_RADIAL"``), the image
        ``width`` and ``height`` (pixels, positive) and ``params`` in COLMAP's order.

        SIMPLE_PINHOLE, PINHOLE -> ``"pinhole"``; SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV ->
        ``"opencv"``; SIMPLE_FISHEYE, FISHEYE, OPENCV_FISHEYE, SIMPLE_RADIAL_FISHEYE,
        RADIAL_FISHEYE -> ``"fisheye"``; THIN_PRISM_FISHEYE -> ``"thin_prism_fisheye"``; FOV ->
        ``"fov"``; SIMPLE_DIVISION, DIVISION -> ``"division"``; EUCM -> ``"eucm"``;
        RAD_TAN_THIN_PRISM_FISHEYE -> ``"rad_tan_thin_prism_fisheye"``; the
        projection is COLMAP's for points in front of the camera (COLMAP's fisheye models give no
        pixel for z <= 0, sospnp's give one up to theta < 180 deg). Other models
        (EQUIRECTANGULAR, ...) raise ValueError."""
        if not isinstance(model, str):
            model = getattr(model, "name", model)
            if not isinstance(model, str):
                raise TypeError(f"model: expected a COLMAP model name, got {type(model).__name__}")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not float(v).is_integer():
                raise ValueError(f"{name}: expected a positive integer, got {v!r}")
        p = np.asarray(params, dtype=np.float64).ravel()
        cam = cls.__new__(cls)
        cam._native = _core.CameraNative.from_colmap(
            model.upper(), int(width), int(height), p.tolist()
        )
        return cam

    @classmethod
    def from_pycolmap(cls, camera: Any) -> Camera:
        """The sospnp camera of a ``pycolmap.Camera`` (see :meth:`from_colmap`)."""
        try:
            model, w, h = camera.model.name, camera.width, camera.height
            params = np.asarray(camera.params, dtype=np.float64)
        except AttributeError as e:
            raise TypeError(
                f"camera: expected a pycolmap.Camera, got {type(camera).__name__}"
            ) from e
        return cls.from_colmap(model, w, h, params)

    @classmethod
    def bearing(cls) -> Camera:
        return cls("bearing")

    # -- properties ------------------------------------------------------------------------
    @property
    def model(self) -> str:
        return self._native.model

    @property
    def fx(self) -> float:
        return self._native.fx

    @property
    def fy(self) -> float:
        return self._native.fy

    @property
    def cx(self) -> float:
        return self._native.cx

    @property
    def cy(self) -> float:
        return self._native.cy

    @property
    def skew(self) -> float:
        return self._native.skew

    @property
    def dist(self) -> np.ndarray:
        return np.asarray(self._native.dist, dtype=np.float64)

    @property
    def K(self) -> np.ndarray:
        return np.asarray(self._native.K)

    @property
    def is_bearing(self) -> bool:
        return self.model == "bearing"

    @property
    def observation_dim(self) -> int:
        return 3 if self.is_bearing else 2

    # -- mapping ---------------------------------------------------------------------------
    def pixels_to_bearings(self, px: ArrayLike) -> np.ndarray:
        """(n, 2) pixels (or (n, 3) bearings for the bearing model) -> (n, 3) unit bearings."""
        if (
            type(px) is np.ndarray
            and px.dtype is _F64
            and px.ndim == 2
            and px.shape[1] == 2
            and px.flags.c_contiguous
        ):
            # as they are (no Python pass); finiteness and the model's dimension: checked in C++
            return self._native.to_bearings(px)
        a = _rows(px, "points2d", self.observation_dim)  # finiteness: checked in C++
        return self._native.to_bearings(a)

    def project(self, points_cam: ArrayLike) -> np.ndarray:
        """(n, 3) camera-frame points -> (n, 2) pixels ((n, 3) unit vectors for 'bearing').

        Points that cannot be imaged (behind a pinhole camera) give NaN."""
        return np.asarray(self._native.project(_rows(points_cam, "points_cam", 3)))

    def in_domain(self, points_cam: ArrayLike) -> np.ndarray:
        """(n, 3) camera-frame points -> (n,) bool: inside the model's valid domain (z > 0,
        and below the radial fold for distorted and fisheye models; docs/refinement.md), the
        points that LM refinement uses (the others are skipped)."""
        return np.asarray(_core.in_domain(self._native, _rows(points_cam, "points_cam", 3)))

    def project_world(self, points3d: ArrayLike, R: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Pixels of world points at pose x_cam = R X + t."""
        X = _rows(points3d, "points3d", 3)
        return self.project(X @ np.asarray(R, float).T + np.asarray(t, float))

    # -- value semantics -------------------------------------------------------------------
    def _key(self) -> tuple:
        return (self.model, self.fx, self.fy, self.cx, self.cy, self.skew, tuple(self._native.dist))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Camera) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def to_dict(self) -> dict:
        if self.is_bearing:
            return {"model": "bearing"}
        return {
            "model": self.model,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "skew": self.skew,
            "dist": list(self._native.dist),
        }

    def __repr__(self) -> str:
        if self.is_bearing:
            return "Camera('bearing')"
        d = f", dist={list(self._native.dist)}" if self._native.dist else ""
        s = f", skew={self.skew:g}" if self.skew else ""
        return (
            f"Camera({self.model!r}, fx={self.fx:g}, fy={self.fy:g}, cx={self.cx:g}, "
            f"cy={self.cy:g}{s}{d})"
        )


def as_camera(camera: Any) -> Camera:
    if isinstance(camera, Camera):
        return camera
    if isinstance(camera, dict):
        return Camera(**camera)
    raise TypeError(f"camera: expected a sospnp.Camera, got {type(camera).__name__}")
