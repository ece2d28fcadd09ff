"""Triangulating a cut face: the regions of the planar arrangement of its (split) edges and its
segments (paper, "Cuts" / "Notches and slits"), each triangulated with its holes, then the needles
of no width flipped away and the whole checked against the face's area.

In two passes, so that the per-face Python work stays per face and the rest is done once over all
faces: ``face_regions`` (per face: the arrangement's loops, which bound regions, their triangles)
and ``finish_faces`` (every face at once: the needle test, the area check; the few regions with a
needle flipped one by one). ``triangulate_face`` is both for one face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import manifold3d
import numpy as np

from .flags import Flag, pt
from .geometry import F64, I64
from .tolerances import Tolerances

# The bulk area check passes a face alone where it passes with this much (relative to the magnitudes
# summed) to spare for its different order of sums; the others are checked face by face, as one face
# always was (the same arithmetic, so the same flags). ~45 float64 epsilons.
ROUNDING = 1e-14


@dataclass
class FaceRegions:
    """One face's regions before ``finish_faces``: node k is point nodes[k] at xy[k] (the face's
    projection); each region's triangles (local node ids), the triangulated ones (flipped when they
    have needles) told from the fanned ones (left as they are; no flip crosses the arrangement's
    edges, links); corners: the face's corners (local ids), the first at first_corner (the point
    its cut_failed flags name); flags in the order the face met them."""

    face: int
    nodes: I64
    xy: F64
    first_corner: F64
    links: list[tuple[int, int]] = field(default_factory=list)  # the arrangement's edges (local ids)
    regions: list[I64] = field(default_factory=list)
    triangulated: list[bool] = field(default_factory=list)
    corners: list[int] = field(default_factory=list)
    flags: list[Flag] = field(default_factory=list)
    failed: bool = False  # no region: the face is not cut


def triangulate_face(
    coords: F64, f: int, corners: list[int], cxyz: list[F64], edges: set[tuple[int, int]],
    tol: Tolerances, flags: list[Flag], axes: tuple[int, int],
) -> I64 | None:
    """Triangles (point ids) covering face f and containing every arrangement edge (None: no region)."""
    part = face_regions(coords, f, corners, cxyz, edges, tol, axes)
    if not isinstance(part, FaceRegions):
        return part
    return finish_faces([part], tol, flags)[0]


def face_regions(
    coords: F64, f: int, corners: list[int], cxyz: list[F64], edges: set[tuple[int, int]],
    tol: Tolerances, axes: tuple[int, int],
) -> FaceRegions | I64:
    """Face f's regions, their raw triangulations (the face itself, as point ids, when its edges are its own)."""
    nodes = sorted({p for e in edges for p in e})
    if len(edges) == 3 and len(nodes) == 3:
        return np.array([corners], np.int64)
    local = {p: i for i, p in enumerate(nodes)}
    ids = np.asarray(nodes, np.int64)
    xy = coords[ids[:, None], np.asarray(axes)]
    pts = xy.tolist()
    links = [(local[a], local[b]) for a, b in edges]
    part = FaceRegions(face=f, nodes=ids, xy=xy, first_corner=cxyz[0], links=links,
                       corners=[local[c] for c in corners])
    loops, comp = _loops(pts, links)
    areas = _loop_areas(pts, loops)
    # each connected piece of the graph has one outer loop (clockwise), every other loop of it bounds a
    # region, whatever the sign rounding gives a sliver's area (nearly collinear points): the outer loop
    # is the piece's most negative one, decided per piece, not by the sign of each loop
    outer_of: dict[int, int] = {}
    for i, lp in enumerate(loops):
        c = int(comp[lp[0]])
        if c not in outer_of or areas[i] < areas[outer_of[c]]:
            outer_of[c] = i
    main = int(comp[local[corners[0]]])
    pos = [i for i in range(len(loops)) if i not in outer_of.values()]
    holes = [i for c, i in outer_of.items() if c != main]
    owner: dict[int, list[int]] = {i: [] for i in pos}
    for h in holes:
        probe = xy[loops[h][0]]
        best, best_area = None, np.inf
        for i in pos:
            if comp[loops[i][0]] == comp[loops[h][0]]:
                continue
            if areas[i] < best_area and _inside(probe, xy[loops[i]]):
                best, best_area = i, areas[i]
        if best is None:
            part.flags.append(Flag("cut_failed", [f], pt(coords[nodes[loops[h][0]]]), "hole outside every region"))
            continue
        owner[best].append(h)
    for i in pos:
        if not owner[i] and areas[i] <= tol.vertex * _perimeter(pts, loops[i]):
            # a region of no width (within tolerance): fanned, so that all its edges stay shared
            lp = loops[i]
            part.regions.append(np.array([(lp[0], lp[k], lp[k + 1]) for k in range(1, len(lp) - 1)],
                                         np.int64).reshape(-1, 3))
            part.triangulated.append(False)
            continue
        ring = np.asarray(loops[i]) if not owner[i] else np.concatenate(
            [np.asarray(loops[i])] + [np.asarray(loops[h]) for h in owner[i]])
        polys = [xy[loops[i]]] + [xy[loops[h]] for h in owner[i]]
        part.regions.append(ring[np.asarray(manifold3d.triangulate(polys, epsilon=-1.0), np.int64).reshape(-1, 3)])
        part.triangulated.append(True)
    if not part.regions:
        part.flags.append(Flag("cut_failed", [f], pt(cxyz[0]), "no region"))
        part.failed = True
    return part


