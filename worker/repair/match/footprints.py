"""Border footprints (Barequet & Sharir §5.1) and the per-pair tests the vote and the ε estimate share:
in-face directions and the side test.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from worker.repair.geometry import directed_edge_keys
from worker.repair.tolerances import (
    SIDE_COS,
    SIDE_TOL_STEPS,
)

if TYPE_CHECKING:
    from scipy.spatial import cKDTree


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Footprints:
    """Discretized borders (§5.1): n points over all loops, loop by loop.

    points : (n, 3) float64; loop : (n,) int64 loop id; index : (n,) int64 position k
    along its loop; segment : (n,) int64 position of the loop edge holding the point;
    tangent : (n, 3) float64 unit chord direction (next − previous footprint).
    Per loop (b,): offset (first footprint id), count, step, perimeter, arc0 (global arc
    of the loop start). vertex_arc : (Σ l_i,) float64 arc of each loop vertex from its
    loop start, loops concatenated; vertex_start : (b,) int64 where each loop begins there.
    """

    points: np.ndarray
    loop: np.ndarray
    index: np.ndarray
    segment: np.ndarray
    tangent: np.ndarray
    offset: np.ndarray
    count: np.ndarray
    step: np.ndarray
    perimeter: np.ndarray
    arc0: np.ndarray
    vertex_arc: np.ndarray
    vertex_start: np.ndarray

    @cached_property
    def tree(self) -> cKDTree:
        """A k-d tree of all the points, built once for the searches over all of them (the ε
        estimate's, matching's first round, the crack-region count in its thread: ≈ 0.04 s each
        at 150k footprints); queries only read it."""
        from scipy.spatial import cKDTree  # 75 ms of import: only inputs with borders need it

        return cKDTree(self.points)


def discretize_loops(vertices: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray],
                     discretization: float) -> Footprints:
    """Equally spaced footprints along every loop (§5.1).

    A loop of perimeter P gets n = max(1, round(P / s)) points at arc k·P/n, so the spacing
    is s up to rounding and the sequence closes evenly. Loops of < 2 vertices get none.
    """
    b = len(loops)
    lengths = np.array([len(lp) for lp in loops], dtype=np.int64)
    lv = np.concatenate([np.asarray(lp, dtype=np.int64) for lp in loops]) if b else np.zeros(0, np.int64)
    vstart = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64) if b else np.zeros(0, np.int64)
    lid = np.repeat(np.arange(b), lengths)
    pos = np.arange(len(lv)) - vstart[lid]
    nxt = vstart[lid] + (pos + 1) % np.maximum(lengths[lid], 1)
    seg = np.linalg.norm(vertices[lv[nxt]] - vertices[lv], axis=1) if len(lv) else np.zeros(0)
    gcum = np.concatenate([[0.0], np.cumsum(seg)])  # global arc at each segment start
    arc0 = gcum[vstart]
    perimeter = gcum[vstart + lengths] - arc0
    vertex_arc = gcum[:-1] - arc0[lid]

    count = np.maximum(1, np.rint(perimeter / discretization)).astype(np.int64)
    count[(lengths < 2) | (perimeter <= 0)] = 0
    step = np.where(count > 0, perimeter / np.maximum(count, 1), 0.0)
    offset = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    n = int(count.sum())
    ploop = np.repeat(np.arange(b), count)
    pidx = np.arange(n) - offset[ploop]
    garc = pidx * step[ploop] + arc0[ploop]
    # edge holding each footprint, never past the loop's last edge
    sidx = np.searchsorted(gcum, garc, side="right") - 1
    sidx = np.clip(sidx, vstart[ploop], vstart[ploop] + lengths[ploop] - 1)
    sl = seg[sidx]
    frac = np.clip(np.where(sl > 0, (garc - gcum[sidx]) / np.where(sl > 0, sl, 1.0), 0.0), 0.0, 1.0)
    p0 = vertices[lv[sidx]]
    pts = p0 + frac[:, None] * (vertices[lv[nxt[sidx]]] - p0)

    cnt = count[ploop]
    tan = pts[offset[ploop] + (pidx + 1) % cnt] - pts[offset[ploop] + (pidx - 1) % cnt]
    tn = np.linalg.norm(tan, axis=1)
    tan /= np.where(tn > 0, tn, 1.0)[:, None]
    return Footprints(pts, ploop, pidx, sidx - vstart[ploop], tan, offset, count, step, perimeter,
                      arc0, vertex_arc, vstart)


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class BorderSamples:
    """A mesh's border loops discretized at one spacing (``discretize_loops``) and, where its faces
    were given, each footprint's in-face direction (``inface_directions``, else None): what the ε
    estimate, matching and the crack-region count each make alike from the same loops, made once."""

    footprints: Footprints
    inward: np.ndarray | None
    discretization: float


def sample_borders(vertices: np.ndarray, loops: tuple[np.ndarray, ...] | list[np.ndarray], discretization: float,
                   faces: np.ndarray | None = None, loop_edges: tuple[np.ndarray, ...] | None = None, *,
                   given: BorderSamples | None = None) -> BorderSamples:
    """The footprints of loops (int64 vertex ids of vertices (n, 3) float64) every ``discretization``
    and, with faces (m, 3), their in-face directions. ``given``: samples a caller made of the same
    vertices and loops, returned as they are when at this spacing and with in-face directions if
    faces are given."""
    if given is not None and given.discretization == discretization and (faces is None or given.inward is not None):
        return given
    vertices = np.asarray(vertices, dtype=np.float64)
    fp = discretize_loops(vertices, loops, discretization)
    inward = inface_directions(vertices, faces, list(loops), fp, loop_edges) if faces is not None and len(faces) else None
    return BorderSamples(fp, inward, discretization)


def inface_directions(vertices: np.ndarray, faces: np.ndarray, loops: list[np.ndarray],
                       fp: Footprints, loop_edges: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
    """(n, 3) unit direction from each footprint into the face owning its border edge,
    in that face's plane and perpendicular to the edge; zero where no face owns it.

    loop_edges : the face owning each loop edge (``BorderLoops.loop_edges``), if known;
        otherwise the faces are searched for the edges.
    """
    faces = np.asarray(faces, dtype=np.int64)
    lv = np.concatenate(loops)
    at = fp.vertex_start[fp.loop] + fp.segment
    src = lv[at]
    nl = np.array([len(lp) for lp in loops], dtype=np.int64)
    dst = lv[fp.vertex_start[fp.loop] + (fp.segment + 1) % nl[fp.loop]]
    if loop_edges is not None:
        c, found = _third_corner(faces[np.concatenate(loop_edges)[at]], src, dst)
    else:
        c, found = _find_third_corner(faces, len(vertices), src, dst)
    e = vertices[dst] - vertices[src]
    w = vertices[c] - vertices[src]
    el = np.einsum("ij,ij->i", e, e)
    w = w - (np.einsum("ij,ij->i", w, e) / np.where(el > 0, el, 1.0))[:, None] * e
    wn = np.linalg.norm(w, axis=1)
    ok = found & (wn > 0)
    return np.where(ok[:, None], w / np.where(wn > 0, wn, 1.0)[:, None], 0.0)


def _third_corner(owner: np.ndarray, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The corner of each owner face (k, 3) that is neither src nor dst: (third (k,), owns the edge (k,))."""
    has = (owner == src[:, None]).any(axis=1) & (owner == dst[:, None]).any(axis=1)
    return owner.sum(axis=1) - src - dst, has


