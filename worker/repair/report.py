"""The repair report: one pydantic model, written by the worker, served and documented by the app.

Imports only pydantic and the stdlib so that ``app`` can import it cheaply.
Stages each fill one fragment; ``pipeline.repair_arrays`` assembles them.
"""

from __future__ import annotations

from typing import Final, Literal, get_args

from pydantic import BaseModel, Field

Vec3 = tuple[float, float, float]

FaceKind = Literal["original", "stitch", "hole", "flipped", "intersection", "solidify"]
"""What made a face of the result: kept from the input as it was, added by stitching a match, added
by filling a hole, an input face reversed (consistency, a flipped component or shell), cut along
an intersection, or made by ``solidify`` (the level set around an open sheet or a soup). ``RepairOutcome.face_kind`` holds one code per face: the index in ``FACE_KINDS``."""
FACE_KINDS: Final[tuple[FaceKind, ...]] = get_args(FaceKind)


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


class ParameterValue(BaseModel):
    value: float | int | bool | str | list[float] | None
    source: Literal["default", "user", "estimated", "scaled"]
    note: str | None = None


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


class RemovedItem(BaseModel):
    kind: str = Field(description="What was removed: degenerate_faces, duplicate_faces, sliver, component, ...")
    count: int
    reason: str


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


ManifoldStatus = Literal[
    "not_run", "no_error", "non_finite_vertex", "not_manifold", "vertex_out_of_bounds",
    "properties_wrong_length", "missing_position_properties", "merge_vectors_different_lengths",
    "merge_index_out_of_bounds", "transform_wrong_length", "run_index_wrong_length", "face_id_wrong_length",
    "invalid_construction", "result_too_large", "invalid_tangents", "cancelled", "exception",
]
"""manifold3d's verdict in our own words, whatever the installed manifold3d spells (``NoError`` in 3.x,
``No error`` or a raised ``ManifoldError`` in 4.x). ``exception``: it raised something we do not know;
the message is in ``manifold3d_message``."""


ManifoldScope = Literal["ingest", "manifold_check"]
"""What of manifold3d's ingest ran: all of it, or its first phase only -- the input's checks and the
pairing of every halfedge with one opposite one, which decide its verdict (``finish/manifold_ahead.py``)."""


class VerifyReport(BaseModel):
    manifold3d_status: ManifoldStatus = Field(
        "not_run", description="manifold3d's status, mapped to our vocabulary (not the library's spelling)."
    )
    manifold3d_scope: ManifoldScope = Field(
        "ingest", description="What of manifold3d's ingest gave the status: 'ingest', the whole conversion to a "
        "Manifold; 'manifold_check', its first phase (finite coordinates, indices in range, every halfedge paired "
        "with one opposite halfedge), after which no finite input is rejected: the rest of the ingest (normals, "
        "coplanar faces, degenerate edges, sorting) was stopped, on a large mesh that needed no repair."
    )
    manifold3d_message: str | None = Field(
        None, description="What manifold3d said, verbatim, when its status was not no_error."
    )
    manifold3d_ok: bool = False
    watertight: bool = False
    winding_consistent: bool = False
    outward: bool = False
    volume: float = 0.0
    surface_area: float = 0.0
    genus: int | None = None
    shells: int = 0
    boundary_edges: int = 0
    nonmanifold_edges: int = 0
    float32_roundtrip: bool = Field(True, description="Checked after rounding to float32 as STL stores it.")
    reasons: list[str] = Field(default_factory=list, description="Why verification failed, when it did.")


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


RepairStatus = Literal["repaired", "already_solid", "refused", "unverified", "analyzed"]


