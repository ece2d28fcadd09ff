"""Generated benchmark meshes: a clean torus grid and a torus cracked into independent patches.

Files are written as binary STL into a cache directory (``$PRINTPREP_BENCH_CACHE`` or
``<tmp>/printprep-bench``) and reused on later runs; nothing here goes into git.

- ``clean_torus(nu, nv)``: a closed, outward torus from an ``nu x nv`` quad grid,
  ``2 * nu * nv`` triangles, every vertex shared (watertight after an exact weld).
- ``cracked_torus(nu, nv, cuts_u, cuts_v)``: the same grid split along ``cuts_u`` lines of
  constant u and ``cuts_v`` lines of constant v into patches that each own their boundary
  vertices (as a CAD exporter tessellates face by face); every copy of a boundary vertex is
  jittered by up to ``jitter`` mm, so each cut is a crack of 0 – 2·jitter width on both sides.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

#: Clean torus: major radius 40 mm, tube radius 15 mm -> a 110 x 110 x 30 mm part.
CLEAN_MAJOR, CLEAN_MINOR = 40.0, 15.0
#: Cracked torus: 20 / 7.5 mm (55 x 55 x 15 mm); a 1250 x 470 grid then has ~0.1 mm edges
#: along the tube centre line, so border vertices ~ border arc length / 0.1 mm (§5.1's s).
CRACK_MAJOR, CRACK_MINOR = 20.0, 7.5
CRACK_NU, CRACK_NV = 1250, 470


def cache_dir() -> Path:
    """Where generated meshes live: ``$PRINTPREP_BENCH_CACHE`` or ``<tmp>/printprep-bench``."""
    path = Path(os.environ.get("PRINTPREP_BENCH_CACHE") or Path(tempfile.gettempdir()) / "printprep-bench")
    path.mkdir(parents=True, exist_ok=True)
    return path


def torus_grid(nu: int, nv: int, major: float, minor: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed torus over an ``nu x nv`` periodic grid, faces wound outward.

    Returns ``vertices (nu*nv, 3) float64`` (vertex ``i*nv + j`` at angles u_i, v_j) and
    ``faces (2*nu*nv, 3) int64``.
    """
    u = np.arange(nu) * (2 * np.pi / nu)
    v = np.arange(nv) * (2 * np.pi / nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    vertices = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(vv)], axis=-1).reshape(-1, 3)
    faces = _grid_faces(np.arange(nu * nv).reshape(nu, nv), periodic=True)
    return vertices, faces


def _grid_faces(index: np.ndarray, *, periodic: bool) -> np.ndarray:
    """Two triangles per grid cell of the vertex-index grid ``index (a, b)``; outward on the torus."""
    if periodic:
        index = np.concatenate([index, index[:1]], axis=0)
        index = np.concatenate([index, index[:, :1]], axis=1)
    p00, p10 = index[:-1, :-1], index[1:, :-1]
    p01, p11 = index[:-1, 1:], index[1:, 1:]
    tri_a = np.stack([p00, p10, p11], axis=-1).reshape(-1, 3)
    tri_b = np.stack([p00, p11, p01], axis=-1).reshape(-1, 3)
    return np.concatenate([tri_a, tri_b]).astype(np.int64)


