"""The winding number of each input solid at the patches' query points, the faces in a point's own slab
left out and counted by how much of the point they cover instead (paper, "Solid modeling": the
membership of a patch; "Coplanar faces" and Table 1: a patch on a face of another solid is neither in
nor out of it, and which shell lies there decides).

Faces near a point are summed exactly (solid angles); clusters of faces far from it (distance over
FAR_FACTOR × their radius) by their multipole expansion to second order (Jacobson et al.'s fast winding
number, winding.py), which is accurate to well under the 1/2 the rounding needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import norm3

from .budget import WorkBudget
from .coincidence import SlabPairs, plane_coverage
from .flags import Flag, pt
from .geometry import F64, I64, expand_ranges
from .propagate import AMBIGUOUS_GAP
from .tolerances import Tolerances
from .winding import FAR_FACTOR, WINDING_BLOCK, FaceClusters, face_clusters, far_field, solid_angle_pairs

# Pairs whose solid angles are computed at once within a chunk of WINDING_BLOCK.
SOLID_ANGLE_BLOCK = 1 << 17


@dataclass(frozen=True)
class _InputFaces:
    """The input faces (m,3,3) with their unit normals, plane offsets, doubled areas, solids and shells."""

    tri: F64
    normal: F64
    offset: F64
    area2: F64
    solid: I64
    shell: I64


@dataclass(frozen=True)
class _Queries:
    """The query points (n,3), their patches' unit normals (n,3) and the input face each lies on (n,)."""

    q: F64
    normal: F64
    face: I64


@dataclass(frozen=True)
class _Sums:
    """Per query point: winding numbers without the slab faces (n, solids), the slab faces' signed
    coverage (n, solids), and the lowest coincident other shell and own-shell face (n,), max int if none."""

    base: F64
    coin: F64
    cmin: I64
    fmin: I64


