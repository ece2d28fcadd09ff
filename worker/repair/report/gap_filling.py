"""Gap filling (Barequet & Sharir): ε, the matches, their selection, the holes and Table 1."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from worker.repair.report.shared import Vec3


class EpsilonEstimate(BaseModel):
    value: float
    method: str
    samples: int = 0
    detail: dict[str, float] = Field(default_factory=dict)


class MatchReport(BaseModel):
    id: int
    border_a: int
    border_b: int
    component_a: int
    component_b: int
    kind: Literal["direct", "inverted", "artificial"]
    points: int = Field(description="Discretized point pairs (votes) along the match.")
    length: float = Field(description="Arc length of the match, mm.")
    mean_gap: float
    max_gap: float
    score: float
    accepted: bool
    reason: str | None = Field(None, description="Why it was rejected, when it was.")
    vertices_a: int = Field(0, description="Original border vertices covered on border a.")
    vertices_b: int = Field(0, description="Original border vertices covered on border b.")
    triangles_added: int = 0
    zipped: bool = Field(False, description="Closed by moving its vertices onto the other side's (within the gap) "
                         "and splitting the faces along it, instead of by a strip of new triangles.")
    centroid: Vec3 | None = Field(None, description="Where it was stitched: the mean corner of its triangles, or of "
                                  "the pieces of the faces its zip split, model coordinates (null when neither).")
    bbox_min: Vec3 | None = Field(None, description="Bounding box of those triangles (null when none).")
    bbox_max: Vec3 | None = None


class FlippedComponent(BaseModel):
    """A component turned over by match selection, and where it is (model coordinates)."""

    component: int
    faces: int
    centroid: Vec3 = Field(description="The mean corner of its faces.")
    bbox_min: Vec3
    bbox_max: Vec3


class SelectionReport(BaseModel):
    consistent: bool = True
    method: Literal["dfs", "union_find"] = "dfs"
    artificial_matches: int = 0
    rejected_inconsistent: int = 0
    components_flipped: list[int] = Field(default_factory=list)
    faces_flipped: int = 0
    flipped: list[FlippedComponent] = Field(default_factory=list, description="Where each flipped component is.")


class HoleReport(BaseModel):
    id: int
    vertices: int
    perimeter: float
    fill_area: float
    triangles_added: int
    vertices_added: int = 0
    method: Literal[
        "dp", "dp_split", "dp_plane", "dp_refined_faired", "dp_refined_plane", "dp_refined_sphere",
        "dp_refined_cylinder", "dp_refined_cone", "dp_refined_faces", "centre_fan", "degenerate",
    ] = "dp"
    centroid: Vec3
    bbox_min: Vec3
    bbox_max: Vec3
    note: str | None = None


class Table1(BaseModel):
    """The columns of Barequet & Sharir's Table 1."""

    vertices: int = 0
    edges: int = 0
    facets: int = 0
    borders: int = 0
    border_points: int = 0
    matches: int = 0
    holes: int = 0
    hole_points: int = 0
    stitching_time: float = 0.0
    triangulation_time: float = 0.0
    total_time: float = 0.0
