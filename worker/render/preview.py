"""Pictures of a repair, drawn on the CPU with numpy (no GPU, no display, no imaging library).

``render_preview`` gives the PNG a finished job links as ``preview``: the input on the left,
the result on the right, one orthographic camera for both (from the front-right, above, Z up),
the result's added faces coloured by kind (``kinds.KIND_COLOURS``) on a neutral grey, on a
transparent background. Added faces hidden behind the surface still show, blended in as if
seen through it, and slivers (a stitch across a thin crack) as lines at least a pixel wide:
a repair always leaves a coloured mark, and a mesh nothing was added to none.
``render_view`` draws one panel (the result alone is the 3MF thumbnail's picture).

Each panel is drawn at twice its size and averaged down (anti-aliasing); flat shading from a
light above-left of the camera, two-sided (an inside-out input looks like itself, not black);
creases, silhouettes and depth steps darkened. Meshes of more than ``MAX_FACES`` faces are
first decimated by vertex clustering on a grid finer than a pixel (Rossignac & Borrel),
which a picture this size cannot tell from the original.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinds import FACE_KINDS, KIND_COLOURS, ORIGINAL
from .png import encode_png
from .raster import Raster, rasterize

SUPERSAMPLE = 2
MAX_FACES = 200_000  # above this, decimate first (the corpus tops out near 60 000)
PANEL = 256  # pixels, square, per panel
_MARGIN = 0.06  # of the panel, on each side
_AMBIENT, _DIFFUSE = 0.3, 0.7
_LIGHT = np.array([-0.45, -0.6, -0.66])  # towards the light, camera space (right, down, forward)
_CREASE_COS = np.cos(np.radians(35))
_EDGE_SHADE = 0.55  # creases and silhouettes: this much of the face's brightness
_XRAY = 0.45  # a hidden added face: this much of its colour over what hides it
_THIN_PX = 4.0  # added faces less high than this (supersampled pixels) are outlined too: slivers
_EDGE_SAMPLES = 300_000  # points along those outlines, at most
_PALETTE = np.array([KIND_COLOURS[k] for k in FACE_KINDS], dtype=np.float32) / 255.0


@dataclass(frozen=True)
class View:
    """An orthographic camera: model point p ↦ ((p − centre) @ rotation.T) × scale + offset, in
    pixels of the supersampled panel (x right, y down, depth away from the camera)."""

    rotation: np.ndarray  # (3, 3): rows right, down, forward
    centre: np.ndarray  # (3,)
    scale: float  # pixels per model unit
    size: int  # supersampled panel side, pixels

    def project(self, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, 2) pixel coordinates and (n,) depths, in pixels too."""
        q = _rotate(np.asarray(vertices, np.float64) - self.centre, self.rotation) * self.scale
        return q[:, :2] + self.size / 2, q[:, 2]


def camera_rotation(azimuth_deg: float = 35.0, elevation_deg: float = 25.0) -> np.ndarray:
    """Rows right, down, forward of a camera looking at the origin from the front (−y) turned
    ``azimuth`` towards +x, ``elevation`` above the XY plane (Z up, the print bed's convention)."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    eye = np.array([np.cos(el) * np.sin(az), -np.cos(el) * np.cos(az), np.sin(el)])
    forward = -eye
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.stack([right, -up, forward])


def choose_rotation(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The usual camera (front-right, 25° above) unless another of a few turned around Z or
    steeper shows clearly more of the surface (projected area, either side): a flat part seen
    edge-on is a line."""
    p = np.asarray(vertices, np.float64)[np.asarray(faces, np.int64).reshape(-1, 3)]
    area_normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # 2·area × unit normal
    best, best_area = camera_rotation(), None
    for elevation in (25.0, 60.0):
        for azimuth in (35.0, 125.0, 215.0, 305.0):
            rot = camera_rotation(azimuth, elevation)
            area = float(np.abs(np.einsum("ij,j->i", area_normal, rot[2])).sum())
            if best_area is None:
                best_area = area
            elif area > 1.5 * best_area:
                best, best_area = rot, area
    return best


