"""Clean a triangle soup: weld, drop degenerate and duplicate faces, drop unused vertices.

Everything here is exact -- no tolerance. A face is dropped only when it bounds no
area at all: a repeated vertex index, or three distinct but exactly collinear
corners. Slivers of tiny positive area are real surface and stay. Removing a
collinear face can leave a zero-width crack along its long edge (a T-junction); the
matching stage closes such cracks like any other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from worker.repair.background import Background, core_to_spare
from worker.repair.errors import NonFiniteMeshError
from worker.repair.geometry import FACE_BLOCK, face_blocks
from worker.repair.report import CleanupReport, RemovedItem
from worker.repair.tolerances import CROSS_ERROR_BOUND
from worker.repair.topology import kernels
from worker.repair.topology.adjacency import EdgeAdjacency, edge_face_adjacency
from worker.repair.topology.weld import group_identical_rows, weld_vertices

# From this many faces the zero-area test runs beside the weld (below, ~20 ms: not worth a thread).
PARALLEL_MIN_FACES = 100_000


@dataclass(frozen=True)
class CleanResult:
    """Cleaned mesh.

    vertices : (k, 3) float64, each a bit-identical input vertex, all referenced
    faces : (m', 3) int64, kept faces in input order and orientation
    face_index : (m',) int64, ``faces[i]`` came from input face ``face_index[i]``;
        ``vertices[faces] == vertices_in[faces_in[face_index]]``
    report : the counts
    removed : one item per kind of removal that happened
    adjacency : ``edge_face_adjacency(faces)`` under way in a thread, when asked for and the faces are the
        welded ones (nothing removed), else None
    double_sided : (j, 3, 3) float64 corners of the kept faces whose opposite copy was dropped (a
        double-sided sheet: the pair's winding number is 0 everywhere, so it encloses nothing)
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_index: np.ndarray
    report: CleanupReport
    removed: list[RemovedItem]
    adjacency: Background[EdgeAdjacency] | None = None
    double_sided: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))


def clean_soup(vertices: np.ndarray, faces: np.ndarray, *, sort_edges: bool = False) -> CleanResult:
    """Weld bit-identical vertices; drop repeated-index, zero-area and duplicate faces.

    vertices : (n, 3) float64, finite (NonFiniteMeshError otherwise); faces : (m, 3) int64.
    Duplicates are faces on the same vertex set as an earlier face, in either
    orientation (an opposite pair is a double-sided sheet); the first is kept.
    sort_edges : on a big mesh, start the topology's edge sort beside the duplicate test (``adjacency``)
    """
    # a face's corners are the same numbers before the weld as after it, so on a big mesh the
    # zero-area test runs on the input's corners in a thread (numpy releases the GIL) beside the weld
    ahead = Background(lambda: _zero_area_of_input(vertices, faces)) if len(faces) >= PARALLEL_MIN_FACES and core_to_spare() else None
    weld = weld_vertices(vertices, faces)
    v, f = weld.vertices, weld.faces
    if not np.isfinite(v).all():
        bad = int((~np.isfinite(v).all(axis=1)).sum())
        raise NonFiniteMeshError(f"{bad} distinct vertices have NaN or inf coordinates")

    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    if ahead is not None:
        zero_area = ahead.result() & ~repeated
    elif repeated.any():
        zero_area = np.zeros(len(f), bool)
        candidates = np.flatnonzero(~repeated)
        zero_area[candidates] = _zero_area(v, f[candidates])
    else:
        zero_area = _zero_area(v, f)

    alive = np.flatnonzero(~(repeated | zero_area))
    fa = f[alive] if len(alive) < len(f) else f
    # the edge sort of the welded faces in a thread (numpy releases the GIL) beside the duplicate test;
    # handed on when the test finds none (the faces stay as they are), else wasted
    sort_ahead = Background(lambda: edge_face_adjacency(f)) \
        if sort_edges and len(f) >= PARALLEL_MIN_FACES and len(alive) == len(f) and core_to_spare() else None
    rep = _first_with_same_vertices(fa)
    is_dup = rep != np.arange(len(fa))
    opposite = is_dup & (_orientation(fa) != _orientation(fa[rep])) if is_dup.any() else np.zeros(len(fa), bool)
    reversed_dup = int(opposite.sum())

    face_index = alive[~is_dup]
    # the weld left no vertex unreferenced: with every face kept there is nothing to drop
    v_out, f_out = drop_unreferenced(v, f[face_index]) if len(face_index) < len(f) else (v, f)

    n_repeated, n_zero, n_dup = int(repeated.sum()), int(zero_area.sum()), int(is_dup.sum())
    n_unused = weld.n_unreferenced + len(v) - len(v_out)
    report = CleanupReport(
        vertices_in=len(weld.inverse),
        vertices_welded=weld.n_welded,
        unreferenced_vertices=n_unused,
        degenerate_repeated_index=n_repeated,
        degenerate_zero_area=n_zero,
        duplicate_faces=n_dup,
        faces_out=len(f_out),
        vertices_out=len(v_out),
    )
    removed = [
        RemovedItem(kind=kind, count=count, reason=reason)
        for kind, count, reason in (
            (
                "degenerate_faces",
                n_repeated,
                "a vertex index repeated after welding bit-identical vertices: the face has no area",
            ),
            (
                "zero_area_faces",
                n_zero,
                "three distinct but exactly collinear vertices: zero area; removing one may leave "
                "a zero-width crack along its longest edge, closed by matching",
            ),
            (
                "duplicate_faces",
                n_dup,
                f"same vertex set as an earlier face, which is kept; {reversed_dup} of them with the "
                "opposite orientation (double-sided sheet)",
            ),
            ("unreferenced_vertices", n_unused, "used by no remaining face"),
        )
        if count
    ]
    double_sided = v[fa[np.unique(rep[opposite])]] if reversed_dup else np.zeros((0, 3, 3))
    return CleanResult(vertices=v_out, faces=f_out, face_index=face_index, report=report, removed=removed,
                       adjacency=sort_ahead if f_out is f else None, double_sided=double_sided)


def drop_unreferenced(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices some face uses, in order, and the faces renumbered to them."""
    used = np.zeros(len(vertices), bool)
    used[faces.reshape(-1)] = True
    return vertices[used], (np.cumsum(used) - 1)[faces]


def _first_with_same_vertices(f: np.ndarray) -> np.ndarray:
    """(m,) int64: for each face, the first face on the same three vertices (itself if none).

    Most meshes have no duplicate at all: one pass over a hash set of the packed vertex triples
    (the compiled kernel, when built) or one value sort of them shows it, and only otherwise are
    the faces grouped.
    """
    if kernels.faces_distinct(f):
        return np.arange(len(f), dtype=np.int64)
    a, b, c = (np.ascontiguousarray(f[:, k]) for k in range(3))
    low = np.minimum(np.minimum(a, b), c)
    high = np.maximum(np.maximum(a, b), c)
    middle = a + b + c - low - high  # each row sorted, without a sort
    bits = max(int(high.max()).bit_length(), 1) if len(f) else 1
    if 3 * bits <= 63:
        key = (low << (2 * bits)) | (middle << bits) | high
        key.sort()
        if not np.any(key[1:] == key[:-1]):
            return np.arange(len(f), dtype=np.int64)
    inverse, first = group_identical_rows(np.stack([low, middle, high], axis=1))
    return first[inverse]


def _orientation(f: np.ndarray) -> np.ndarray:
    """(m, 3) distinct indices -> (m,) bool: the cyclic order from the smallest index
    is increasing, i.e. the face is an even permutation of its sorted indices."""
    k = np.argmin(f, axis=1)
    rows = np.arange(len(f))
    return f[rows, (k + 1) % 3] < f[rows, (k + 2) % 3]


def _zero_area_of_input(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``_zero_area`` on the unwelded input (checked finite and in range afterwards, by the weld)."""
    with np.errstate(all="ignore"):
        vertices = np.asarray(vertices).reshape(-1, 3)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if _is_plain_soup(vertices, faces):
            return _zero_area_of_soup(vertices)
        return _zero_area(vertices.astype(np.float64, copy=False), faces)


def _is_plain_soup(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Face i is vertices 3i, 3i + 1, 3i + 2 (what the STL reader returns)."""
    return len(vertices) == 3 * len(faces) and np.array_equal(faces.reshape(-1), np.arange(len(vertices)))


def _zero_area_of_soup(vertices: np.ndarray) -> np.ndarray:
    """``_zero_area`` of a plain soup (face i = rows 3i..3i+2, float32 or float64), read through strided
    views of its rows: no float64 copy of the whole soup and no gathers (half the CPU at 1M faces)."""
    corners = vertices.reshape(-1, 3, 3)
    near = kernels.near_collinear_soup(vertices, CROSS_ERROR_BOUND)  # the same test, compiled, when built
    if near is None:
        near = np.empty(len(corners), bool)
        for s in face_blocks(len(corners)):
            block = corners[s : s + FACE_BLOCK]
            near[s : s + FACE_BLOCK] = _near_collinear([block[:, 0, j].astype(np.float64) for j in range(3)],
                                                       [block[:, 1, j] for j in range(3)],
                                                       [block[:, 2, j] for j in range(3)])
    out = np.zeros(len(near), bool)
    idx = np.flatnonzero(near)
    if len(idx):
        out[idx] = _exactly_collinear(vertices.reshape(-1, 3, 3)[idx].astype(np.float64))
    return out


def _zero_area(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(m,) bool, exactly: the three corners are collinear (cross product exactly 0).

    Float64 decides wherever the cross product is clearly non-zero; the few faces
    within the rounding bound are decided in exact integer arithmetic.
    """
    columns = np.ascontiguousarray(v.T)
    near = np.empty(len(f), bool)
    for s in face_blocks(len(f)):
        corner = np.ascontiguousarray(f[s : s + FACE_BLOCK].T)
        near[s : s + FACE_BLOCK] = _near_collinear(*([np.take(columns[j], corner[k]) for j in range(3)]
                                                     for k in range(3)))
    out = np.zeros(len(f), bool)
    idx = np.flatnonzero(near)
    if len(idx):
        out[idx] = _exactly_collinear(np.stack([v[f[idx, k]] for k in range(3)], axis=1))
    return out


def _near_collinear(a: list[np.ndarray], b: list[np.ndarray], c: list[np.ndarray]) -> np.ndarray:
    """(m,) bool: the float64 cross product (b − a) × (c − a) is within its rounding bound of 0.

    a : three (m,) float64 coordinate columns of the first corners; b, c : those of the second and
    third corners, float64 or float32 (widened exactly by the subtraction: the same numbers).
    """
    d1 = [np.subtract(b[j], a[j]) for j in range(3)]
    d2 = [np.subtract(c[j], a[j]) for j in range(3)]
    near = np.ones(len(a[0]), bool)
    for i, j in ((1, 2), (2, 0), (0, 1)):  # column by column, in place: the same numbers as on rows
        p, q = d1[i] * d2[j], d1[j] * d2[i]
        gap = np.subtract(p, q)
        np.abs(gap, out=gap)
        np.abs(p, out=p)
        np.abs(q, out=q)
        p += q
        p *= CROSS_ERROR_BOUND
        near &= gap <= p
    return near


def _exactly_collinear(tri: np.ndarray) -> np.ndarray:
    """(k, 3, 3) float64 corners -> (k,) bool, decided with Python integers.

    Each finite double is an integer times a power of two; scaling a triangle by the
    smallest power in it makes every coordinate an integer without rounding.
    """
    mant, expo = np.frexp(tri)
    ints = (mant * 2.0**53).astype(np.int64)
    expo = expo.astype(np.int64) - 53
    expo = np.where(ints == 0, np.iinfo(np.int64).max, expo)
    base = expo.reshape(len(tri), -1).min(axis=1)
    base = np.where(base == np.iinfo(np.int64).max, 0, base)
    shift = np.where(ints == 0, 0, expo - base[:, None, None])
    exact = ints.astype(object) * (np.ones_like(shift, dtype=object) << shift.astype(object))
    d1, d2 = exact[:, 1] - exact[:, 0], exact[:, 2] - exact[:, 0]
    zero = np.ones(len(tri), bool)
    for i, j in ((1, 2), (2, 0), (0, 1)):
        zero &= (d1[:, i] * d2[:, j] - d1[:, j] * d2[:, i]) == 0
    return zero