def finish_faces(parts: list[FaceRegions], tol: Tolerances, flags: list[Flag]) -> list[I64 | None]:
    """Each face's triangles (point ids; None where it has no region), with its flags in order.

    A triangle narrower than the vertex tolerance (three points of a cut line, collinear within it,
    whichever way round they rounded) is a needle of no width: flipped away, within its own region
    (two regions on either side of a straight run of cut points each have needles along it; together
    they would share the needles' edges, and no flip is found)."""
    if not parts:
        return []
    offset = np.cumsum([0] + [len(p.xy) for p in parts])
    xy = np.concatenate([p.xy for p in parts])
    raw = [r + offset[k] for k, p in enumerate(parts) for r in p.regions]
    flat = np.concatenate(raw) if raw else np.zeros((0, 3), np.int64)
    region_of = np.repeat(np.arange(len(raw)), [len(r) for r in raw])
    with_needle = np.zeros(len(raw), bool)
    with_needle[region_of[_needles(flat, xy, tol.vertex)]] = True
    k = 0
    for p in parts:
        for j, done in enumerate(p.triangulated):
            if done and with_needle[k]:
                fixed = {(min(a, b), max(a, b)) for a, b in p.links}
                p.regions[j] = _flip_degenerate(p.regions[j], p.xy, fixed, tol.vertex)
            k += 1
    tris = [np.concatenate(p.regions) if p.regions else np.zeros((0, 3), np.int64) for p in parts]
    unsure = _area_unsure(parts, tris, tol)
    out: list[I64 | None] = []
    for i, p in enumerate(parts):
        flags.extend(p.flags)
        if p.failed:
            out.append(None)
            continue
        if unsure[i]:
            _check_area(p, tris[i], tol, flags)
        out.append(p.nodes[tris[i]])
    return out


