"""Small loops across a sharp edge: the surfaces beside the hole extended into it and the sharp
edges rebuilt where they meet (issue 11 item 3).

A loop of fewer than ``fair_min_vertices`` vertices gets the plain DP, whose least-area
triangulation takes the chord plane: right on one surface, wrong where the dropped faces turned
a sharp edge or corner (a box's corner, a run of a coarse cylinder's rim): the chord cuts the
corner off. Such a loop lies on the surfaces of the faces beside it, and where it passes from
one to the next a sharp edge ran into the hole. So, for each small loop with a crease among the
faces around it (``on_surface.creased_each``; a loop on one smooth surface keeps its DP):

- the faces within two rings of the loop are grouped into smooth patches (joined across edges
  whose normals are within ``MAX_FACET_ANGLE``: a coarse cylinder's facets stay one patch, a
  box's sides do not) and each patch's surface is fitted: its plane, else the sphere, cylinder
  or cone its faces tessellate (``faces_lie_on``);
- each loop edge belongs to the patch of the face beside it. The loop is cut at two or three
  positions (``multiface.fill_cut``); an arc takes the surface of its edges' patch when the
  arc lies on it (that face runs on into the hole); an arc beside two or more patches may
  take its own plane instead, apart from the faces beside it (a face dropped whole, as a box
  side whose two triangles both went; an arc beside one curved patch that no surface fits
  gets none: a plane through it would cut across that patch's continuation);
- cuts with fewer arcs of their own come first (the faces beside a hole explain it better than
  a plane through its chords), and a fill is taken only if each extended surface runs on
  beyond its loop edges (the fill faces there turn the neighbour's way, not back over it) and
  the rebuilt edges and corner lie off the loop (a meeting at a loop vertex is no edge in the
  hole: an open box's rim meets its walls at its own corners).

Anything else (no fit, no valid cut, a fold) leaves the loop to the DP as before.
"""

from __future__ import annotations

import logging
from itertools import combinations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from worker.repair.geometry import corner_normals
from worker.repair.holes.context import Fill, FillContext
from worker.repair.holes.loops import fit_tolerance, pinched
from worker.repair.holes.multiface import arc_pairs, fill_cut, straight
from worker.repair.holes.on_surface import faces_lie_on
from worker.repair.holes.surface_fit import fit_surface
from worker.repair.holes.surfaces import SurfaceFit, make_surface
from worker.repair.tolerances import MAX_FACET_ANGLE

logger = logging.getLogger(__name__)

METHOD = "dp_refined_faces"
# Small creased loops tried per fill (each costs a few fits and patches).
MAX_LOOPS = 48
# Cuts whose arcs all have a surface that are tried per loop, and fills made of them checked.
MAX_CUTS = 40
MAX_ATTEMPTS = 6
# A fill face on an extended surface and the face beside it turn the same way (cos above this).
_SAME_WAY = 0.5