def fit_view(*point_sets: np.ndarray, panel: int = PANEL, rotation: np.ndarray | None = None) -> View:
    """The camera that frames every point of ``point_sets`` ((n, 3) each) in a square panel."""
    rot = camera_rotation() if rotation is None else rotation
    pts = np.concatenate([np.asarray(p, np.float64).reshape(-1, 3) for p in point_sets])
    size = panel * SUPERSAMPLE
    if len(pts) == 0:
        return View(rot, np.zeros(3), 1.0, size)
    q = _rotate(pts, rot)
    lo, hi = q.min(axis=0), q.max(axis=0)
    centre = ((lo + hi) / 2) @ rot  # back to model space (rot is orthonormal)
    extent = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-12))
    return View(rot, centre, size * (1 - 2 * _MARGIN) / extent, size)


def render_view(vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray | None = None, *,
                view: View | None = None, solid: bool = False) -> np.ndarray:
    """One panel: (panel, panel, 4) uint8 RGBA.

    vertices : (n, 3) float; faces : (m, 3) int; face_kind : (m,) int codes of ``kinds.FACE_KINDS``
    (None: all original). view : from ``fit_view`` (default: framing this mesh). solid: the mesh
    is a closed, outward-oriented solid (a verified result), so faces turned away from the
    camera are hidden anyway and are skipped (half the work); the added ones still show through.
    """
    vertices = np.asarray(vertices, np.float64)
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    kind = np.zeros(len(faces), np.int64) if face_kind is None else np.asarray(face_kind, np.int64)
    if kind.shape != (len(faces),):
        raise ValueError(f"face_kind has shape {kind.shape}, expected ({len(faces)},)")
    view = view or fit_view(vertices, panel=PANEL)
    panel = view.size // SUPERSAMPLE
    out = np.zeros((panel, panel, 4), np.uint8)
    if len(faces) == 0:
        return out
    xy, depth = view.project(vertices)
    # draw only the box the mesh covers (and the width of an edge line around it), on whole output pixels
    s = SUPERSAMPLE
    lo = np.clip(np.floor(xy.min(axis=0) / s) - 1, 0, panel).astype(np.int64)
    hi = np.clip(np.ceil(xy.max(axis=0) / s) + 1, 0, panel).astype(np.int64)
    if np.any(hi <= lo):
        return out
    xy = xy - lo * s
    shape = (int(hi[1] - lo[1]) * s, int(hi[0] - lo[0]) * s)

    normal = _camera_normals(vertices, faces, view.rotation)
    lambert = np.abs(np.einsum("ij,j->i", normal, _LIGHT / np.linalg.norm(_LIGHT)))
    # added faces a little brighter, so their colour reads on the dark side too
    shade = np.where(kind == ORIGINAL, _AMBIENT + _DIFFUSE * lambert, 0.6 + 0.4 * lambert)
    face_rgb = (_PALETTE[kind] * shade[:, None]).astype(np.float32)

    front = np.flatnonzero(normal[:, 2] <= 1e-9) if solid else np.arange(len(faces))  # facing the camera
    if len(front) > MAX_FACES:
        v_draw, f_draw, keep = cluster_vertices(vertices, faces[front], cell=0.5 / view.scale)
        xy_draw, depth_draw = view.project(v_draw)
        main = rasterize(xy_draw - lo * s, depth_draw, f_draw, shape)
        main = Raster(np.where(main.face >= 0, front[keep][main.face], -1), main.depth)  # the caller's face ids
    else:
        main = rasterize(xy, depth, faces[front], shape)
        main = Raster(np.where(main.face >= 0, front[main.face], -1), main.depth)
    drawn = main.face >= 0
    rgb = face_rgb[np.where(drawn, main.face, 0)]
    rgb[_edges(main, normal.astype(np.float32))] *= _EDGE_SHADE
    alpha = drawn.astype(np.float32)

    added = np.flatnonzero(kind != ORIGINAL)
    if len(added):
        _draw_hidden_fills(rgb, alpha, main, xy, depth, faces[added], kind[added])
        _draw_edges(rgb, alpha, main, xy, depth, faces[added], kind[added])
    out[lo[1]:hi[1], lo[0]:hi[0]] = _downsample(rgb, alpha)
    return out


def render_preview(before_vertices: np.ndarray, before_faces: np.ndarray, after_vertices: np.ndarray,
                   after_faces: np.ndarray, after_kind: np.ndarray | None = None, *, panel: int = PANEL) -> bytes:
    """The preview PNG: input (left) and result (right, a verified solid), side by side in one
    camera, (panel, 2·panel)."""
    view = fit_view(before_vertices, after_vertices, panel=panel, rotation=choose_rotation(after_vertices, after_faces))
    left = render_view(before_vertices, before_faces, view=view)
    right = render_view(after_vertices, after_faces, after_kind, view=view, solid=True)
    return encode_png(np.concatenate([left, right], axis=1))


