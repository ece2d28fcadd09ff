"""Meshes built in code for the repair and service tests (numpy only), and their file bytes.

Solids: ``cube``, ``uv_sphere``, ``open_cylinder_cup``. Broken on purpose: ``cracked_cube``
(six separately tessellated, jittered sides), ``octant_cube``, ``perforated_sphere``,
``sphere_without_cap``, ``flat_sheet``, ``triangle_soup``. Encoders: ``stl_bytes``,
``ascii_stl``, ``obj_bytes``, ``threemf_bytes`` and the ``*_stl`` shortcuts.
"""

from __future__ import annotations

import io
import struct
import zipfile

import numpy as np

# ---------------------------------------------------------------- solids

CUBE_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                          [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64)
# Outward-oriented, two triangles per side: -z, +z, -y, +x, +y, -x.
CUBE_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int64)


def cube(size: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """The closed outward cube [0, size]³: 8 vertices, 12 faces."""
    return CUBE_VERTICES * size, CUBE_FACES.copy()


def uv_sphere(n_around: int = 48, n_rings: int = 24, radius: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """A watertight, outward UV sphere: poles 0 and last, n_rings - 1 rings of n_around vertices;
    2·n_around·(n_rings − 1) triangles (pole fans included)."""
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


def open_cylinder_cup(radius: float = 10.0, height: float = 20.0, n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder closed at the bottom and open at the top: bounds a region once the top is filled."""
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])
    bottom = np.column_stack([ring, np.zeros(n)])
    top = np.column_stack([ring, np.full(n, height)])
    vertices = np.vstack([bottom, top, [[0, 0, 0]]])
    j = np.arange(n)
    jn = (j + 1) % n
    side = np.vstack([np.column_stack([j, jn, n + jn]), np.column_stack([j, n + jn, n + j])])
    cap = np.column_stack([np.full(n, 2 * n), jn, j])
    return vertices, np.vstack([side, cap]).astype(np.int64)


# ---------------------------------------------------------------- broken on purpose

# (origin corner, u axis, v axis) of the six cube sides; u × v is the outward normal
CUBE_SIDES = [
    ((0, 0, 0), (0, 1, 0), (1, 0, 0)),  # z = 0, normal -z
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),  # z = 1, normal +z
    ((0, 0, 0), (1, 0, 0), (0, 0, 1)),  # y = 0, normal -y
    ((0, 1, 0), (0, 0, 1), (1, 0, 0)),  # y = 1, normal +y
    ((0, 0, 0), (0, 0, 1), (0, 1, 0)),  # x = 0, normal -x
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),  # x = 1, normal +x
]


def grid_patch(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit-square grid: params (k,2) in [0,1]², faces (m,3) counter-clockwise, boundary mask (k,)."""
    a, b = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    params = np.column_stack([a.ravel(), b.ravel()])
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    p00, p10, p01, p11 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    faces = np.vstack([np.column_stack([p00, p10, p11]), np.column_stack([p00, p11, p01])])
    boundary = (params[:, 0] == 0) | (params[:, 0] == 1) | (params[:, 1] == 0) | (params[:, 1] == 1)
    return params, faces.astype(np.int64), boundary


def cracked_cube(
    size: float = 20.0, counts: tuple[int, ...] = (5, 6, 7, 5, 6, 8), gap: float = 0.05, seed: int = 0,
    flip: tuple[int, ...] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """A cube whose six faces were tessellated separately: different point counts per side,
    each patch pulled inward by gap/2 and its border jittered, so no vertex is shared."""
    rng = np.random.default_rng(seed)
    vertices, faces, offset = [], [], 0
    for i, (origin, u, v) in enumerate(CUBE_SIDES):
        n = counts[i % len(counts)]
        params, f, boundary = grid_patch(n, n)
        inset = 0.5 * gap / size
        params = inset + params * (1 - 2 * inset)
        jitter = rng.uniform(-0.25, 0.25, size=params.shape) * gap / size
        params = np.where(boundary[:, None], params + jitter * _along_border(params), params)
        pts = np.asarray(origin) + params[:, :1] * np.asarray(u) + params[:, 1:] * np.asarray(v)
        vertices.append(pts * size)
        faces.append((f[:, ::-1] if i in flip else f) + offset)
        offset += len(pts)
    return np.vstack(vertices).astype(np.float32).astype(np.float64), np.vstack(faces)


def _along_border(params: np.ndarray) -> np.ndarray:
    """Jitter only along the border direction so the crack width stays bounded."""
    on_u = (np.isclose(params[:, 0], params[:, 0].min()) | np.isclose(params[:, 0], params[:, 0].max()))
    mask = np.ones_like(params)
    mask[on_u, 0] = 0.0
    mask[~on_u, 1] = 0.0
    return mask


def perforated_sphere(radius: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere with the triangle fans at both poles deleted (the paper's Fig. 6)."""
    v, f = uv_sphere(radius=radius)
    south = len(v) - 1
    keep = ~np.any((f == 0) | (f == south), axis=1)
    return v, f[keep]


def sphere_without_cap(n_around: int, n_rings: int, z_cut: float = np.cos(np.pi / 4)) -> tuple[np.ndarray, np.ndarray]:
    """The unit ``uv_sphere`` without the faces above ``z_cut``: one round hole at the top."""
    v, f = uv_sphere(n_around, n_rings, radius=1.0)
    keep = v[f][:, :, 2].max(axis=1) <= z_cut + 1e-9
    return v, f[keep]


def flat_sheet(n: int = 10, size: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """A flat open square sheet: bounds no volume, must be refused."""
    params, faces, _ = grid_patch(n, n)
    return np.column_stack([params * size, np.zeros(len(params))]), faces


def triangle_soup(count: int = 50, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Unrelated loose triangles: bound no volume, must be refused."""
    rng = np.random.default_rng(seed)
    vertices = rng.uniform(0, 50, size=(3 * count, 3))
    return vertices, np.arange(3 * count, dtype=np.int64).reshape(count, 3)


def octant_cube(size: float = 20.0, n: int = 8, gap: float = 0.04, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A cube surface broken into eight non-planar components (one per octant), as in the
    paper's Fig. 5: each octant's faces get their own vertices, border vertices jittered."""
    rng = np.random.default_rng(seed)
    vertices, faces = [], []
    for origin, u, v in CUBE_SIDES:
        params, f, _ = grid_patch(n, n)
        pts = (np.asarray(origin) + params[:, :1] * np.asarray(u) + params[:, 1:] * np.asarray(v)) * size
        vertices.append(pts)
        faces.append(f + sum(len(x) for x in vertices[:-1]))
    v_all, f_all = np.vstack(vertices), np.vstack(faces)
    # weld the per-face grids into one closed cube surface first
    _, first, inverse = np.unique(np.round(v_all, 9), axis=0, return_index=True, return_inverse=True)
    v_cube, f_cube = v_all[first], inverse.ravel()[f_all]
    centroid = v_cube[f_cube].mean(axis=1) - size / 2
    octant = (centroid[:, 0] > 0) * 4 + (centroid[:, 1] > 0) * 2 + (centroid[:, 2] > 0)
    out_v, out_f, offset = [], [], 0
    for o in range(8):
        fo = f_cube[octant == o]
        used, local = np.unique(fo, return_inverse=True)
        pts = v_cube[used].copy()
        # a vertex on the octant's border has fewer incident faces than an interior one (6)
        edge = np.sort(np.stack([local.reshape(-1, 3), np.roll(local.reshape(-1, 3), -1, axis=1)], 2).reshape(-1, 2), 1)
        uniq, cnt = np.unique(edge, axis=0, return_counts=True)
        on_border = np.zeros(len(used), bool)
        on_border[uniq[cnt == 1].ravel()] = True
        pts[on_border] += rng.normal(scale=gap / 3, size=(int(on_border.sum()), 3))
        out_v.append(pts)
        out_f.append(local.reshape(-1, 3) + offset)
        offset += len(pts)
    return np.vstack(out_v).astype(np.float32).astype(np.float64), np.vstack(out_f).astype(np.int64)


# ---------------------------------------------------------------- file bytes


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


def cube_stl(size: float = 10.0) -> bytes:
    return stl_bytes(*cube(size))


def cube_missing_face_stl(size: float = 10.0) -> bytes:
    """A cube with its +z side removed: one hole bounded by 4 vertices."""
    v, f = cube(size)
    return stl_bytes(v, f[[0, 1, *range(4, 12)]])


def cracked_cube_stl(**kw) -> bytes:
    return stl_bytes(*cracked_cube(**kw))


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
