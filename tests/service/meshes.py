"""Test meshes, made here (numpy only): binary/ASCII STL, OBJ and 3MF bytes."""

from __future__ import annotations

import io
import struct
import zipfile

import numpy as np

CUBE_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                          [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64)
# Outward-oriented, two triangles per side: -z, +z, -y, +x, +y, -x.
CUBE_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int64)


def stl_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary STL of ``vertices (n,3)``, ``faces (m,3)`` (normals from the winding)."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    records = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    records["n"] = normals
    records["v"] = tri
    return b"printprep test mesh".ljust(80, b" ") + struct.pack("<I", len(tri)) + records.tobytes()


def cube(size: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    return CUBE_VERTICES * size, CUBE_FACES.copy()


def cube_stl(size: float = 10.0) -> bytes:
    return stl_bytes(*cube(size))


def cube_missing_face_stl(size: float = 10.0) -> bytes:
    """A cube with its +z side removed: one hole bounded by 4 vertices."""
    v, f = cube(size)
    return stl_bytes(v, f[[0, 1, *range(4, 12)]])


def cracked_cube(size: float = 20.0, n: int = 6, jitter: float = 0.02, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A cube whose 6 sides are tessellated separately (n×n grid each), as CAD exporters do:
    every shared edge exists twice, its points jittered by up to ``jitter`` mm on each side,
    so the sides are 6 open components separated by 12 thin cracks. 12·n² triangles."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, size, n + 1)
    uu, vv = np.meshgrid(t, t, indexing="ij")
    grid = np.stack([uu.ravel(), vv.ravel()], axis=1)
    on_edge = ((grid == 0) | (grid == size)).any(axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    quad_faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    vertices, faces = [], []
    # (axis held fixed, its value, u axis, v axis, flip winding)
    for axis, value, ua, va in [(2, 0, 1, 0), (2, size, 0, 1), (1, 0, 0, 2), (1, size, 2, 0), (0, 0, 2, 1),
                                (0, size, 1, 2)]:
        pts = np.zeros((len(grid), 3))
        pts[:, ua], pts[:, va], pts[:, axis] = grid[:, 0], grid[:, 1], value
        pts[on_edge] += rng.uniform(-jitter, jitter, size=(int(on_edge.sum()), 3))
        faces.append(quad_faces + sum(len(p) for p in vertices))
        vertices.append(pts)
    return np.concatenate(vertices), np.concatenate(faces)


def cracked_cube_stl(**kw) -> bytes:
    return stl_bytes(*cracked_cube(**kw))


def uv_sphere(n_around: int, n_rings: int, radius: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """A watertight, outward UV sphere: 2·n_around·(n_rings − 1) triangles (pole fans included)."""
    theta = np.linspace(0, np.pi, n_rings + 1)[1:-1]  # ring latitudes, poles excluded
    phi = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    v = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]]) * radius
    k = np.arange(n_around)
    k1 = (k + 1) % n_around
    south = len(v) - 1
    faces = [np.stack([np.zeros_like(k), 1 + k, 1 + k1], 1)]
    for r in range(n_rings - 2):
        a, b = 1 + r * n_around + k, 1 + r * n_around + k1
        c, d = a + n_around, b + n_around
        faces += [np.stack([a, c, d], 1), np.stack([a, d, b], 1)]
    last = 1 + (n_rings - 2) * n_around
    faces.append(np.stack([last + k, np.full_like(k, south), last + k1], 1))
    return v, np.concatenate(faces).astype(np.int64)


def sphere_stl_of_size(target_bytes: int) -> bytes:
    """A watertight UV-sphere binary STL of about ``target_bytes`` (within 1 %)."""
    triangles = max((target_bytes - 84) // 50, 200)
    n_around = max(int((triangles / 2) ** 0.5 * 1.4), 8)
    n_rings = max(int(round(triangles / (2 * n_around))) + 1, 3)
    return stl_bytes(*uv_sphere(n_around, n_rings))


def ascii_stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    out = ["solid test"]
    for tri in np.asarray(vertices)[np.asarray(faces)]:
        out.append(" facet normal 0 0 0\n  outer loop")
        out += [f"   vertex {x:.6f} {y:.6f} {z:.6f}" for x, y, z in tri]
        out.append("  endloop\n endfacet")
    out.append("endsolid test\n")
    return "\n".join(out).encode()


def obj_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    lines = ["# test"] + [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return ("\n".join(lines) + "\n").encode()


def threemf_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    vs = "".join(f'<vertex x="{x}" y="{y}" z="{z}"/>' for x, y, z in vertices)
    ts = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in faces)
    model = ('<?xml version="1.0" encoding="UTF-8"?><model unit="millimeter" '
             'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02"><resources>'
             f'<object id="1" type="model"><mesh><vertices>{vs}</vertices><triangles>{ts}</triangles></mesh>'
             '</object></resources><build><item objectid="1"/></build></model>')
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("[Content_Types].xml", '<?xml version="1.0" encoding="UTF-8"?><Types xmlns="http://schemas.'
                    'openxmlformats.org/package/2006/content-types"><Default Extension="model" ContentType='
                    '"application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>')
        zf.writestr("_rels/.rels", '<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.'
                    'openxmlformats.org/package/2006/relationships"><Relationship Target="/3D/3dmodel.model" '
                    'Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
        zf.writestr("3D/3dmodel.model", model)
    return buf.getvalue()
