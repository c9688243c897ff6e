"""A gravity prior (docs/gravity.md): a known vertical, e.g. from an IMU, for
:func:`sospnp.solve_pnp`, :func:`sospnp.solve_pnpl` and the rig's solves (``gravity=``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


@dataclass(frozen=True)
class GravityPrior:
    """The term ``weight * |R @ world - camera|^2`` added to the cost and certified with it.

    * ``world`` (3,): gravity (or any known direction) in the world frame;
    * ``camera`` (3,): the same direction measured in the camera frame (x right, y down, z
      forward), e.g. the accelerometer's reading rotated into the camera; for a rig's solve
      (:class:`sospnp.Rig`, pose rig-from-world) in the RIG frame: ``R_k.T @ g_k`` for a
      reading g_k in camera k (:meth:`sospnp.Rig.gravity_prior`);
    * ``weight`` (>= 0): 0 gives the result without the prior.

    Both vectors are normalised (any non-zero length). The values are checked where the prior
    is used, by the rule of ``gravity`` (sospnp._validation: ValueError or TypeError naming it).

    Units: the points' terms of the cost are squared object-space distances (about
    ``depth^2 * angle^2`` for a point at that depth seen ``angle`` radians off its bearing), the
    prior's is a squared chord ``2 - 2 cos(angle)`` (about ``angle^2``). With unit point weights,
    ``weight = (d * sigma_px / (f * sigma_g))**2`` weighs each term by its inverse variance: d a
    typical depth, f the focal length and sigma_px the pixel noise in pixels, sigma_g the prior's
    noise angle in radians. E.g. d = 5, f = 800, sigma_px = 1, sigma_g = 1 degree: weight ~ 0.13.
    """

    world: ArrayLike
    camera: ArrayLike
    weight: float
