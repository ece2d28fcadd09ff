"""Verify that a mesh is a closed, consistently oriented solid -- the one manifold3d adapter.

The mesh is judged as it will be stored: vertices rounded to float32 (what STL
holds), then bit-identical vertices welded. The measures match the benchmark
scorer's definitions (``shared/bench/score.py``: ``topology`` and
``manifold3d_check``): an undirected edge must be used by exactly two faces, no
directed edge may appear twice, the signed volume (divergence theorem) must be
positive, and manifold3d must accept the mesh (our status ``no_error``; ``manifold3d_status`` maps
whatever the installed manifold3d returns or raises to ``report.ManifoldStatus``).
Bad geometry is data: ``verify_solid`` never raises on it.
"""

from __future__ import annotations

import re
from typing import get_args

import numpy as np

from worker.repair.finish.manifold_ahead import ManifoldAhead
from worker.repair.geometry import MeshMeasures, edge_keys, signed_volume_and_area
from worker.repair.report import ManifoldScope, ManifoldStatus, VerifyReport
from worker.repair.topology.adjacency import EdgeAdjacency
from worker.repair.topology.components import connected_labels
from worker.repair.topology.weld import weld_vertices


def verify_solid(vertices: np.ndarray, faces: np.ndarray) -> VerifyReport:
    """Measure closedness, orientation, volume and manifold3d's verdict.

    vertices : (n, 3) float64; faces : (m, 3) int64.
    returns : VerifyReport; ``reasons`` holds one line per failed condition, empty
        exactly when the mesh is a valid solid for printing.
    """
    return _checked(vertices, faces, welded=False)


def verify_welded(
    vertices: np.ndarray, faces: np.ndarray, adjacency: EdgeAdjacency | None = None, n_shells: int | None = None,
    ahead: ManifoldAhead | None = None, measures: MeshMeasures | None = None,
) -> VerifyReport:
    """``verify_solid`` of a mesh that is already as stored: ``to_float32_welded``'s output.

    adjacency : ``edge_face_adjacency(faces)`` if the caller has it (the same faces, as when
        the repair changed nothing): its edge sort then serves the edge counts.
    n_shells : the number of shells (faces joined through shared vertices), if the caller knows it
    ahead : manifold3d's ingest started earlier on the mesh expected here (its verdict is used
        only if it is this mesh bit for bit)
    measures : the signed volume and area an earlier stage summed (used only if of this mesh bit for bit)
    """
    return _checked(vertices, faces, welded=True, adjacency=adjacency, n_shells=n_shells, ahead=ahead,
                    measures=measures)


def _checked(
    vertices: np.ndarray, faces: np.ndarray, *, welded: bool, adjacency: EdgeAdjacency | None = None,
    n_shells: int | None = None, ahead: ManifoldAhead | None = None, measures: MeshMeasures | None = None,
) -> VerifyReport:
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return VerifyReport(float32_roundtrip=True, reasons=["mesh has no faces"])
    if faces.min() < 0 or faces.max() >= len(vertices):
        reason = f"face index out of range (max {faces.max()}, {len(vertices)} vertices)"
        return VerifyReport(float32_roundtrip=True, reasons=[reason])
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite input is a status, not a warning
        if not welded:
            return _verify(*to_float32_welded(vertices, faces))
        return _verify(vertices, faces, adjacency, n_shells, ahead, measures)


def _verify(
    v: np.ndarray, f: np.ndarray, adjacency: EdgeAdjacency | None = None, n_shells: int | None = None,
    ahead: ManifoldAhead | None = None, measures: MeshMeasures | None = None,
) -> VerifyReport:
    # our own measures first: a manifold3d ingest under way beside us (``ahead``) finishes meanwhile
    if adjacency is not None and adjacency.count.max(initial=0) <= 2:
        edges = _edge_counts_from(adjacency)
    else:
        edges = _edge_counts(f, len(v))
    watertight = edges.boundary == 0 and edges.nonmanifold == 0
    volume, area = (measures.volume, measures.area) if measures is not None and measures.of(v, f) \
        else signed_volume_and_area(v, f)

    scope: ManifoldScope = "ingest"
    if ahead is not None and ahead.accepts(v, f):
        status, message, scope = "no_error", None, ahead.scope
    else:
        status, message = manifold3d_status(v, f)
    manifold_ok = status == "no_error"
    reasons: list[str] = []
    if not manifold_ok:
        reasons.append(f"manifold3d rejects: {status}" + (f" ({message})" if message else ""))
    if not watertight:
        reasons.append(f"not watertight: {edges.boundary} boundary, {edges.nonmanifold} non-manifold edges")
    if edges.repeated_directed:
        reasons.append(f"inconsistent winding: {edges.repeated_directed} directed edges repeated")
    if not volume > 0:
        reasons.append("signed volume <= 0 (inward or inside-out)")

    if n_shells is None:  # every vertex is referenced (welding dropped the rest)
        n_shells = connected_labels(edges.lo, edges.hi, len(v))[0]
    genus = None
    if watertight:
        # Euler characteristic per shell, V - E + F; genus = sum (2 - chi) / 2 (score.py's), and
        # every vertex, edge and face is in one shell: sum (2 - chi) = 2 shells - (V - E + F)
        genus = int(round(float(2 * n_shells - (len(v) - len(edges.lo) + len(f))) / 2.0))
    return VerifyReport(
        manifold3d_status=status,
        manifold3d_message=message,
        manifold3d_scope=scope,
        manifold3d_ok=manifold_ok,
        watertight=watertight,
        winding_consistent=edges.repeated_directed == 0,
        outward=bool(volume > 0),
        volume=volume,
        surface_area=area,
        genus=genus,
        shells=n_shells,
        boundary_edges=edges.boundary,
        nonmanifold_edges=edges.nonmanifold,
        float32_roundtrip=True,
        reasons=reasons,
    )