def _find_third_corner(faces: np.ndarray, nv: int, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The third corner of the face holding the directed edge src → dst: (third, found)."""
    codes = np.concatenate([directed_edge_keys(faces[:, 0], faces[:, 1], nv),
                            directed_edge_keys(faces[:, 1], faces[:, 2], nv),
                            directed_edge_keys(faces[:, 2], faces[:, 0], nv)])
    third = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    order = np.argsort(codes)
    sc = codes[order]
    q = directed_edge_keys(src, dst, nv)
    k = np.minimum(np.searchsorted(sc, q), len(sc) - 1)
    return third[order[k]], sc[k] == q


def side_ok(fp: Footprints, inward: np.ndarray, p: np.ndarray, q: np.ndarray, s: float) -> np.ndarray:
    """(k,) bool for footprint pairs (p, q): False when each lies in front of the other's
    face. Across the border (tangent component removed), the offset to the partner points
    into the face — within 60° of the in-face direction and by more than s/4 — from BOTH
    sides: the two edges of an acute face corner, or of a face strip thinner than ε, face
    each other and must not be sewn. Two sides of a crack face away from each other (or
    are collinear, T-junctions); one side may see the other in front of it where two
    tessellations of a curved edge differ (a coarse chord against a fine arc) or jitter
    makes them overlap, and that pair still votes."""
    d = fp.points[q] - fp.points[p]
    tol = SIDE_TOL_STEPS * s

    def facing(x: np.ndarray, t: np.ndarray, w: np.ndarray) -> np.ndarray:
        x = x - np.einsum("ij,ij->i", x, t)[:, None] * t
        return np.einsum("ij,ij->i", x, w) > np.maximum(tol, SIDE_COS * np.linalg.norm(x, axis=1))

    # the second side only where the first faces its partner (most pairs are sides of a crack)
    both = facing(d, fp.tangent[p], inward[p])
    at = np.flatnonzero(both)
    both[at] = facing(-d[at], fp.tangent[q[at]], inward[q[at]])
    return ~both
