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


def oriented(points: np.ndarray, faces: np.ndarray, outward) -> np.ndarray:
    """faces turned so each normal agrees with outward(centroids) (k, 3)."""
    tri = points[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", n, outward(tri.mean(axis=1))) < 0
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    return out


def filleted_block(size: tuple[float, float, float] = (40.0, 40.0, 20.0), radius: float = 10.0,
                   fillet_chords: int = 2, arc_chords: tuple[int, int] = (24, 19), jitter: float = 0.0,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The block [0, w] × [0, d] × [0, h] with its vertical edge at (w, d) rounded to radius, each
    face meshed on its own, as a CAD export with jittered points: four flat sides (grids of their own
    density), the fillet with fillet_chords around, the bottom and top fans from their centre whose
    borders run on the arc with arc_chords (fine). Every vertex is moved by up to jitter in a random
    direction (seeded). float32 vertices."""
    w, d, h = size
    cx, cy = w - radius, d - radius
    sides = [((0.0, 0.0), (w, 0.0), 7), ((w, 0.0), (w, cy), 5), ((cx, d), (0.0, d), 6), ((0.0, d), (0.0, 0.0), 8)]
    patches = []
    for (x0, y0), (x1, y1), n in sides:
        s, z = np.meshgrid(np.linspace(0.0, 1.0, n + 1), np.linspace(0.0, h, 4), indexing="ij")
        pts = np.stack([x0 + s * (x1 - x0), y0 + s * (y1 - y0), z], -1).reshape(-1, 3)
        out = np.array([y1 - y0, x0 - x1, 0.0])
        patches.append((pts, oriented(pts, _grid_faces(n, 3, False), lambda c, out=out: np.tile(out, (len(c), 1)))))
    t, z = np.meshgrid(np.linspace(0.0, np.pi / 2, fillet_chords + 1), np.linspace(0.0, h, 5), indexing="ij")
    pts = np.stack([cx + radius * np.cos(t), cy + radius * np.sin(t), z], -1).reshape(-1, 3)
    patches.append((pts, oriented(pts, _grid_faces(fillet_chords, 4, False),
                                   lambda c: np.c_[c[:, 0] - cx, c[:, 1] - cy, np.zeros(len(c))])))
    for z, arc, straight, up in ((0.0, arc_chords[0], 9, -1.0), (h, arc_chords[1], 11, 1.0)):
        a = np.linspace(0.0, np.pi / 2, arc + 1)
        outline = [np.linspace([0.0, 0.0], [w, 0.0], straight, endpoint=False),
                   np.linspace([w, 0.0], [w, cy], straight, endpoint=False),
                   np.c_[cx + radius * np.cos(a), cy + radius * np.sin(a)][:-1],
                   np.linspace([cx, d], [0.0, d], straight, endpoint=False),
                   np.linspace([0.0, d], [0.0, 0.0], straight, endpoint=False)]
        ring = np.vstack(outline)
        n = len(ring)
        pts = np.vstack([np.c_[ring, np.full(n, z)], [[w / 2, d / 2, z]]])
        j = np.arange(n)
        fan = np.stack([np.full(n, n), j, (j + 1) % n], -1)
        patches.append((pts, oriented(pts, fan, lambda c, up=up: np.tile([0.0, 0.0, up], (len(c), 1)))))
    vertices, faces, _ = assemble(patches)
    rng = np.random.default_rng(seed)
    step = rng.normal(size=vertices.shape)
    step *= (rng.uniform(0.3, 1.0, len(vertices)) * jitter / np.linalg.norm(step, axis=1))[:, None]
    return (vertices + step).astype(np.float32).astype(np.float64), faces


def filleted_block_volume(size: tuple[float, float, float] = (40.0, 40.0, 20.0), radius: float = 10.0) -> float:
    """The volume of ``filleted_block``'s true solid."""
    w, d, h = size
    return (w * d - (1 - np.pi / 4) * radius**2) * h
