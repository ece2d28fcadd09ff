"""Curved solids tessellated face by face, as a CAD exporter does (fixtures for the matching of
cracks along curved edges, issue 11).

Each face of the B-rep is meshed on its own, with its own chord count along every edge it
has: every vertex lies on the true surface, but the two sides of a curved edge cut it into
different chords, so the crack between them is the coarser side's chord sagitta, varying
along the edge with the curvature. No vertex is shared between two faces.
"""

from __future__ import annotations

import numpy as np

from tests.repair.test_match import assemble


def torus_point(u: np.ndarray, v: np.ndarray, big: float, small: float) -> np.ndarray:
    """Points (..., 3) of the torus about z: u around the axis, v around the tube."""
    ring = big + small * np.cos(v)
    return np.stack([ring * np.cos(u), ring * np.sin(u), small * np.sin(v)], -1)


def torus_distance(p: np.ndarray, big: float, small: float) -> np.ndarray:
    """(k,) distance of points (k, 3) to the torus surface."""
    return np.abs(np.hypot(np.hypot(p[:, 0], p[:, 1]) - big, p[:, 2]) - small)


def _grid_faces(nu: int, nv: int, wrap_v: bool) -> np.ndarray:
    """Triangles of an (nu + 1) × (nv + 1) vertex grid (nv columns when wrap_v), u × v outward."""
    cols = nv if wrap_v else nv + 1
    idx = np.arange((nu + 1) * cols).reshape(nu + 1, cols)
    j1 = (np.arange(nv) + 1) % cols
    a, b = idx[:-1, :nv], idx[1:, :nv]
    c, d = idx[1:][:, j1], idx[:-1][:, j1]
    return np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])


def chorded_torus(big: float = 40.0, small: float = 15.0, u_cuts: int = 3, v_cuts: int = 2,
                  counts: tuple[tuple[int, int], ...] = ((7, 9), (11, 6), (5, 13), (9, 7), (6, 11), (13, 5)),
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A torus split into u_cuts × v_cuts faces (meridians u = 2πk/u_cuts, parallels
    v = 2πk/v_cuts), face k meshed with counts[k % len] = (chords along u, chords along v):
    neighbours cut their shared circle arcs into different chords. float32 vertices, as an
    STL holds them."""
    patches = []
    for i in range(u_cuts):
        for j in range(v_cuts):
            nu, nv = counts[(i * v_cuts + j) % len(counts)]
            u = 2 * np.pi * (i + np.arange(nu + 1) / nu) / u_cuts
            wrap = v_cuts == 1
            nv_pts = nv if wrap else nv + 1
            v = 2 * np.pi * (j + np.arange(nv_pts) / nv) / v_cuts
            U, V = np.meshgrid(u, v, indexing="ij")
            patches.append((torus_point(U, V, big, small).reshape(-1, 3), _grid_faces(nu, nv, wrap)))
    vertices, faces, _ = assemble(patches)
    return vertices.astype(np.float32).astype(np.float64), faces


def max_sagitta(big: float, small: float, u_cuts: int, v_cuts: int, counts) -> float:
    """The widest crack of ``chorded_torus``: the largest chord sagitta along any face edge."""
    nu = np.array([c[0] for c in counts], dtype=np.float64)
    nv = np.array([c[1] for c in counts], dtype=np.float64)
    along_u = (big + small) * (1 - np.cos(np.pi / (u_cuts * nu)))
    along_v = small * (1 - np.cos(np.pi / (v_cuts * nv)))
    return float(max(along_u.max(), along_v.max()))


def cylinder_distance(p: np.ndarray, radius: float, height: float) -> np.ndarray:
    """(k,) distance of points (k, 3) to the surface of the solid r ≤ radius, 0 ≤ z ≤ height."""
    r = np.hypot(p[:, 0], p[:, 1])
    z = p[:, 2]
    outside = np.hypot(np.maximum(r - radius, 0.0), np.maximum(np.maximum(-z, z - height), 0.0))
    inside = np.minimum(radius - r, np.minimum(z, height - z))
    return np.where(outside > 0, outside, np.abs(inside))


def split_cylinder(radius: float = 30.0, height: float = 20.0,
                   sides: tuple[tuple[int, int], ...] = ((23, 7), (31, 5), (19, 9)),
                   caps: tuple[int, int] = (40, 47)) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder whose side is split along len(sides) generatrices into faces, face k
    meshed with sides[k] = (chords around, rings up), and whose caps are fans of caps[k]
    chords: the side's faces meet along straight lines (T-junctions, no gap), each cap meets
    the side's faces along a circle cut into different chords on the two sides (the crack is
    the sagitta). float32 vertices."""
    k = len(sides)
    patches = []
    for i, (na, nr) in enumerate(sides):
        t = 2 * np.pi * (i + np.arange(na + 1) / na) / k
        T, Z = np.meshgrid(t, np.linspace(0.0, height, nr + 1), indexing="ij")
        pts = np.stack([radius * np.cos(T), radius * np.sin(T), Z], -1).reshape(-1, 3)
        patches.append((pts, _grid_faces(na, nr, False)[:, ::-1]))
    for z, n, up in ((0.0, caps[0], False), (height, caps[1], True)):
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.stack([radius * np.cos(t), radius * np.sin(t), np.full(n, z)], -1)
        j = np.arange(n)
        fan = np.stack([np.full(n, n), j, (j + 1) % n], -1)
        patches.append((np.vstack([ring, [[0.0, 0.0, z]]]), fan if up else fan[:, ::-1]))
    vertices, faces, _ = assemble(patches)
    return vertices.astype(np.float32).astype(np.float64), faces
