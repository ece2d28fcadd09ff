"""Hand-made broken meshes for the pipeline tests, built in code (the papers' figures are not in the text)."""

from __future__ import annotations

import numpy as np

# (origin corner, u axis, v axis) of the six cube faces; u × v is the outward normal
CUBE_FACES = [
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
    for i, (origin, u, v) in enumerate(CUBE_FACES):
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


def uv_sphere(radius: float = 10.0, n_lat: int = 24, n_lon: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere with pole vertices, outward."""
    theta = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.column_stack([np.sin(t.ravel()) * np.cos(p.ravel()), np.sin(t.ravel()) * np.sin(p.ravel()),
                            np.cos(t.ravel())])
    vertices = np.vstack([[0, 0, 1], ring, [0, 0, -1]]) * radius
    faces = []
    south = len(vertices) - 1
    for j in range(n_lon):
        jn = (j + 1) % n_lon
        faces.append([0, 1 + j, 1 + jn])
        for i in range(n_lat - 2):
            a, b = 1 + i * n_lon + j, 1 + i * n_lon + jn
            c, d = a + n_lon, b + n_lon
            faces += [[a, c, d], [a, d, b]]
        base = 1 + (n_lat - 2) * n_lon
        faces.append([base + j, south, base + jn])
    return vertices, np.asarray(faces, dtype=np.int64)


def perforated_sphere(radius: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere with the triangle fans at both poles deleted (the paper's Fig. 6)."""
    v, f = uv_sphere(radius)
    south = len(v) - 1
    keep = ~np.any((f == 0) | (f == south), axis=1)
    return v, f[keep]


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
    for origin, u, v in CUBE_FACES:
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