def cracked_torus_grid(
    nu: int, nv: int, cuts_u: int, cuts_v: int, *, major: float, minor: float, jitter: float, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Torus split into ``cuts_u x cuts_v`` patches, each with its own jittered boundary vertices.

    Returns ``vertices (n, 3) float64`` and ``faces (2*nu*nv, 3) int64``; the patches are
    disjoint, so every cut is a pair of borders (one per side) with a crack between them.
    """
    base, _ = torus_grid(nu, nv, major, minor)
    grid = base.reshape(nu, nv, 3)
    rng = np.random.default_rng(seed)
    u_edges = np.linspace(0, nu, cuts_u + 1).round().astype(int)
    v_edges = np.linspace(0, nv, cuts_v + 1).round().astype(int)
    blocks_v, blocks_f, offset = [], [], 0
    for a, b in zip(u_edges[:-1], u_edges[1:], strict=True):
        iu = np.arange(a, b + 1) % nu
        for c, d in zip(v_edges[:-1], v_edges[1:], strict=True):
            iv = np.arange(c, d + 1) % nv
            patch = grid[iu][:, iv].copy()
            rim = np.ones(patch.shape[:2], dtype=bool)
            rim[1:-1, 1:-1] = False
            step = rng.normal(size=(int(rim.sum()), 3))
            step *= (jitter * rng.random(len(step)) ** (1 / 3) / np.linalg.norm(step, axis=1))[:, None]
            patch[rim] += step
            index = offset + np.arange(patch.shape[0] * patch.shape[1]).reshape(patch.shape[:2])
            blocks_v.append(patch.reshape(-1, 3))
            blocks_f.append(_grid_faces(index, periodic=False))
            offset += len(blocks_v[-1])
    return np.concatenate(blocks_v), np.concatenate(blocks_f)


def write_stl(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Binary STL (float32, unit facet normals), written atomically."""
    tri = vertices[faces].astype(np.float32)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    record = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    record["n"], record["v"] = normal, tri
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as fh:
        fh.write(b"printprep bench mesh".ljust(80, b" "))
        fh.write(np.uint32(len(faces)).tobytes())
        fh.write(record.tobytes())
    tmp.replace(path)


@dataclass(frozen=True)
class MeshFile:
    path: Path
    triangles: int
    vertices: int
    border_vertices: int = 0
    border_length_mm: float = 0.0
    note: str = ""


def _cached(name: str, build) -> MeshFile:
    path = cache_dir() / f"{name}.stl"
    meta = path.with_suffix(".json")
    if path.exists() and meta.exists():
        info = json.loads(meta.read_text())
        info["path"] = Path(info["path"])
        return MeshFile(**info)
    vertices, faces, extra = build()
    write_stl(path, vertices, faces)
    info = MeshFile(path=path, triangles=len(faces), vertices=len(vertices), **extra)
    meta.write_text(json.dumps({**asdict(info), "path": str(path)}))
    return info


def clean_torus(nu: int, nv: int) -> MeshFile:
    """The clean ``nu x nv`` torus (``2*nu*nv`` triangles) as a cached binary STL."""

    def build():
        vertices, faces = torus_grid(nu, nv, CLEAN_MAJOR, CLEAN_MINOR)
        return vertices, faces, {"note": f"torus R={CLEAN_MAJOR:g} r={CLEAN_MINOR:g} mm, {nu}x{nv} grid"}

    return _cached(f"torus-clean-{nu}x{nv}", build)


def clean_torus_triangles(triangles: int) -> MeshFile:
    """A clean torus with about ``triangles`` triangles (grid aspect 2:1)."""
    nv = max(3, round(np.sqrt(triangles / 4)))
    return clean_torus(2 * nv, nv)


def cracked_torus(cuts_u: int, cuts_v: int, *, nu: int = CRACK_NU, nv: int = CRACK_NV,
                  jitter: float = 0.02) -> MeshFile:
    """The cracked torus (cached binary STL); border vertices ~ ``2*(cuts_u*nv + cuts_v*nu)``."""

    def build():
        vertices, faces = cracked_torus_grid(nu, nv, cuts_u, cuts_v, major=CRACK_MAJOR, minor=CRACK_MINOR,
                                             jitter=jitter)
        border_vertices, border_length = _border_stats(vertices, faces)
        note = (f"torus R={CRACK_MAJOR:g} r={CRACK_MINOR:g} mm, {nu}x{nv} grid, "
                f"{cuts_u}x{cuts_v} patches, jitter {jitter:g} mm")
        return vertices, faces, {"border_vertices": border_vertices, "border_length_mm": border_length,
                                 "note": note}

    return _cached(f"torus-cracked-{nu}x{nv}-{cuts_u}x{cuts_v}-j{jitter:g}", build)


def cracked_torus_border_points(border_points: int, *, nu: int = CRACK_NU, nv: int = CRACK_NV) -> MeshFile:
    """A cracked torus with about ``border_points`` border vertices, split evenly between the
    cuts of constant u (``2*nv`` border vertices each) and of constant v (``2*nu`` each)."""

    def cost(cu: int, cv: int) -> float:
        made = 2 * (cu * nv + cv * nu)
        return abs(made - border_points) / border_points + 0.1 * abs(cu * nv - cv * nu) / border_points

    cuts = [(cu, max(1, round((border_points / 2 - cu * nv) / nu)))
            for cu in range(1, max(2, border_points // (2 * nv) + 1))]
    cuts_u, cuts_v = min(cuts, key=lambda c: cost(*c))
    return cracked_torus(cuts_u, cuts_v, nu=nu, nv=nv)


def clean_mesh(quick: bool = False) -> MeshFile:
    """The speed benchmark's clean input: 1M triangles (125k with ``quick``)."""
    return clean_torus_triangles(125_000 if quick else 1_000_000)


def cracked_mesh(quick: bool = False) -> MeshFile:
    """The speed benchmark's cracked input: ~100k border points (12.5k on a 4x smaller grid with ``quick``)."""
    if quick:
        return cracked_torus_border_points(12_500, nu=CRACK_NU // 2, nv=CRACK_NV // 2)
    return cracked_torus_border_points(100_000)


def trimesh_torus() -> MeshFile:
    """The issue's torus: ``trimesh.creation.torus(major_radius=40, minor_radius=10,
    major_sections=1000, minor_sections=500)``, 1,000,000 triangles (admesh has no slow path
    on it, unlike on ``clean_torus``'s grid)."""

    def build():
        import trimesh

        mesh = trimesh.creation.torus(major_radius=40, minor_radius=10, major_sections=1000, minor_sections=500)
        return (np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64),
                {"note": "trimesh.creation.torus(40, 10, 1000, 500)"})

    return _cached("torus-trimesh-1000x500", build)


def subdivided_part(name: str = "chair_seat", triangles: int = 1_000_000) -> MeshFile:
    """A corpus CAD part (its closed ``truth.stl``) split 1 → 4 by edge midpoints, then 1 → 3
    at the centroids, to about ``triangles`` (chair_seat: 5,978 → 1,147,776): long thin CAD
    triangles, vertices of high valence, a closed solid."""
    source = Path(__file__).resolve().parents[2] / "shared" / "corpus" / "cad" / name / "truth.stl"

    def build():
        vertices, faces = read_stl_binary(source)
        vertices, inverse = np.unique(vertices, axis=0, return_inverse=True)
        faces = inverse.reshape(-1)[faces]
        while 12 * len(faces) <= 1.3 * triangles:  # a 1 -> 4 split, and the 1 -> 3 below, still near it
            vertices, faces = _subdivide(vertices, faces)
        if 3 * len(faces) <= 1.3 * triangles:  # then 1 -> 3 at the centroids, to come near the count
            centre = len(vertices) + np.arange(len(faces))
            vertices = np.concatenate([vertices, vertices[faces].mean(axis=1)])
            a, b, c = faces.T
            faces = np.concatenate([np.stack(t, 1) for t in ((a, b, centre), (b, c, centre), (c, a, centre))])
        return vertices, faces, {"note": f"corpus cad/{name} truth.stl subdivided 1->4, then 1->3"}

    return _cached(f"part-{name}-{triangles}", build)


def _subdivide(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each triangle into four at its edge midpoints (shared midpoints: stays closed)."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    mid = len(vertices) + inverse.reshape(-1, 3)  # (m, 3): midpoint of edge 01, 12, 20
    vertices = np.concatenate([vertices, 0.5 * (vertices[unique[:, 0]] + vertices[unique[:, 1]])])
    a, b, c = faces.T
    ab, bc, ca = mid.T
    faces = np.concatenate([np.stack(t, 1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return vertices, faces.astype(np.int64)


def noisy_icosphere(subdivisions: int = 8, radius: float = 50.0, noise: float = 0.02, seed: int = 0) -> MeshFile:
    """A scan-like closed surface: ``trimesh.creation.icosphere(subdivisions)`` (8: 1,310,720
    faces, edges ~0.25 mm at 50 mm) with every vertex moved radially by N(0, ``noise``) mm."""

    def build():
        import trimesh

        mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        scale = 1.0 + np.random.default_rng(seed).normal(0.0, noise / radius, len(vertices))
        return vertices * scale[:, None], np.asarray(mesh.faces, dtype=np.int64), {
            "note": f"icosphere({subdivisions}) r={radius:g} mm, radial noise {noise:g} mm"}

    return _cached(f"icosphere-noisy-{subdivisions}-{noise:g}", build)


def clean_inputs(quick: bool = False) -> list[tuple[str, MeshFile]]:
    """The clean inputs of the speed table: (label, mesh), about 1M triangles each."""
    if quick:
        return [("bench torus 250x250", clean_mesh(True))]
    return [("bench torus 1000x500", clean_mesh()), ("trimesh torus 1000x500", trimesh_torus()),
            ("cad part subdivided", subdivided_part()), ("noisy icosphere", noisy_icosphere())]


def _edge_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directed edges ``(3m, 2)``, and for each its undirected edge's use count ``(3m,)``; plus unique counts."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    n = int(faces.max()) + 1
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return edges, counts[inverse], counts


def _border_stats(vertices: np.ndarray, faces: np.ndarray) -> tuple[int, float]:
    """Vertices on border edges (edges used by one face) and the total border length, mm."""
    edges, uses, _ = _edge_counts(faces)
    border = edges[uses == 1]
    length = float(np.linalg.norm(vertices[border[:, 0]] - vertices[border[:, 1]], axis=1).sum())
    return int(len(np.unique(border))), length


def read_stl_binary(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Binary STL -> exactly welded ``vertices (n, 3) float64``, ``faces (m, 3) int64`` (bench checks only)."""
    data = np.fromfile(path, dtype=np.uint8)
    count = int(data[80:84].view("<u4")[0])
    record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    tri = np.ascontiguousarray(data[84:84 + count * 50].view(record)["v"].reshape(-1, 3))
    bits = (tri + np.float32(0)).view(np.uint32)  # + 0 folds -0.0 into 0.0
    order = np.lexsort(bits.T[::-1])
    new = np.ones(len(order), dtype=bool)
    new[1:] = (bits[order[1:]] != bits[order[:-1]]).any(axis=1)
    inverse = np.empty(len(order), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return tri[order[new]].astype(np.float64), inverse.reshape(-1, 3)


def boundary_edges(path: Path) -> int:
    """Edges of the (exactly welded) STL at ``path`` not shared by exactly two faces; 0 = closed."""
    _, faces = read_stl_binary(path)
    if len(faces) == 0:
        return 0
    _, _, counts = _edge_counts(faces)
    return int((counts != 2).sum())