class ObjectReport(BaseModel):
    """One object of a multi-object file (a 3MF build item, an OBJ group), repaired on its own."""

    index: int
    name: str
    status: RepairStatus | Literal["failed"] = Field(description="The object's repair status; failed: it could "
                                                     "not be read or repaired (error says why).")
    reason: str | None = None
    error: str | None = Field(None, description="code: message, when status is failed.")
    in_output: bool = Field(description="Whether the object is in the result (failed and refused ones are not).")
    triangles_read: int = 0
    vertices_read: int = 0
    bbox_min: Vec3 = (0.0, 0.0, 0.0)
    bbox_max: Vec3 = (0.0, 0.0, 0.0)
    transform: list[float] | None = Field(None, description="Build transform, 4x4 row-major (mm), when the file "
                                          "places the object with one.")
    matches: int = Field(0, description="Accepted matches.")
    matches_considered: int = 0
    holes: int = 0
    faces_flipped: int = 0
    verification: VerifyReport | None = None


class RepairReport(BaseModel):
    version: int = 1
    status: RepairStatus = Field(
        description="repaired / already_solid: output verified; refused: input bounds no volume; "
        "unverified: output written but verification failed; analyzed: detection only."
    )
    reason: str | None = Field(None, description="Why, when the status is refused or unverified.")
    input: InputReport
    cleanup: CleanupReport = Field(default_factory=CleanupReport)
    topology: TopologyReport = Field(default_factory=TopologyReport)
    parameters: dict[str, ParameterValue] = Field(default_factory=dict)
    epsilon: EpsilonEstimate | None = None
    matches: list[MatchReport] = Field(default_factory=list)
    selection: SelectionReport = Field(default_factory=SelectionReport)
    holes: list[HoleReport] = Field(default_factory=list)
    removed: list[RemovedItem] = Field(default_factory=list)
    intersections: IntersectionReport = Field(default_factory=IntersectionReport)
    solidify: SolidifyReport = Field(default_factory=SolidifyReport, description="solidify=thicken|wrap: "
                                     "whether the result is a level set around the input, and how far it lies.")
    input_verification: VerifyReport | None = Field(None, description="manifold3d status of the input.")
    verification: VerifyReport = Field(default_factory=VerifyReport)
    table1: Table1 = Field(default_factory=Table1)
    timings: dict[str, float] = Field(default_factory=dict, description="Seconds per stage.")
    warnings: list[str] = Field(default_factory=list, description="Things a user should know about the result.")
    objects: list[ObjectReport] = Field(default_factory=list, description="Per object, for files with several "
                                        "(3MF plates, OBJ groups): each repaired on its own; matches, holes and "
                                        "removed above gather them all, verification is of the whole result.")

    @property
    def ok(self) -> bool:
        return self.status in ("repaired", "already_solid")


CsgOperation = Literal["union", "intersection", "difference", "all"]


class CsgInputReport(BaseModel):
    """One operand of a CSG job, as read and as it entered the boolean."""

    name: str
    triangles: int = 0
    repaired_first: bool = Field(False, description="Not a closed solid as given: the repair pipeline ran first.")
    repair_status: RepairStatus | None = Field(None, description="The pipeline's status when it ran first.")
    self_intersections_resolved: bool = Field(False, description="Its own crossing faces were resolved first.")
    verification: VerifyReport = Field(default_factory=VerifyReport, description="The operand as given.")


class CsgResultReport(BaseModel):
    """One result of a CSG job: the engine's figures and the verification of what was written."""

    operation: Literal["union", "intersection", "difference"]
    empty: bool = Field(False, description="The result has no volume (an intersection of disjoint solids).")
    intersections: IntersectionReport = Field(default_factory=IntersectionReport)
    verification: VerifyReport = Field(default_factory=VerifyReport)


class CsgReport(BaseModel):
    """The report of ``printprep csg`` and of a CSG job (Segal & Sequin booleans of two or more solids)."""

    version: int = 1
    kind: Literal["csg"] = "csg"
    status: Literal["done", "unverified"] = Field(
        description="done: every result verified (or empty); unverified: a result failed verification (see it).")
    operation: CsgOperation
    inputs: list[CsgInputReport] = Field(default_factory=list)
    results: dict[str, CsgResultReport] = Field(default_factory=dict, description="Per operation.")
    timings: dict[str, float] = Field(default_factory=dict, description="Seconds per stage.")
    warnings: list[str] = Field(default_factory=list)