def render_thumbnail(vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray | None = None, *,
                     panel: int = PANEL) -> bytes:
    """One panel of a verified result as a PNG (a 3MF thumbnail, a list icon)."""
    view = fit_view(vertices, panel=panel, rotation=choose_rotation(vertices, faces))
    return encode_png(render_view(vertices, faces, face_kind, view=view, solid=True))


def overlay_pixels(rgba: np.ndarray, *, min_chroma: int = 48) -> int:
    """How many pixels of a rendered panel show an added face: the only saturated colours drawn
    (the input surface, its shading and its edges are grey)."""
    rgb = rgba[..., :3].astype(np.int64)
    chroma = rgb.max(axis=-1) - rgb.min(axis=-1)
    return int(np.count_nonzero((chroma >= min_chroma) & (rgba[..., 3] > 0)))


def cluster_vertices(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decimate by vertex clustering: vertices in one cube of side ``cell`` merge into their mean;
    faces left with fewer than three corners go.

    returns : vertices (k, 3), faces (m', 3) into them, keep (m',) int64 — the input face each came from.
    """
    cells = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    merged = np.stack([np.bincount(inverse, weights=vertices[:, i]) for i in range(3)], axis=1) / counts[:, None]
    f = inverse[faces]
    keep = np.flatnonzero((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0]))
    return merged, f[keep], keep


def _camera_normals(vertices: np.ndarray, faces: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(m, 3) unit normals in camera space (zero for a degenerate face)."""
    p = vertices[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return _rotate(np.divide(n, length, out=np.zeros_like(n), where=length > 0), rotation)


def _rotate(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """points (n, 3) @ rotation.T, by einsum's own loop: a BLAS call of this shape is no faster
    single-threaded and, multithreaded on a busy machine, many times slower."""
    return np.einsum("ij,kj->ik", points, rotation)


def _edges(main: Raster, normal: np.ndarray) -> np.ndarray:
    """(h, w) bool: drawn pixels beside the background, a crease or a step in depth. Only where
    neighbouring pixels show different faces (normal : (m, 3) of those faces) is anything compared."""
    h, w = main.face.shape
    face, depth = main.face.reshape(-1), main.depth.reshape(-1)
    edge = np.zeros(h * w, bool)
    for pairs in (_neighbours(face, h, w, 0), _neighbours(face, h, w, 1)):
        a, b = pairs
        fa, fb = face[a], face[b]
        background = (fa < 0) | (fb < 0)
        cos = np.abs(np.einsum("ij,ij->i", normal[fa], normal[fb]))
        step = np.abs(depth[a] - depth[b]) > 6.0  # pixels of depth between neighbours
        differs = background | (cos < _CREASE_COS) | step
        edge[a[differs]] = True
        edge[b[differs]] = True
    return (edge & (face >= 0)).reshape(h, w)


def _neighbours(face: np.ndarray, h: int, w: int, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices (a, b) of the neighbouring pixels (below for axis 0, right for axis 1) that show different faces."""
    grid = face.reshape(h, w)
    if axis == 0:
        idx = np.flatnonzero(grid[:-1] != grid[1:])
        return idx, idx + w
    r, c = np.divmod(np.flatnonzero(grid[:, :-1] != grid[:, 1:]), w - 1)
    a = r * w + c
    return a, a + 1


def _draw_hidden_fills(rgb: np.ndarray, alpha: np.ndarray, main: Raster, xy: np.ndarray, depth: np.ndarray,
                       faces: np.ndarray, kind: np.ndarray) -> None:
    """Blend in the added faces that the rest of the surface hides (x-ray)."""
    own = rasterize(xy, depth, faces, main.face.shape)
    hidden = (own.face >= 0) & (own.depth > main.depth + 1.5)
    _blend(rgb, alpha, hidden, _PALETTE[kind[own.face[hidden]]], _XRAY)


def _draw_edges(rgb: np.ndarray, alpha: np.ndarray, main: Raster, xy: np.ndarray, depth: np.ndarray,
                faces: np.ndarray, kind: np.ndarray) -> None:
    """The edges of thin added faces (under ``_THIN_PX`` across) as lines two supersampled pixels
    wide: a sliver or a face smaller than a pixel still shows (thicker ones show as fills).
    Visible points take the kind's colour, hidden ones blend in."""
    h, w = main.face.shape
    p = xy[faces]
    edges = np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2)  # (m, 3) screen lengths
    area2 = np.abs((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    thin = area2 < _THIN_PX * edges.max(axis=1)  # twice the area over the longest side: the face's height
    faces, kind = faces[thin], kind[thin]
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    k = np.repeat(kind, 3)
    n = np.ceil(np.linalg.norm(xy[b] - xy[a], axis=1) * 2).astype(np.int64) + 1  # ≤ half a pixel apart
    if n.sum() > _EDGE_SAMPLES:  # many long thin additions (a soup): dotted lines, in bounded time
        n = np.maximum(2, (n * (_EDGE_SAMPLES / n.sum())).astype(np.int64))
    edge = np.repeat(np.arange(len(a)), n)
    t = (np.arange(len(edge)) - np.repeat(np.cumsum(n) - n, n)) / np.maximum(np.repeat(n, n) - 1, 1)
    ea, eb = a[edge], b[edge]
    pts = xy[ea] + (xy[eb] - xy[ea]) * t[:, None]
    z = depth[ea] + (depth[eb] - depth[ea]) * t
    colour = k[edge]
    # each point covers the 2×2 pixels around it
    px = (np.floor(pts[:, 0] - 0.5).astype(np.int64)[:, None] + [0, 1, 0, 1]).reshape(-1)
    py = (np.floor(pts[:, 1] - 0.5).astype(np.int64)[:, None] + [0, 0, 1, 1]).reshape(-1)
    z, colour = np.repeat(z, 4), np.repeat(colour, 4)
    inside = (px >= 0) & (px < w) & (py >= 0) & (py < h)
    pix, z, colour = (py * w + px)[inside], z[inside], colour[inside]
    seen = z <= main.depth.reshape(-1)[pix] + 1.5
    flat_rgb, flat_alpha = rgb.reshape(-1, 3), alpha.reshape(-1)
    flat_rgb[pix[seen]] = _PALETTE[colour[seen]] * 0.92
    flat_alpha[pix[seen]] = 1.0
    painted = np.zeros(h * w, bool)
    painted[pix[seen]] = True
    hidden_pix = pix[~seen]
    # each pixel's first hidden point (np.unique's return_index, without its sort)
    first_at = np.full(h * w, len(hidden_pix), np.int64)
    np.minimum.at(first_at, hidden_pix, np.arange(len(hidden_pix)))
    hidden = np.flatnonzero(first_at < len(hidden_pix))
    first = first_at[hidden]
    keep = ~painted[hidden]
    mask = np.zeros(h * w, bool)
    mask[hidden[keep]] = True
    # the pixels in ascending (row-major) order, as boolean indexing reads them
    _blend(rgb, alpha, mask.reshape(h, w), _PALETTE[colour[~seen][first[keep]]], _XRAY)


def _blend(rgb: np.ndarray, alpha: np.ndarray, mask: np.ndarray, colour: np.ndarray, amount: float) -> None:
    """Mix ``colour`` ((count, 3), one per True pixel of ``mask``) into those pixels; over the
    background it shows at ``amount`` opacity."""
    under = alpha[mask] > 0
    base = np.where(under[:, None], rgb[mask], colour)
    rgb[mask] = base * (1 - amount) + colour * amount
    alpha[mask] = np.where(under, alpha[mask], amount)


def _downsample(rgb: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Average SUPERSAMPLE² blocks (premultiplied alpha) → (h, w, 4) uint8."""
    s = SUPERSAMPLE
    pre = np.concatenate([rgb * alpha[..., None], alpha[..., None]], axis=-1)
    total = pre[::s, ::s].copy()
    for i in range(s):
        for j in range(s):
            if i or j:
                total += pre[i::s, j::s]
    a = total[..., 3:]
    colour = np.divide(total[..., :3], a, out=np.zeros_like(total[..., :3]), where=a > 0)
    out = np.concatenate([colour, a / (s * s)], axis=-1)
    return np.clip(np.rint(out * 255), 0, 255).astype(np.uint8)
