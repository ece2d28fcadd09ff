"""Intersection removal and CSG (Segal & Sequin)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from worker.repair.report.shared import Vec3


class IntersectionReport(BaseModel):
    """Intersection removal and CSG (Segal & Sequin): the paper's figures, what was cut and dropped, flags."""

    class Flag(BaseModel):
        """A place where a tolerance decided topology (the paper's tolerance errors, section "Numerical accuracy")."""

        kind: str = Field(description="ambiguous_vertex_plane, grazing_edge, merge_chain, cut_failed, "
                          "coplanar_fold, not_closed, winding_ambiguous, ...")
        faces: list[int] = Field(default_factory=list, description="Input face indices involved (into the concatenated inputs).")
        point: Vec3 = Field((0.0, 0.0, 0.0), description="Where it happened.")
        note: str = ""

    status: Literal["not_run", "done", "flagged"] = Field(
        "not_run", description="done: result produced with no tolerance decision; flagged: produced near an ambiguity "
        "(see flags) or not closed.")
    note: str | None = Field(None, description="Free text, e.g. why the stage was skipped.")
    operation: str | None = Field(None, description="resolve, union, intersection, difference.")
    tolerance: float = Field(0.0, description="Length tolerance used (vertex tolerance region radius).")
    tolerance_derived: bool = Field(True, description="True when derived from the bounding-box diagonal.")
    pairs_considered: int = Field(0, description="Face pairs the broad phase had to decide (paper's 'pairs considered').")
    pairs_rejected_by_boxes: int = Field(0, description="Of those, rejected because their bounding boxes do not overlap.")
    pairs_tested: int = Field(0, description="Face pairs passed to the narrow phase.")
    pairs_adjacent: int = Field(0, description="Tested pairs sharing an edge in one shell (only a coplanar fold can intersect).")
    pairs_coplanar: int = Field(0, description="Tested pairs found coplanar within tolerance.")
    pairs_intersecting: int = Field(0, description="Pairs whose intersection is a segment of positive length.")
    cuts: int = Field(0, description="Intersection segments inserted (after splitting at crossings).")
    new_vertices: int = Field(0, description="Vertices created on intersection lines.")
    faces_cut: int = Field(0, description="Input faces re-triangulated because a segment or a split edge touched them.")
    faces_removed_interior: int = Field(0, description="Output faces of the arrangement dropped as not on the result's boundary.")
    area_removed_interior: float = Field(0.0, description="Their total area.")
    shells_in: int = Field(0, description="Connected shells in the input(s).")
    shells_out: int = Field(0, description="Connected shells in the result.")
    shells_merged: int = Field(0, description="Input shells that touch or overlap another and were joined with it.")
    vertices_merged_within_tolerance: int = Field(0, description="Points merged into another within the tolerance.")
    patches: int = Field(0, description="Patches (regions bounded by intersection edges) classified.")
    coplanar_patches_dropped: int = Field(0, description="Coincident patches dropped by the paper's Table 1.")
    float32_faces_checked: int = Field(0, description="Faces with a corner that rounding to float32 (as STL stores "
                                       "it) moved, checked for crossings against the faces their boxes reach.")
    float32_crossings_fixed: int = Field(0, description="Face pairs that crossed once rounded to float32 but not "
                                         "before (thin cut pieces folding), undone.")
    float32_edges_collapsed: int = Field(0, description="Edges a few float32 steps long collapsed to undo them.")
    float32_corners_rerounded: int = Field(0, description="Corners rounded to another float32 point around them "
                                           "(at most one step away) to undo them.")
    float32_crossings_left: int = Field(0, description="Face pairs that rounding made cross and no fix undid (past "
                                        "the fix budget, a lower bound: the search stops there and none is mended).")
    push_crossings_left: int = Field(0, description="Face pairs that pushing the copies of split vertices apart "
                                     "(so that touching solids stay distinct in float32) made cross, and that no "
                                     "shorter or inward push cleared; counted where the union is closed.")
    closed: bool = Field(True, description="Every edge of the result has exactly two faces, oppositely wound.")
    flags: list[IntersectionReport.Flag] = Field(default_factory=list, description="Tolerance errors and ambiguities.")
    flags_total: int = Field(0, description="Number of flags before the list was capped.")
    timings: dict[str, float] = Field(default_factory=dict, description="Seconds per phase: broad, narrow, cut, classify, output.")
