"""Resolve's clean-up of what it keeps: shells touching along an edge or at a point split apart, and the
pockets of no volume that folds and stitched cracks leave, open or closed, dropped (slivers.py).

A boolean drops no slivers: only resolve, whose input is one possibly folded surface, calls these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrangement import Arrangement
from .geometry import F64, I64, B, edge_table, face_components
from .slivers import drop_open_slivers, drop_slivers, genus
from .touching import split_touching
from .verdict import closed_surface


@dataclass(frozen=True)
class Kept:
    """The faces a result keeps: vertices (n,3), faces (m,3), the input face of each (m,), and
    contact (m,) bool: where two bodies touch face to face."""

    vertices: F64
    faces: I64
    source: I64
    contact: B


def shell_volumes(vertices: F64, faces: I64, face_shell: I64, n_shells: int) -> F64:
    """(shells,) |signed volume| of each input shell."""
    tri = vertices[faces]
    six_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    return np.abs(np.bincount(face_shell, weights=six_vol, minlength=n_shells)) / 6


def split_and_drop_open(arr: Arrangement, kept: Kept, layer: B, shell_volume: F64) -> tuple[Kept, int, int, F64]:
    """Vertices where shells touch split (split_touching_shells), then the open pockets dropped
    (slivers.drop_open_slivers). shell_volume (input shells,): a sliver is small beside its own
    shells. Returns what is kept, the vertex copies added, the pockets dropped, and (t,3,3) the
    triangles before the drop."""
    origin = shell_volume[arr.face_shell[kept.source]]
    vertices, faces, n_split = split_touching_shells(kept.vertices, kept.faces, arr.face_shell[kept.source],
                                                     kept.source, kept.contact, arr.cut.faces_cut, layer, origin)
    before = vertices[faces]
    vertices, faces, source, contact, n_open = drop_open_slivers(
        vertices, faces, kept.source, kept.contact, arr.cut.faces_cut, genus(arr.faces, len(arr.vertices)))
    return Kept(vertices, faces, source, contact), n_split, n_open, before


def drop_closed(arr: Arrangement, kept: Kept, n_out: int, out_shell: I64, layer: B,
                shell_volume: F64) -> tuple[Kept, int, I64, int]:
    """The closed pockets of no volume cut off and dropped (slivers.drop_slivers). Returns what is
    kept, the shell count and shell of each face after, and how many were dropped."""
    vertices, faces, source, contact, n_out, out_shell, n_slivers = drop_slivers(
        kept.vertices, kept.faces, kept.source, kept.contact, n_out, out_shell, arr.cut.faces_cut, layer,
        shell_volume[arr.face_shell[kept.source]])
    return Kept(vertices, faces, source, contact), n_out, out_shell, n_slivers


def split_touching_shells(vertices: F64, faces: I64, face_shell: I64, source: I64, contact: B, cut_faces: I64,
                          layer: B, origin: F64) -> tuple[F64, I64, int]:
    """split_touching, an X of one shell paired across its solid wedges where that, once the sliver
    pockets it cuts off are dropped, leaves the shells and the Euler characteristic pairing across
    the empty wedges gives (the pockets of a fold go; no tunnel opens along the edge), else across
    the empty wedges."""
    split = {across: split_touching(vertices, faces, face_shell, across) for across in ("empty", "solid")}
    if np.array_equal(split["empty"][1], split["solid"][1]):
        return split["empty"]
    shape: dict[str, tuple[int, int] | None] = {}
    for across, (v, f, _) in split.items():
        if not closed_surface(f):
            shape[across] = None
            continue
        n, shell = face_components(f, len(v))
        v2, f2, *_, n2, _, _ = drop_slivers(v, f, source, contact, n, shell, cut_faces, layer, origin)
        edges, _ = edge_table(f2)
        shape[across] = (n2, len(np.unique(f2)) - len(edges) + len(f2))
    return split["solid"] if shape["solid"] is not None and shape["solid"] == shape["empty"] else split["empty"]