def sharp_candidates(ctx: FillContext, loops: list[np.ndarray], skip: np.ndarray) -> list[int]:
    """Ids of the small loops (3 to ``fair_min_vertices`` - 1 vertices, sharing no vertex with
    another loop, none twice) not in ``skip`` where a sharp edge may run into the hole: two of
    the faces beside its edges are more than twice ``MAX_FACET_ANGLE`` apart. At most the first
    ``MAX_LOOPS`` of them (a soup's or a crack's hundreds of small loops keep the DP)."""
    nv = ctx.mesh.nv
    if not loops:
        return []
    sizes = np.array([len(lp) for lp in loops])
    sizes[np.asarray(skip, dtype=bool)] = 0
    owners = np.bincount(np.concatenate(loops), minlength=nv)
    faces = ctx.mesh.faces
    key = (faces[:, [0, 1, 2]] * nv + faces[:, [1, 2, 0]]).ravel()  # directed edges a→b
    order = np.argsort(key)
    normal = corner_normals(ctx.vertices[faces])
    out: list[int] = []
    for n in np.unique(sizes[(sizes >= 3) & (sizes < min(ctx.fair_min_vertices, ctx.max_dp_vertices + 1))]).tolist():
        ids = np.flatnonzero(sizes == n)
        stack = np.stack([loops[i] for i in ids])
        keep = (owners[stack] == 1).all(axis=1)
        ids, stack = ids[keep], stack[keep]
        want = stack * nv + np.roll(stack, -1, axis=1)  # the face beside loop edge a→b runs a→b
        at = np.minimum(np.searchsorted(key[order], want), len(key) - 1)
        found = (key[order][at] == want).all(axis=1)
        beside = normal[order[at] // 3]  # (h, n, 3)
        length = np.linalg.norm(beside, axis=2)
        found &= (length > 0).all(axis=1)
        unit = beside / np.where(length > 0, length, 1.0)[..., None]
        cos = np.einsum("hij,hkj->hik", unit, unit).min(axis=(1, 2))
        out += ids[found & (cos < np.cos(2 * MAX_FACET_ANGLE))].tolist()
    return sorted(out)[:MAX_LOOPS]


def fill_sharp(ctx: FillContext, loop: np.ndarray, first_new: int) -> Fill | None:
    """The loop's patch on the surfaces beside it (module doc), or None."""
    try:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return _fill_sharp(ctx, loop, first_new)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
        logger.debug("sharp fill of a %d-vertex loop failed: %s", len(loop), exc)
        return None


def _fill_sharp(ctx: FillContext, loop: np.ndarray, first_new: int) -> Fill | None:
    verts = ctx.vertices
    pts = verts[loop]
    tol = fit_tolerance(pts)
    if tol == 0 or pinched(pts):
        return None
    beside = _Beside.of(ctx, loop, tol)
    if beside is None:
        return None
    options: list[tuple[int, int, tuple[int, ...], tuple[SurfaceFit, ...], tuple[bool, ...]]] = []
    for k in (2, 3):
        for cut in combinations(range(len(loop)), k):
            arcs = [beside.arc(a, b) for a, b in arc_pairs(cut)]
            found = [a for a in arcs if a is not None]
            own = sum(a[1] for a in found)
            if len(found) == k and own < k:  # at least one arc runs on from the faces beside it
                options.append((own, k, cut, tuple(a[0] for a in found), tuple(a[1] for a in found)))
    options.sort(key=lambda o: (o[0], o[1]))
    attempts = MAX_ATTEMPTS
    for _, _, cut, fits, owns in options[:MAX_CUTS]:
        made = fill_cut(ctx, loop, cut, fits, tol, first_new, ())
        if made is None:
            continue
        attempts -= 1
        if attempts < 0:
            break
        fill = made[0]
        if _runs_on(ctx, fill, first_new, cut, owns, beside) and _off_the_loop(pts, fill.points, tol):
            extended = sum(not own for own in owns)
            note = f"{fill.note}; a small loop: {extended} surface(s) of the faces beside it extended into it"
            return Fill(fill.loop, fill.faces, fill.points, fill.method, note)
    return None


class _Beside:
    """The faces beside a loop grouped into smooth patches and each patch's surface; the
    patch of the face beside each loop edge; the arcs' surfaces (``arc``), each fitted once."""

    def __init__(self, ctx: FillContext, loop: np.ndarray, tol: float, faces: np.ndarray, patch: np.ndarray,
                 edge_face: np.ndarray) -> None:
        self.ctx, self.loop, self.tol = ctx, loop, tol
        self.faces, self.patch, self.edge_face = faces, patch, edge_face
        self.surfaces: dict[int, SurfaceFit | None] = {}
        self.edge_patch = patch[edge_face]
        self.known: dict[tuple[int, int], tuple[SurfaceFit, bool] | None] = {}

    @classmethod
    def of(cls, ctx: FillContext, loop: np.ndarray, tol: float) -> _Beside | None:
        verts, nv = ctx.vertices, ctx.mesh.nv
        faces = ctx.mesh.faces_near(loop)
        normal = corner_normals(verts[faces])
        length = np.linalg.norm(normal, axis=1)
        if len(faces) == 0 or (length == 0).any():
            return None
        normal /= length[:, None]
        # faces across each edge: the directed edge a→b of one face and b→a of the other
        half = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        owner = np.repeat(np.arange(len(faces)), 3)
        key = half[:, 0] * nv + half[:, 1]
        order = np.argsort(key)
        twin = np.searchsorted(key[order], half[:, 1] * nv + half[:, 0])
        twin = np.minimum(twin, len(key) - 1)
        paired = key[order][twin] == half[:, 1] * nv + half[:, 0]
        a, b = owner[paired], owner[order][twin[paired]]
        smooth = np.einsum("ij,ij->i", normal[a], normal[b]) >= np.cos(MAX_FACET_ANGLE)
        graph = coo_matrix((np.ones(int(smooth.sum())), (a[smooth], b[smooth])), shape=(len(faces), len(faces)))
        patch = connected_components(graph, directed=False)[1]
        # the face beside loop edge loop[k] → loop[k + 1] uses that directed edge
        want = loop * nv + np.roll(loop, -1)
        at = np.minimum(np.searchsorted(key[order], want), len(key) - 1)
        if not (key[order][at] == want).all():
            return None
        edge_face = owner[order][at]
        if len(np.unique(patch[edge_face])) < 2:
            return None  # one smooth surface around the loop: no sharp edge runs into it
        return cls(ctx, loop, tol, faces, patch, edge_face)

    def surface(self, p: int) -> SurfaceFit | None:
        """The surface of patch p, fitted when first asked."""
        if p not in self.surfaces:
            self.surfaces[p] = _patch_surface(self.ctx.vertices, self.faces[self.patch == p], self.tol)
        return self.surfaces[p]

    def ids(self, i: int, j: int) -> np.ndarray:
        n = len(self.loop)
        return self.loop[(i + np.arange((j - i) % n + 1)) % n]

    def arc(self, i: int, j: int) -> tuple[SurfaceFit, bool] | None:
        """The surface of the arc from position i to j and whether it is the arc's own (a face
        dropped whole) rather than the one of the faces beside it; None if neither."""
        if (i, j) not in self.known:
            self.known[(i, j)] = self._arc(i, j)
        return self.known[(i, j)]

    def _arc(self, i: int, j: int) -> tuple[SurfaceFit, bool] | None:
        n = len(self.loop)
        edges = (i + np.arange((j - i) % n)) % n
        ids = self.ids(i, j)
        pts = self.ctx.vertices[ids]
        patches = np.unique(self.edge_patch[edges])
        if len(patches) == 1:  # beside one smooth patch: its continuation or nothing
            surface = self.surface(int(patches[0]))
            if surface is not None and surface.distance(pts).max() <= self.tol:
                return surface, False
            return None
        if len(ids) < 3 or straight(pts, self.tol):
            return None
        plane = _plane(pts, self.tol)
        if plane is None:
            return None
        around = self.ctx.mesh.faces_around(ids[1:-1])
        if len(around) == 0 or faces_lie_on(plane, self.ctx.vertices, around):
            return None  # the arc is a neighbour's edge, not a dropped face's boundary
        return plane, True


def _patch_surface(verts: np.ndarray, faces: np.ndarray, tol: float) -> SurfaceFit | None:
    """The plane of a smooth patch's faces, else the sphere, cylinder or cone they tessellate."""
    pts = verts[np.unique(faces)]
    tol = max(tol, fit_tolerance(pts))
    fit = _plane(pts, tol)
    if fit is not None or len(pts) < 6:
        return fit
    for kinds in (("sphere", "cylinder"), ("cone",)):  # a cone only where neither fits (its fit costs most)
        fit = fit_surface(pts, tol, kinds=kinds)
        if fit is not None and faces_lie_on(fit, verts, faces):
            return fit
    return None


def _plane(pts: np.ndarray, tol: float) -> SurfaceFit | None:
    """The plane through pts (k, 3) within tol (``fit_surface``; three points: theirs)."""
    if len(pts) == 3:
        normal = corner_normals(pts)
        if not np.linalg.norm(normal) > 0:
            return None
        return make_surface("plane", pts.mean(axis=0), normal, 0.0, 0.0, pts)
    return fit_surface(pts, tol, kinds=("plane",))


def _runs_on(ctx: FillContext, fill: Fill, first_new: int, cut: tuple[int, ...], owns: tuple[bool, ...],
             beside: _Beside) -> bool:
    """Whether the fill face on each loop edge of an extended arc turns the way of the face
    beside that edge (the surface runs on beyond the edge, not back over its face)."""
    verts = ctx.vertices
    loop, n = fill.loop, len(fill.loop)
    corners = np.empty(fill.faces.shape + (3,))
    old = fill.faces < first_new
    corners[old] = verts[fill.faces[old]]
    corners[~old] = fill.points[fill.faces[~old] - first_new]
    normal = corner_normals(corners)
    nv = ctx.mesh.nv
    half = fill.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = half[:, 0] * (nv + len(fill.points) + first_new) + half[:, 1]
    big = nv + len(fill.points) + first_new
    position = {int(k): f for f, k in zip(np.repeat(np.arange(len(fill.faces)), 3), key.tolist(), strict=True)}
    beside_n = corner_normals(verts[beside.faces[beside.edge_face]])
    for m, (a, b) in enumerate(arc_pairs(cut)):
        if owns[m]:
            continue
        for k in ((a + np.arange((b - a) % n)) % n).tolist():
            face = position.get(int(loop[(k + 1) % n]) * big + int(loop[k]))
            if face is None:
                return False
            u, w = normal[face], beside_n[k]
            if float(u @ w) < _SAME_WAY * float(np.linalg.norm(u) * np.linalg.norm(w)):
                return False
    return True


def _off_the_loop(pts: np.ndarray, new: np.ndarray, tol: float) -> bool:
    """Whether every new point (the rebuilt edges and corner) lies farther than ``tol`` from the
    loop's polyline pts (n, 3): a meeting along a loop edge or at a loop vertex is none in the hole."""
    if len(new) == 0:
        return False
    a, b = pts, np.roll(pts, -1, axis=0)
    ab = b - a
    t = np.einsum("pkj,kj->pk", new[:, None] - a[None], ab) / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-300)
    closest = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return bool(np.linalg.norm(new[:, None] - closest, axis=2).min() > tol)