def to_float32_welded(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mesh as an STL file will hold it, re-indexed.

    vertices : (n, 3) float64 -> (k, 3) float64 holding float32 values, welded
    bit-identical after rounding, unreferenced dropped; faces : (m, 3) int64, same
    order and orientation (faces may become degenerate when rounding merges corners).
    """
    welded = weld_vertices(to_float32(vertices), faces)
    return welded.vertices, welded.faces


def to_float32(vertices: np.ndarray) -> np.ndarray:
    """(n, 3) float64 holding each vertex rounded to float32, as an STL file stores it."""
    with np.errstate(over="ignore"):  # beyond float32 range becomes inf, as in the file
        return np.asarray(vertices, dtype=np.float64).astype(np.float32).astype(np.float64)


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed enclosed volume by the divergence theorem, float64: sum a·(b×c) / 6."""
    return signed_volume_and_area(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64))[0]


class _EdgeCounts:
    """Edge statistics; ``lo``, ``hi`` : (E,) int64 endpoints of the distinct undirected
    edges, sorted by (lo, hi), lo <= hi."""

    __slots__ = ("boundary", "nonmanifold", "repeated_directed", "lo", "hi")

    def __init__(self, boundary: int, nonmanifold: int, repeated_directed: int, lo: np.ndarray, hi: np.ndarray):
        self.boundary = boundary
        self.nonmanifold = nonmanifold
        self.repeated_directed = repeated_directed
        self.lo = lo
        self.hi = hi


def _edge_counts(f: np.ndarray, nv: int) -> _EdgeCounts:
    """Undirected edge use counts and repeated directed edges with one sort.

    Each directed edge (u, w) becomes ``2·(min·nv + max) + [u < w]``: sorted, runs of
    equal ``key >> 1`` are the undirected edges, runs of equal keys the directed ones.
    """
    u = f.reshape(-1)
    w = f[:, [1, 2, 0]].reshape(-1)
    key = edge_keys(u, w, nv) * 2 + (u < w)
    key.sort()
    und = key >> 1
    und_start = np.empty(len(key), bool)
    und_start[0] = True
    np.not_equal(und[1:], und[:-1], out=und_start[1:])
    starts = np.flatnonzero(und_start)
    counts = np.diff(np.append(starts, len(key)))
    dir_start = np.empty(len(key), bool)
    dir_start[0] = True
    np.not_equal(key[1:], key[:-1], out=dir_start[1:])
    dstarts = np.flatnonzero(dir_start)
    dcounts = np.diff(np.append(dstarts, len(key)))
    return _EdgeCounts(
        boundary=int((counts == 1).sum()),
        nonmanifold=int((counts > 2).sum()),
        repeated_directed=int((dcounts > 1).sum()),
        lo=und[starts] // nv,
        hi=und[starts] % nv,
    )


def _edge_counts_from(adjacency: EdgeAdjacency) -> _EdgeCounts:
    """``_edge_counts`` from the edge sort of the same faces, where no edge has 3+ faces
    (a manifold edge is then a repeated directed edge exactly when it is inconsistent)."""
    count = adjacency.count
    return _EdgeCounts(
        boundary=int(np.count_nonzero(count == 1)),
        nonmanifold=0,
        repeated_directed=int(np.count_nonzero(~adjacency.consistent)),
        lo=adjacency.edges[:, 0],
        hi=adjacency.edges[:, 1],
    )


def manifold3d_status(v: np.ndarray, f: np.ndarray) -> tuple[ManifoldStatus, str | None]:
    """manifold3d's verdict on the mesh as (our status, its message when not ``no_error``)."""
    import manifold3d as m3d

    try:
        mesh = m3d.Mesh(
            vert_properties=np.ascontiguousarray(v, dtype=np.float32),
            tri_verts=np.ascontiguousarray(f, dtype=np.uint32),
        )
        status = m3d.Manifold(mesh).status()
    except Exception as err:  # 4.x raises ManifoldError for what 3.x returned as a status
        return status_from_manifold3d(str(err)), f"{type(err).__name__}: {err}"
    ours = status_from_manifold3d(getattr(status, "name", str(status)))
    return ours, None if ours == "no_error" else str(status)


def status_from_manifold3d(spelling: str) -> ManifoldStatus:
    """Map any manifold3d spelling of a status (``NoError``, ``Error.NoError``, ``No error``,
    ``Non-finite vertex``, ``ManifoldError: Not manifold``) to ours; an unknown one is ``exception``."""
    name = re.split(r"[.:]", spelling)[-1].strip()
    snake = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name)
    snake = re.sub(r"[^a-z0-9]+", "_", snake.lower()).strip("_")
    return snake if snake in _STATUSES else "exception"  # type: ignore[return-value]


_STATUSES = frozenset(get_args(ManifoldStatus)) - {"not_run", "exception"}