def _area_unsure(parts: list[FaceRegions], tris: list[I64], tol: Tolerances) -> np.ndarray:
    """(faces,) bool: faces that the bulk sums do not pass by more than their rounding: checked one by one."""
    offset = np.cumsum([0] + [len(p.xy) for p in parts])
    xy = np.concatenate([p.xy for p in parts])
    t = np.concatenate([tr + offset[k] for k, tr in enumerate(tris)])
    count = np.array([len(tr) for tr in tris])
    owner = np.repeat(np.arange(len(parts)), count)
    area = _tri_areas(xy, t)  # the same arithmetic as face by face: exact
    total = np.bincount(owner, weights=area, minlength=len(parts))
    total_err = ROUNDING * count * np.bincount(owner, weights=np.abs(area), minlength=len(parts))
    low = np.full(len(parts), np.inf)
    np.minimum.at(low, owner, area)
    c = np.array([[offset[k] + q for q in p.corners] for k, p in enumerate(parts)], np.int64).reshape(-1, 3)
    x, y = xy[c, 0], xy[c, 1]
    terms = x * y[:, [1, 2, 0]], y * x[:, [1, 2, 0]]  # the shoelace's products, as _area sums them
    face = 0.5 * (terms[0].sum(axis=1) - terms[1].sum(axis=1))
    face_err = ROUNDING * (np.abs(terms[0]).sum(axis=1) + np.abs(terms[1]).sum(axis=1))
    side = xy[c] - xy[c[:, [1, 2, 0]]]
    perimeter = np.hypot(side[..., 0], side[..., 1]).sum(axis=1) * (1 - ROUNDING)
    face_low = np.maximum(np.abs(face) - face_err, 0.0)
    passes = ((np.abs(total - face) + total_err + face_err <= 1e-9 * face_low + tol.vertex * perimeter)
              & (low >= -tol.vertex * np.sqrt(face_low)))
    return ~passes


def _check_area(p: FaceRegions, t: I64, tol: Tolerances, flags: list[Flag]) -> None:
    """The triangles t cover the face: their areas sum to its area (within the tolerance's slivers) and
    none is turned over beyond the tolerance; else a cut_failed flag."""
    tri_area = _tri_areas(p.xy, t)
    face_area = _area(p.xy[p.corners])
    slack = tol.vertex * _perimeter(p.xy.tolist(), p.corners)  # slivers of no width either way
    if abs(tri_area.sum() - face_area) > 1e-9 * abs(face_area) + slack or (
            tri_area < -tol.vertex * np.sqrt(abs(face_area))).any():
        flags.append(Flag("cut_failed", [p.face], pt(p.first_corner),
                          f"triangulated area {tri_area.sum():.6g} vs face {face_area:.6g}"))


def _flip_degenerate(t: I64, xy: F64, fixed: set[tuple[int, int]], width: float) -> I64:
    """Remove triangles narrower than width (collinear points of a region) by flipping their longest
    edge, first where the triangle across it has width (the flip then leaves two with width: along a
    straight run of points the needles between them go one by one from its ends)."""
    t = t.copy()
    for _ in range(2 * len(t)):
        bad = _needles(t, xy, width)
        if len(bad) == 0:
            break
        flips = [fl for fl in (_flip_of(t, xy, int(i), fixed) for i in bad) if fl is not None]
        if not flips:
            break
        i, j, (x, y, z, w) = next((fl for fl in flips if fl[1] not in set(bad.tolist())), flips[0])
        t[i] = (x, w, z)
        t[j] = (w, y, z)
    return t


def _needles(t: I64, xy: F64, width: float) -> I64:
    """Triangles of t narrower than width (their doubled area over the longest side)."""
    a = xy[t]
    ar = (a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1]) - (a[:, 1, 1] - a[:, 0, 1]) * (a[:, 2, 0] - a[:, 0, 0])
    ln = np.max(np.sum((a - a[:, [1, 2, 0]]) ** 2, axis=2), axis=1)
    return np.flatnonzero(ar <= np.maximum(1e-12 * ln, width * np.sqrt(ln)))


