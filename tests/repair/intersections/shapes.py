"""Test solids built in code (the paper gives no coordinates for its figures)."""

from __future__ import annotations

import numpy as np

from tests import meshes

Mesh = tuple[np.ndarray, np.ndarray]

PHI = (1 + 5 ** 0.5) / 2


def box(lo: tuple[float, float, float] = (0, 0, 0), hi: tuple[float, float, float] = (1, 1, 1)) -> Mesh:
    """Axis-aligned box, 12 outward triangles."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], np.int64)
    return v, f


def rotation(axis: np.ndarray, degrees: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    t = np.radians(degrees)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def moved(mesh: Mesh, rot: np.ndarray | None = None, shift: tuple[float, float, float] = (0, 0, 0),
          centre: np.ndarray | None = None) -> Mesh:
    v, f = mesh
    c = v.mean(axis=0) if centre is None else centre
    r = np.eye(3) if rot is None else rot
    return (v - c) @ r.T + c + np.asarray(shift, float), f.copy()


def tetrahedron(v: np.ndarray) -> Mesh:
    """Tetrahedron on four points, wound outward."""
    f = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], np.int64)
    t = v[f]
    vol = np.einsum("ij,ij->i", t[:, 0] - v.mean(axis=0), np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))
    f[vol < 0] = f[vol < 0][:, ::-1]
    return np.asarray(v, float), f


def five_tetrahedra() -> list[Mesh]:
    """The compound of five tetrahedra inscribed in a regular dodecahedron (Fig. 22): a cube's
    alternate corners, turned by multiples of 72° about an axis through two opposite face centres."""
    base = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    axis = np.array([0.0, PHI, 1.0])  # a face centre of dodecahedron_vertices()
    return [tetrahedron(base @ rotation(axis, 72.0 * k).T) for k in range(5)]


def dodecahedron_vertices() -> np.ndarray:
    pts = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    for a in (-1, 1):
        for b in (-1, 1):
            pts += [(0, a / PHI, b * PHI), (a / PHI, b * PHI, 0), (a * PHI, 0, b / PHI)]
    return np.array(pts, float)


def uv_sphere(radius: float = 1.0, centre: tuple[float, float, float] = (0, 0, 0), n: int = 16) -> Mesh:
    """A closed latitude-longitude sphere (poles single vertices): tests.meshes.uv_sphere, moved to ``centre``."""
    v, f = meshes.uv_sphere(n_around=2 * n, n_rings=n, radius=radius)
    return v + np.asarray(centre, float), f


def eight_cubes(offset: tuple[float, float, float]) -> Mesh:
    """Eight disjoint cubes (edge 1, gaps 0.5) in a 2x2x2 block, as one mesh (Fig. 21's objects)."""
    vs, fs = [], []
    for i in range(2):
        for j in range(2):
            for k in range(2):
                lo = np.array([1.5 * i, 1.5 * j, 1.5 * k]) + offset
                v, f = box(tuple(lo), tuple(lo + 1))
                fs.append(f + 8 * len(vs))
                vs.append(v)
    return np.vstack(vs), np.vstack(fs)


def join(*meshes: Mesh) -> Mesh:
    vs, fs, off = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.vstack(vs), np.vstack(fs)
    return np.vstack(vs), np.vstack(fs)


def slotted_block(size: float = 10.0) -> Mesh:
    """A U of two arms touching face to face: the block [0, 2] x [0, 1] x [0, 2] (times size) with a
    slot of no width at x = 1 from z = 1 up. One closed shell, 36 outward triangles: the slot's two
    walls lie back to back, and its top corners are there twice, one copy per arm."""
    points: list[tuple[float, float, float]] = []
    index: dict[tuple[float, float, float, str], int] = {}

    def p(x: float, y: float, z: float, arm: str = "") -> int:
        key = (x, y, z, arm)
        if key not in index:
            index[key] = len(points)
            points.append((x, y, z))
        return index[key]

    quads = [(p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(1, 0, 0)), (p(1, 0, 0), p(1, 1, 0), p(2, 1, 0), p(2, 0, 0))]
    for z0, z1 in ((0, 1), (1, 2)):
        quads += [(p(0, 0, z0), p(0, 0, z1), p(0, 1, z1), p(0, 1, z0)),
                  (p(2, 0, z0), p(2, 1, z0), p(2, 1, z1), p(2, 0, z1))]
    quads += [(p(0, 0, 2), p(1, 0, 2, "L"), p(1, 1, 2, "L"), p(0, 1, 2)),
              (p(1, 0, 2, "R"), p(2, 0, 2), p(2, 1, 2), p(1, 1, 2, "R")),
              (p(1, 0, 1), p(1, 1, 1), p(1, 1, 2, "L"), p(1, 0, 2, "L")),  # the left arm's wall, facing +x
              (p(1, 0, 1), p(1, 0, 2, "R"), p(1, 1, 2, "R"), p(1, 1, 1))]  # the right arm's, facing -x
    for y in (0, 1):
        cells = [(p(0, y, 0), p(1, y, 0), p(1, y, 1), p(0, y, 1)), (p(1, y, 0), p(2, y, 0), p(2, y, 1), p(1, y, 1)),
                 (p(0, y, 1), p(1, y, 1), p(1, y, 2, "L"), p(0, y, 2)),
                 (p(1, y, 1), p(2, y, 1), p(2, y, 2), p(1, y, 2, "R"))]
        quads += [q[::-1] if y else q for q in cells]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return size * np.array(points, float), np.array(tris, np.int64)
