"""Shells of no volume that a resolve leaves beside the body, dropped (Segal & Sequin keep every
piece the classification keeps; these are the pieces a tolerance leaves without a body).

A fold of a crack's stitch, crossing the surface it folds over, is cut into a closed pocket that
meets the body only along the intersection curve: split there (one copy of the curve per side),
it is a shell of its own, of no volume. When the arrangement gives the pocket's two sides their own
copies of its points, the pocket comes out as open fans that only close when those coincident
copies are taken as one.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .geometry import F64, I64, B, edge_table, face_components

# A shell with less than this fraction of the largest shell's volume (or of the input shells it came
# from, when the caller names them: a small part of a big model is no pocket of the big part) is a
# sliver (of cut pieces) ...
SLIVER_VOLUME = 1e-6
# ... and one flatter than this fraction of the diagonal on average (2 volume / area) is a sliver
# even with whole input faces: thinner than the pipeline's merge radius for nearby vertices.
SLIVER_THICKNESS = 1e-4


def sliver_shells(vertices: F64, faces: I64, source: I64, shell: I64, n_shells: int, cut_faces: I64,
                  diag: float, largest: float | None = None, layer: B | None = None, origin: F64 | None = None) -> B:
    """(n_shells,) bool: shells (shell (m,) label per face) under SLIVER_VOLUME of the largest |volume|
    (``largest``, or the largest of these shells; with ``origin`` (m,), the |volume| of the input shell
    each face comes from, the largest of those among the shell's faces, when that is less), holding a cut piece (cut_faces: the input faces the
    cut replaced; a fold's pocket may hold a whole stitch triangle too) or flat (mean thickness 2V/A
    under SLIVER_THICKNESS of the mesh's diagonal ``diag``), with four faces at least unless they have
    no area at all, and no face lying on another of its shell (``layer`` (m,): a fill lying on a face
    is input surface)."""
    tri = vertices[faces]
    six_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    vol = np.abs(np.bincount(shell, weights=six_vol, minlength=n_shells)) / 6
    area = np.bincount(shell, weights=0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                                             axis=1), minlength=n_shells)
    # a fin of two coincident faces, or a thick pocket of whole faces (a fill lying on a face), is
    # input surface; a fin with no area is nothing
    cut = np.bincount(shell, weights=np.isin(source, cut_faces), minlength=n_shells) > 0
    flat = 2 * vol <= SLIVER_THICKNESS * diag * area
    no_area = area <= (SLIVER_THICKNESS * diag) ** 2
    pocket = (np.bincount(shell, minlength=n_shells) >= 4) | no_area
    layers = np.zeros(n_shells, bool) if layer is None else np.bincount(shell, weights=layer, minlength=n_shells) > 0
    top = np.full(n_shells, vol.max(initial=0.0) if largest is None else largest)
    if origin is not None:
        own = np.zeros(n_shells)
        np.maximum.at(own, shell, origin)
        top = np.minimum(top, own)
    return (vol < SLIVER_VOLUME * top) & (cut | flat) & pocket & ~layers


def drop_slivers(vertices: F64, faces: I64, source: I64, contact: B, n_shells: int, shell: I64, cut_faces: I64,
                 layer: B | None = None, origin: F64 | None = None) -> tuple[F64, I64, I64, B, int, I64, int]:
    """The closed shells that ``sliver_shells`` finds dropped (none when all of them are): vertices,
    faces, source, contact, shell count and label per face after, and how many were dropped."""
    small = sliver_shells(vertices, faces, source, shell, n_shells, cut_faces, _diagonal(vertices), layer=layer,
                          origin=origin)
    if not small.any() or small.all():
        return vertices, faces, source, contact, n_shells, shell, 0
    keep = ~small[shell]
    used, inverse = np.unique(faces[keep].ravel(), return_inverse=True)
    _, relabel = np.unique(shell[keep], return_inverse=True)
    return (vertices[used], inverse.reshape(-1, 3).astype(np.int64), source[keep], contact[keep],
            int((~small).sum()), relabel.astype(np.int64), int(small.sum()))


def drop_open_slivers(vertices: F64, faces: I64, source: I64, contact: B, cut_faces: I64, max_genus: int,
                      ) -> tuple[F64, I64, I64, B, int]:
    """Shells with an edge that is not closed which, their coincident vertices taken as one, close
    into slivers (``sliver_shells``, against the largest shell's volume) dropped, unless what is left
    has a higher genus than ``max_genus`` (the input's: a handle left where the pockets were is an
    arrangement error, not a union). Returns vertices, faces, source, contact and how many such
    pockets were dropped."""
    edges, fe = edge_table(faces)
    cnt = np.bincount(fe.ravel(), minlength=len(edges))
    forward = (faces.ravel() < faces[:, [1, 2, 0]].ravel()).astype(np.int64)
    fw = np.bincount(fe.ravel(), weights=forward, minlength=len(edges))
    bad_edge = (cnt != 2) | (2 * fw != cnt)
    if not bad_edge.any():
        return vertices, faces, source, contact, 0
    n, shell = face_components(faces, len(vertices))
    open_shell = np.zeros(n, bool)
    open_shell[shell[bad_edge[fe].any(axis=1)]] = True
    tri = vertices[faces]
    six_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    largest = float(np.abs(np.bincount(shell, weights=six_vol, minlength=n)).max()) / 6
    cand = np.flatnonzero(open_shell[shell])
    _, welded = np.unique(vertices[faces[cand]].reshape(-1, 3), axis=0, return_inverse=True)
    wf = welded.reshape(-1, 3).astype(np.int64)
    k, group = _closed_groups(wf)
    if k == 0:
        return vertices, faces, source, contact, 0
    closed = group >= 0
    small = sliver_shells(_welded_points(vertices, faces[cand], wf), wf[closed], source[cand][closed], group[closed],
                          k, cut_faces, _diagonal(vertices), largest)
    drop = np.zeros(len(faces), bool)
    drop[cand[closed]] = small[group[closed]]
    if not drop.any():
        return vertices, faces, source, contact, 0
    used, inverse = np.unique(faces[~drop].ravel(), return_inverse=True)
    if genus(inverse.reshape(-1, 3), len(used)) > max_genus:
        return vertices, faces, source, contact, 0
    return (vertices[used], inverse.reshape(-1, 3).astype(np.int64), source[~drop], contact[~drop],
            int(small.sum()))


def genus(faces: I64, n_vertices: int) -> int:
    """Sum over the shells (through shared vertices) of (2 - V + E - F) / 2, rounded down."""
    if len(faces) == 0:
        return 0
    n, shell = face_components(faces, n_vertices)
    edges, _ = edge_table(faces)
    v_shell = np.full(n_vertices, -1, np.int64)
    v_shell[faces.ravel()] = np.repeat(shell, 3)
    chi = (np.bincount(v_shell[v_shell >= 0], minlength=n) - np.bincount(v_shell[edges[:, 0]], minlength=n)
           + np.bincount(shell, minlength=n))
    return int(np.sum(np.maximum(2 - chi, 0)) // 2)


def _diagonal(vertices: F64) -> float:
    return float(np.linalg.norm(np.ptp(vertices, axis=0))) if len(vertices) else 0.0


def _welded_points(vertices: F64, faces: I64, welded: I64) -> F64:
    """(w, 3) the point of each welded vertex."""
    out = np.zeros((int(welded.max()) + 1, 3))
    out[welded.ravel()] = vertices[faces.ravel()]
    return out


def _closed_groups(faces: I64) -> tuple[int, I64]:
    """Components of faces (through shared edges) in which every edge has two faces, one each way:
    (count, label per face, -1 for faces of other components)."""
    m = len(faces)
    edges, fe = edge_table(faces)
    cnt = np.bincount(fe.ravel(), minlength=len(edges))
    forward = (faces.ravel() < faces[:, [1, 2, 0]].ravel()).astype(np.int64)
    fw = np.bincount(fe.ravel(), weights=forward, minlength=len(edges))
    good = (cnt == 2) & (2 * fw == cnt)
    face_of = np.repeat(np.arange(m), 3)
    order = np.argsort(fe.ravel(), kind="stable")
    e_sorted, f_sorted = fe.ravel()[order], face_of[order]
    pair = (e_sorted[1:] == e_sorted[:-1]) & good[e_sorted[1:]]
    a, b = f_sorted[:-1][pair], f_sorted[1:][pair]
    graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(m, m))
    n, label = connected_components(graph, directed=False)
    ok = np.ones(n, bool)
    ok[label[(~good[fe]).any(axis=1)]] = False
    if not ok.any():
        return 0, np.full(m, -1, np.int64)
    remap = np.full(n, -1, np.int64)
    remap[ok] = np.arange(int(ok.sum()))
    return int(ok.sum()), remap[label]
