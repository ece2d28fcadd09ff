"""What was read, and what cleanup and the topology analysis found and removed."""

from __future__ import annotations

from pydantic import BaseModel, Field

from worker.repair.report.shared import Vec3


class InputReport(BaseModel):
    format: str = Field(description="stl-binary, stl-ascii, obj, ply, off, 3mf")
    bytes: int = 0
    triangles_declared: int | None = Field(None, description="Binary STL header count, when there is one.")
    triangles_read: int = 0
    vertices_read: int = 0
    bbox_min: Vec3 = (0.0, 0.0, 0.0)
    bbox_max: Vec3 = (0.0, 0.0, 0.0)
    bbox_diagonal: float = 0.0
    units_assumed: str = "mm"
    unit: str | None = Field(None, description="The unit the file declares (3MF: micron, millimeter, centimeter, "
                             "inch, foot, meter); coordinates here and in the result are converted to mm.")
    scale_to_mm: float = Field(1.0, description="Millimetres per unit of the file.")
    objects: int = Field(1, description="Objects in the file (3MF build items, OBJ o/g groups), repaired one by one.")
    metadata: dict[str, str] = Field(default_factory=dict, description="The file's model metadata (3MF).")
    warnings: list[str] = Field(default_factory=list)


class CleanupReport(BaseModel):
    vertices_in: int = 0
    vertices_welded: int = Field(0, description="Vertices merged into a bit-identical twin.")
    unreferenced_vertices: int = 0
    degenerate_repeated_index: int = Field(0, description="Faces dropped: a vertex repeated.")
    degenerate_zero_area: int = Field(0, description="Faces dropped: zero area, non-repeated vertices.")
    duplicate_faces: int = Field(0, description="Faces dropped: same vertex set as an earlier face.")
    faces_out: int = 0
    vertices_out: int = 0


class TopologyReport(BaseModel):
    components: int = 0
    nonmanifold_edges: int = Field(0, description="Edges with 3+ faces in the input, split apart.")
    nonmanifold_vertices: int = Field(0, description="Pinch vertices split into one copy per fan.")
    faces_flipped_for_consistency: int = Field(
        0, description="Faces reversed to orient each component consistently."
    )
    non_orientable_components: int = 0
    borders: int = 0
    border_points: int = Field(0, description="Vertices on border loops (Table 1).")
    border_loops_split: int = Field(0, description="Non-simple border cycles broken into simple ones (§4).")
    clean_solid: bool = Field(
        False, description="The input was already one clean solid: cleanup removed nothing (bit-identical "
        "vertices welded, no degenerate or duplicate face), every edge has two oppositely wound faces, every vertex "
        "one fan, one shell facing outward. The border, matching, stitching and hole stages had nothing to do; the "
        "shell's volume and area were summed once, for the shells stage and verification; intersections and "
        "verification ran as on any input (see verification.manifold3d_scope). Set by a repair of one object "
        "(false in an analysis and for a file of several objects).")


class RemovedItem(BaseModel):
    kind: str = Field(description="What was removed: degenerate_faces, duplicate_faces, sliver, component, ...")
    count: int
    reason: str
