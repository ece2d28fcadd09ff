"""Repair parameters: one frozen model, a documented default per field.

Length defaults are the paper's millimetre values (Barequet & Sharir §8, for parts
2–200 mm). For parts far outside that range the pipeline scales them with the
bounding box, and where s is over half the part's typical border edge (a file in inches or
metres) s is a tenth of that edge; the report records it; ``epsilon=None`` means "estimate from
the data" (see ``epsilon.estimate_epsilon``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

MeshFormat = Literal["stl", "3mf", "obj", "ply"]  # the one vocabulary of format names (CLI, worker, API)
OutputFormat = MeshFormat
InputFormat = Literal["stl", "3mf", "obj", "ply", "off"]  # what uploads may be: the output formats and OFF
Solidify = Literal["none", "thicken", "wrap"]
MAX_SOLIDIFY_MM = 1000.0  # a thickness or wrap distance beyond a metre is a unit mistake, not a print


class RepairParams(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    epsilon: float | None = Field(
        None, gt=0, description="Voting threshold ε in mm (§5.2); None = estimate from the border gaps."
    )
    discretization: float | None = Field(
        None, gt=0, description="Border arc-length step s in mm (§5.1); None = 0.1 mm, scaled for tiny/huge "
        "parts, a tenth of the typical border edge where 0.1 mm is over half of it."
    )
    max_mismatches: int = Field(2, ge=0, description="Successive point mismatches allowed inside a match (§8).")
    min_votes: int = Field(10, ge=1, description="A candidate match needs more than this many votes (§8).")
    min_score: float = Field(25.0, ge=0, description="A candidate match needs a score above this (§8).")
    score_offset_mm: float = Field(0.1, gt=0, description="Point score 1/(d + offset) (§8), in mm.")
    fill_holes: bool = Field(True, description="Triangulate the holes left after stitching (§6.2).")
    hole_weights: tuple[float, float, float] = Field(
        (0.85, 0.05, 0.10), description="Hole triangle weight F = a·Area + b·Perimeter + c·EdgeRatio (§8)."
    )
    max_dp_hole_vertices: int = Field(
        400, ge=3, description="Holes with more vertices are split before the O(n³) DP (§6.2, §7)."
    )
    fair_hole_min_vertices: int = Field(
        12, ge=3, description="Holes with at least this many vertices get a refined, faired patch (Liepa 2003)."
    )
    nearby_radius: float | None = Field(
        None, ge=0, description="Merge border vertices this close (mm) where it joins a slit's two sides; "
        "None = 1e-4 × bounding-box diagonal, at most s/4; 0 = off."
    )
    remove_intersections: bool = Field(
        True, description="Cut away intersections and merge overlapping shells after gap filling (Segal & "
        "Sequin): the output is the boundary of the union of what the file encloses. A result the engine "
        "cannot trust keeps the mesh as it was, with a warning."
    )

    solidify: Solidify = Field(
        "none", description="Make an input the repair refuses (an open sheet, a soup) or cannot verify into a "
        "solid: thicken = offset the sheet by thickness / 2 on both sides, closed round its border; wrap = the "
        "surface at wrap_distance around everything, cavities filled. none = refuse as before."
    )
    thickness: float | None = Field(
        None, gt=0, le=MAX_SOLIDIFY_MM, description="solidify=thicken: total thickness in mm; None = 1 % of the "
        "bounding-box diagonal."
    )
    wrap_distance: float | None = Field(
        None, gt=0, le=MAX_SOLIDIFY_MM, description="solidify=wrap: distance of the wrap from the input in mm; "
        "None = 0.5 % of the bounding-box diagonal."
    )
    solidify_resolution: float | None = Field(
        None, gt=0, le=MAX_SOLIDIFY_MM, description="Level-set lattice spacing in mm; None = the offset / 2, "
        "coarsened to stay within the lattice budget."
    )

    @model_validator(mode="after")
    def _solidify_options_agree(self) -> RepairParams:
        problem = solidify_conflict(self.solidify, self.thickness, self.wrap_distance, self.solidify_resolution)
        if problem:
            raise ValueError(problem)
        return self


def solidify_conflict(solidify: str | None, thickness: float | None, wrap_distance: float | None,
                      resolution: float | None) -> str | None:
    """Why these solidify options contradict each other, or None."""
    if thickness is not None and solidify != "thicken":
        return "thickness applies to solidify=thicken only"
    if wrap_distance is not None and solidify != "wrap":
        return "wrap_distance applies to solidify=wrap only"
    if resolution is not None and solidify not in ("thicken", "wrap"):
        return "solidify_resolution applies to solidify=thicken or wrap only"
    return None
