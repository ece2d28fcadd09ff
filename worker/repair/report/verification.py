"""Verification: manifold3d's verdict in our own words, and the measures of the result."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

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