def _flip_of(t: I64, xy: F64, i: int, fixed: set[tuple[int, int]]) -> tuple[int, int, tuple[int, int, int, int]] | None:
    """(i, j, (x, y, z, w)): triangle i = (x, y, z) with longest edge x-y, not an arrangement edge, and
    the one triangle j = (y, x, w) across it; None when there is no such flip."""
    tri = t[i]
    sides = [float(np.sum((xy[tri[k]] - xy[tri[(k + 1) % 3]]) ** 2)) for k in range(3)]
    k = int(np.argmax(sides))
    x, y, z = int(tri[k]), int(tri[(k + 1) % 3]), int(tri[(k + 2) % 3])
    if (min(x, y), max(x, y)) in fixed:
        return None
    other = np.flatnonzero(((t == y) | (t == x)).sum(axis=1) == 2)
    other = other[other != i]
    if len(other) != 1:
        return None
    j = int(other[0])
    return i, j, (x, y, z, int(next(p for p in t[j] if p != x and p != y)))


def _tri_areas(xy: F64, t: I64) -> F64:
    a = xy[t]
    return 0.5 * ((a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1])
                  - (a[:, 1, 1] - a[:, 0, 1]) * (a[:, 2, 0] - a[:, 0, 0]))


def _loop_areas(pts: list[list[float]], loops: list[list[int]]) -> F64:
    """Shoelace areas of the loops (pts: the nodes' coordinates as lists)."""
    areas = []
    for lp in loops:
        acc = 0.0
        for i in range(len(lp)):
            (x0, y0), (x1, y1) = pts[lp[i - 1]], pts[lp[i]]
            acc += x0 * y1 - y0 * x1
        areas.append(0.5 * acc)
    return np.asarray(areas)


def _perimeter(pts: list[list[float]], loop: list[int]) -> float:
    """Perimeter of the loop of nodes (a few points: plain Python beats numpy's per-call cost)."""
    return float(sum(math.dist(pts[loop[i - 1]], pts[loop[i]]) for i in range(len(loop))))


def _area(p: F64) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(x[:-1] @ y[1:] - y[:-1] @ x[1:] + x[-1] * y[0] - y[-1] * x[0])


def _inside(q: F64, poly: F64) -> bool:
    x, y = poly[:, 0], poly[:, 1]
    x2, y2 = np.roll(x, -1), np.roll(y, -1)
    crosses = (y > q[1]) != (y2 > q[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = x + (q[1] - y) * (x2 - x) / (y2 - y)
    return bool(np.count_nonzero(crosses & (q[0] < xint)) % 2)


def _loops(pts: list[list[float]], links: list[tuple[int, int]]) -> tuple[list[list[int]], list[int]]:
    """Faces of the planar graph of nodes at pts and edges links (loops of half-edges, face on the
    left) and a component id per node.

    Pure Python: the graphs are a handful of nodes, where numpy's per-call cost dominates."""
    n = len(pts)
    out: list[list[tuple[float, int]]] = [[] for _ in range(n)]
    for a, b in links:
        (xa, ya), (xb, yb) = pts[a], pts[b]
        out[a].append((math.atan2(yb - ya, xb - xa), b))
        out[b].append((math.atan2(ya - yb, xa - xb), a))
    # half-edge h runs from node org[h] to the h - base[org[h]]-th node of its angular ring
    ring: list[list[int]] = []
    base = [0]
    for v in range(n):
        out[v].sort()
        ring.append([w for _, w in out[v]])
        base.append(base[-1] + len(ring[v]))
    org = [v for v in range(n) for _ in ring[v]]
    # next(u->v): the outgoing half-edge of v just before v->u in counter-clockwise order
    nxt = [base[v] + (ring[v].index(u) - 1) % len(ring[v]) for u in range(n) for v in ring[u]]
    seen = bytearray(len(org))
    loops = []
    for h0 in range(len(org)):  # node by node, each node's half-edges in angular order
        if seen[h0]:
            continue
        lp = []
        h = h0
        while not seen[h]:
            seen[h] = 1
            lp.append(org[h])
            h = nxt[h]
        loops.append(lp)
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in links:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
    return loops, [find(i) for i in range(n)]
