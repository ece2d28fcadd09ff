"""Which way the faces beside a band's rim run: on into the band, or away from it.

A dropped CAD face between two loops (a hole's wall, a countersink's cone, a fillet) is bounded
by the faces it met at its rims: a plane square to the axis, or a curved face that continues
beyond the rim (the wall of a hole on from its chamfer). The faces around the rim of a hole cut
across a curved surface run on over the band instead (the belt left between two opposite caps
of a sphere): a band there would double the surface that is present.
"""

from __future__ import annotations

import numpy as np

from worker.repair.holes.context import FillContext
from worker.repair.holes.loops import fit_tolerance
from worker.repair.holes.surfaces import Developed

# Heights along the axis count as level with a rim within this many of its fit tolerances (a
# plane square to the axis beside the rim; a sphere around a small hole rises farther one ring out).
_LEVEL_TOLERANCES = 10.0


def runs_away_from_band(ctx: FillContext, rim: np.ndarray, other: np.ndarray, fit: Developed) -> bool:
    """Whether every vertex of the faces around ``rim`` (loop vertices, one end of the band on
    ``fit``'s axis) lies level with the rim or beyond it, on the side away from ``other`` (the
    band's other end): the faces beside the rim do not reach into the band."""
    h_rim = float(((ctx.vertices[rim] - fit.origin) @ fit.axis).mean())
    h_other = float(((ctx.vertices[other] - fit.origin) @ fit.axis).mean())
    rise = h_other - h_rim
    if rise == 0:
        return False
    around = np.setdiff1d(np.unique(ctx.mesh.faces_around(rim)), rim)
    if len(around) == 0:
        return False
    toward = ((ctx.vertices[around] - fit.origin) @ fit.axis - h_rim) * np.sign(rise)
    return bool(toward.max() <= _LEVEL_TOLERANCES * fit_tolerance(ctx.vertices[rim]))
