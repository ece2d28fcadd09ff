"""Solidify: an open sheet or a soup made into a solid on request."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

SolidifyMethod = Literal["none", "thicken", "wrap"]


class SolidifyReport(BaseModel):
    """An open sheet or a soup made into a solid on request (``solidify``): the zero level set of
    an offset of the input surface (manifold3d's level set over an unsigned distance) replaces
    the result. Applied only where the repair refused the input or could not verify it; the
    matches and holes above describe that repair."""

    method: SolidifyMethod = "none"
    applied: bool = False
    note: str | None = Field(None, description="What was done, or why it was not applied.")
    thickness: float | None = Field(None, description="thicken: total thickness, mm (half on each side of "
                                    "the sheet; the border is rounded by a half-thickness radius).")
    wrap_distance: float | None = Field(None, description="wrap: distance of the closed surface from the "
                                        "input, mm (enclosed cavities filled).")
    source: Literal["user", "default"] = Field("user", description="Where the thickness or distance came from "
                                               "(default: a fraction of the bounding-box diagonal).")
    offset: float = Field(0.0, description="Distance of the result's surface from the input surface by "
                          "construction, mm: thickness / 2 or wrap_distance.")
    resolution: float = Field(0.0, description="Level-set lattice spacing (the largest axis), mm.")
    lattice_points: int = Field(0, description="Points the level set sampled.")
    band_points: int = Field(0, description="Of those, measured exactly (near the surface).")
    output_to_input_max: float = Field(0.0, description="Largest distance from a result vertex to the input "
                                       "surface, mm (ideally the offset).")
    output_to_input_mean: float = 0.0
    input_to_output_max: float = Field(0.0, description="Largest distance from an input vertex or face centre "
                                       "to the result's surface, mm: how far the surface moved.")
    input_to_output_mean: float = 0.0
    volume: float = Field(0.0, description="Volume of the result, mm³.")
    shells: int = Field(0, description="Closed shells in the result.")
    seconds: float = 0.0