def winding_at_points(
    q: F64, nq: F64, src_face: I64, itri: F64, face_solid: I64, face_shell: I64, n_solids: int,
    tol: Tolerances, flags: list[Flag], budget: WorkBudget | None = None, pairs: SlabPairs | None = None,
    icross: F64 | None = None,
) -> tuple[F64, F64, I64, I64]:
    """Winding number of each solid at the query points, faces in their slab excluded (base), the
    slab faces' signed coverage (coin), the lowest other shell coincident with each point and the
    lowest other face of its own shell coincident with it.

    With pairs (SlabPairs), a face the narrow phase judged to meet the point's face at a real angle is
    never in the point's slab (Table 1 is decided per face pair): a face at a tiny angle, within the
    slab near the common line and not beyond, is summed by its solid angle at every piece of the face,
    so those pieces agree. icross: the faces' edge cross products, when the caller has them."""
    n_q = len(q)
    sums = _Sums(base=np.zeros((n_q, n_solids)), coin=np.zeros((n_q, n_solids)),
                 cmin=np.full(n_q, np.iinfo(np.int64).max, np.int64), fmin=np.full(n_q, np.iinfo(np.int64).max, np.int64))
    if n_q == 0 or len(itri) == 0:
        return sums.base, sums.coin, sums.cmin, sums.fmin
    if icross is None:
        icross = np.cross(itri[:, 1] - itri[:, 0], itri[:, 2] - itri[:, 0])
    iarea2 = norm3(icross)
    inorm = icross / np.maximum(iarea2, 1e-300)[:, None]
    faces = _InputFaces(tri=itri, normal=inorm, offset=np.einsum("ij,ij->i", inorm, itri[:, 0]), area2=iarea2,
                        solid=face_solid, shell=face_shell)
    clusters = face_clusters(itri, face_solid, icross)
    block = max(1, WINDING_BLOCK // max(len(clusters.sizes), 1))
    if budget is not None:
        _predict_work(q, clusters, block, tol, budget)
    for s0 in range(0, n_q, block):
        sl = slice(s0, min(n_q, s0 + block))
        wf, near = far_field(q[sl], clusters, tol.face)
        for k in range(n_solids):
            sums.base[sl, k] += wf[:, clusters.group == k].sum(axis=1)
        # exact sums over the near clusters' faces
        bi, ci = np.nonzero(near)
        owner, pos = expand_ranges(clusters.starts[ci], clusters.sizes[ci])
        pi = bi[owner]
        ti = clusters.order[pos]
        points = _Queries(q=q[sl], normal=nq[sl], face=src_face)
        for c0 in range(0, len(ti), WINDING_BLOCK):
            _add_near_field(sums, s0, points, pi[c0:c0 + WINDING_BLOCK], ti[c0:c0 + WINDING_BLOCK], faces, n_solids,
                            tol, flags, pairs)
    return sums.base, sums.coin, sums.cmin, sums.fmin


def _predict_work(q: F64, clusters: FaceClusters, block: int, tol: Tolerances, budget: WorkBudget) -> None:
    """The work before doing it, charged to the budget: far field points x clusters, near field points x faces."""
    budget.far_field(len(q) * len(clusters.sizes))
    near_total = 0
    for s0 in range(0, len(q), block):
        r = clusters.centre[None, :, :] - q[s0:s0 + block, None, :]
        near = np.einsum("bck,bck->bc", r, r) <= (FAR_FACTOR * clusters.radius[None, :] + tol.face) ** 2
        near_total += int((near * clusters.sizes[None, :]).sum())
    budget.near_field(near_total)


def _add_near_field(sums: _Sums, s0: int, points: _Queries, pp: I64, tt: I64, faces: _InputFaces, n_solids: int,
                    tol: Tolerances, flags: list[Flag], pairs: SlabPairs | None) -> None:
    """The pairs of query point s0 + pp[i] (points.q[pp[i]] of the block) and near face tt[i] into the
    sums: the face's solid angle, or where it lies in the point's slab its signed coverage of the point."""
    n_q = len(sums.cmin)
    qq = points.q[pp]
    omega = _solid_angle_pairs(qq, faces.tri, tt) / (4 * np.pi)
    dist = np.einsum("ij,ij->i", qq, faces.normal[tt]) - faces.offset[tt]
    slab = (np.abs(dist) <= tol.face) & (faces.area2[tt] > 0)
    if pairs is not None:  # judged only where the point's distance put the face in its slab
        cand = np.flatnonzero(slab)
        slab[cand] = pairs.may_coincide(points.face[s0 + pp[cand]], tt[cand], faces.tri, faces.normal, faces.offset,
                                        AMBIGUOUS_GAP * tol.face)
    w = np.zeros(len(tt))
    if slab.any():
        si = np.flatnonzero(slab)
        w[si] = plane_coverage(qq[si], faces.tri[tt[si]], faces.normal[tt[si]], tol)
        ambiguous = (w[si] > 0) & (w[si] < 1) & (w[si] != 0.5)
        for i in si[ambiguous][:20]:
            flags.append(Flag("winding_ambiguous", [int(points.face[s0 + pp[i]]), int(tt[i])],
                              pt(qq[i]), "query point on a coplanar vertex"))
    omega = np.where(slab, 0.0, omega)
    sign = np.sign(np.einsum("ij,ij->i", points.normal[pp], faces.normal[tt]))
    sol = faces.solid[tt]
    idx = (s0 + pp) * n_solids + sol
    sums.base.ravel()[:] += np.bincount(idx, weights=omega, minlength=n_q * n_solids)
    sums.coin.ravel()[:] += np.bincount(idx, weights=w * sign, minlength=n_q * n_solids)
    own = faces.shell[points.face[s0 + pp]]
    other = (w > 0) & (faces.shell[tt] != own)
    if other.any():
        np.minimum.at(sums.cmin, s0 + pp[other], faces.shell[tt[other]])
    layer = (w > 0) & (faces.shell[tt] == own) & (tt != points.face[s0 + pp])
    if layer.any():
        np.minimum.at(sums.fmin, s0 + pp[layer], tt[layer])


def _solid_angle_pairs(q: F64, itri: F64, faces: I64) -> F64:
    """Solid angle of triangle itri[faces[i]] seen from q[i], pairwise, SOLID_ANGLE_BLOCK pairs at a
    time (the same values, a block's temporaries at once rather than the whole chunk's)."""
    out = np.empty(len(q))
    for s0 in range(0, len(q), SOLID_ANGLE_BLOCK):
        part = slice(s0, s0 + SOLID_ANGLE_BLOCK)
        out[part] = solid_angle_pairs(q[part], itri[faces[part]])
    return out
