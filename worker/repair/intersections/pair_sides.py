"""Where each face of a candidate pair lies against the other's plane (Segal & Sequin, "Intersection
classification", Fig. 18's tolerance regions): the signed distances and signs of the corners, which
pairs meet, and which neighbouring faces lie in one plane."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .endpoints import plane_signs
from .flags import Flag, pt
from .geometry import F64, I64, B
from .tolerances import Tolerances


@dataclass(frozen=True)
class PairSides:
    """Pairs of faces f[i], g[i] sharing no edge: each face's corners (k,3,3) against the other's plane,
    signed distances (k,3), their signs within tolerance (0: in the plane) and whether ambiguous (Fig. 18c)."""

    f: I64
    g: I64
    shared: np.ndarray  # (k,3,3) corner a of f is corner b of g
    tri_f: F64
    tri_g: F64
    d_f: F64
    d_g: F64
    s_f: I64
    s_g: I64
    amb_f: np.ndarray
    amb_g: np.ndarray


def plane_sides(vertices: F64, faces: I64, normals: F64, offsets: F64, pairs: I64, shared: np.ndarray,
                 tol: Tolerances) -> PairSides:
    f, g = pairs[:, 0], pairs[:, 1]
    tri_f, tri_g = vertices[faces[f]], vertices[faces[g]]
    d_f = np.einsum("kjc,kc->kj", tri_f, normals[g]) - offsets[g][:, None]
    d_g = np.einsum("kjc,kc->kj", tri_g, normals[f]) - offsets[f][:, None]
    d_f[shared.any(axis=2)] = 0.0  # a shared vertex lies in both planes exactly
    d_g[shared.any(axis=1)] = 0.0
    s_f, amb_f = plane_signs(d_f, tol)
    s_g, amb_g = plane_signs(d_g, tol)
    return PairSides(f=f, g=g, shared=shared, tri_f=tri_f, tri_g=tri_g, d_f=d_f, d_g=d_g, s_f=s_f, s_g=s_g,
                  amb_f=amb_f, amb_g=amb_g)


def meeting(sides: PairSides) -> B:
    """(k,) each face reaches both sides of the other's plane (or into it). A shared vertex counts on
    either side: faces meeting only there (their other corners strictly on one side of the other's
    plane) touch at that vertex and have no segment."""
    sh_f, sh_g = sides.shared.any(axis=2), sides.shared.any(axis=1)
    s_f, s_g = sides.s_f, sides.s_g
    crosses_f = ~(np.all((s_f > 0) | sh_f, axis=1) | np.all((s_f < 0) | sh_f, axis=1))
    crosses_g = ~(np.all((s_g > 0) | sh_g, axis=1) | np.all((s_g < 0) | sh_g, axis=1))
    return crosses_f & crosses_g


def flag_ambiguous(sides: PairSides, meet: B, flags: list[Flag]) -> None:
    """A flag for (the first 50 of) the meeting pairs with a corner partly inside the other's slab."""
    amb_f, amb_g = sides.amb_f, sides.amb_g
    amb = (amb_f.any(axis=1) | amb_g.any(axis=1)) & meet
    for i in np.flatnonzero(amb)[:50]:
        j = int(np.argmax(amb_f[i])) if amb_f[i].any() else int(np.argmax(amb_g[i]))
        p = sides.tri_f[i, j] if amb_f[i].any() else sides.tri_g[i, j]
        flags.append(Flag("ambiguous_vertex_plane", [int(sides.f[i]), int(sides.g[i])], pt(p),
                          "vertex tolerance region partly inside the face slab (Fig. 18c); decided by its centre"))


def flat_neighbours(vertices: F64, faces: I64, normals: F64, offsets: F64, pairs: I64, shared: np.ndarray,
                     tol: Tolerances, flags: list[Flag]) -> list[I64]:
    """The pairs (k,2) of faces sharing an edge that lie in one plane within tolerance (as a list of at
    most one array); a fold where both apexes lie on the same side of the shared edge is flagged."""
    fa, ga = pairs[:, 0], pairs[:, 1]
    g_third = np.argmin(shared.any(axis=1), axis=1)  # corner of g not shared
    f_third = np.argmin(shared.any(axis=2), axis=1)
    apex_g = vertices[faces[ga, g_third]]
    apex_f = vertices[faces[fa, f_third]]
    d_apex = np.einsum("ij,ij->i", apex_g, normals[fa]) - offsets[fa]
    flat = np.abs(d_apex) <= tol.face
    if not flat.any():
        return []
    e0 = vertices[faces[fa, (f_third + 1) % 3]]
    e1 = vertices[faces[fa, (f_third + 2) % 3]]
    side_f = np.einsum("ij,ij->i", np.cross(e1 - e0, apex_f - e0), normals[fa])
    side_g = np.einsum("ij,ij->i", np.cross(e1 - e0, apex_g - e0), normals[fa])
    fold = flat & (side_f * side_g > 0)
    for i in np.flatnonzero(fold)[:50]:
        flags.append(Flag("coplanar_fold", [int(fa[i]), int(ga[i])], pt(apex_g[i]),
                          "neighbouring faces fold onto each other"))
    return [np.column_stack([fa[flat], ga[flat]])]
