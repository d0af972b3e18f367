"""Euler-Bernoulli three-point bending of a hollow elliptical tube: the baseline a user
would otherwise use for a root's stiffness.

Frame: the load acts along the ellipse's ``a`` semi-axis (the root lies on its broad side, the
stable way on two supports), so the section bends about its ``b`` axis and
I = pi/4 (ao^3 bo - ai^3 bi). The source's own ``MOI_solid`` is pi/4 ao^3 bo, the same axis.
"""

from __future__ import annotations

import math


def hollow_ellipse_second_moment(ao: float, bo: float, ai: float, bi: float) -> float:
    """Second moment of area about the b axis (units of the semi-axes to the 4th)."""
    if not (0 <= ai < ao and 0 <= bi < bo):
        raise ValueError("the inner ellipse must lie inside the outer one")
    return math.pi / 4 * (ao**3 * bo - ai**3 * bi)


def three_point_slope(modulus: float, second_moment: float, span: float) -> float:
    """Load per deflection at midspan of a simply supported beam: 48 E I / L^3 (shear ignored)."""
    return 48.0 * modulus * second_moment / span**3


def modulus_from_slope(slope: float, second_moment: float, span: float) -> float:
    """The modulus that makes ``three_point_slope`` equal ``slope``."""
    return slope * span**3 / (48.0 * second_moment)


__all__ = ["hollow_ellipse_second_moment", "modulus_from_slope", "three_point_slope"]
