"""The zipper's proposals for many cyclic matches at once (``zipper._propose``, batched).

A file with many small closed borders (support pieces, each ring matched to the ring it
touches) makes thousands of proposals of ~20 vertices each; one at a time, numpy's per-call
overhead is most of the zipper's time. Here the rings of one batch are padded to a common
length and every step of ``_propose`` runs on (batch, length) arrays: the same arithmetic in
the same order, so the same proposals (``tests/repair/test_zip_batch.py`` compares them).
The nearest R vertex of each M vertex is found by brute force (rings are short), not by a
k-d tree. Only cyclic matches with both rings up to ``MAX_RING`` vertices are batched; the
zipper proposes the others one by one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from worker.repair.geometry import ranges
from worker.repair.match.zip_faces import ZipPlan
from worker.repair.match.zip_measures import edges_inward, uncovered
from worker.repair.tolerances import ZIP_MERGE_EDGE_FRACTION

MAX_RING = 64  # longest ring batched: the brute-force nearest search is (ring length)²
BATCH = 256  # proposals per padded block (its largest array: BATCH × MAX_RING² × 3 floats)


def batchable(n_r: int, n_m: int) -> bool:
    return 2 <= n_r <= MAX_RING and 2 <= n_m <= MAX_RING


def propose_rings(plan: ZipPlan, rings: Sequence[tuple[np.ndarray, np.ndarray, float]]) -> list[tuple | None]:
    """For each (R ids, M ids, limit): ``zipper._propose``'s fields (merge_m, merge_r, move,
    move_to, ins_r, ins_m, deviation, retreat) for moving the cyclic M onto the cyclic R, or
    None. The plan has no vertex moved or identified yet."""
    out: list[tuple | None] = []
    with np.errstate(divide="ignore", invalid="ignore"):  # padding and refused rows only
        for lo in range(0, len(rings), BATCH):
            out += _block(plan, rings[lo:lo + BATCH])
    return out


def _pad(ids: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(B, L) ids padded by repeating each row's first id, (B,) lengths."""
    length = np.array([len(x) for x in ids], dtype=np.int64)
    width = int(length.max())
    col = np.arange(width)
    flat = np.concatenate(ids).astype(np.int64)
    start = np.r_[0, np.cumsum(length)[:-1]]
    take = start[:, None] + np.where(col < length[:, None], col, 0)
    return flat[take], length


def _block(plan: ZipPlan, rings) -> list[tuple | None]:
    pos = plan.pos
    r_ids, nr = _pad([r for r, _, _ in rings])
    m_ids, nm = _pad([m for _, m, _ in rings])
    limit = np.array([lim for _, _, lim in rings])
    b, wr = r_ids.shape
    wm = m_ids.shape[1]
    rows = np.arange(b)[:, None]
    col_r, col_m = np.arange(wr), np.arange(wm)
    valid_r, valid_m = col_r < nr[:, None], col_m < nm[:, None]

    pr, pm = pos[r_ids], pos[m_ids]
    nxt = (col_r + 1) % nr[:, None]
    seg_r = pr[rows, nxt] - pr
    len_r = np.linalg.norm(seg_r, axis=2)
    ok = ~np.any((len_r <= 0) & valid_r, axis=1)
    len_r = np.where(valid_r, len_r, 0.0)
    s = np.concatenate([np.zeros((b, 1)), np.cumsum(len_r, axis=1)], axis=1)
    total = s[np.arange(b), nr]

    # _project: nearest R vertex, then the nearest point on the segments around it
    d2 = ((pm[:, :, None, :] - pr[:, None, :, :]) ** 2).sum(axis=3)
    near = np.argmin(np.where(valid_r[:, None, :], d2, np.inf), axis=2)
    cand = (near[:, :, None] + np.arange(-2, 2)) % nr[:, None, None]
    rr = rows[:, :, None]
    d = pm[:, :, None, :] - pr[rr, cand]
    sc = seg_r[rr, cand]
    u = np.einsum("bijk,bijk->bij", d, sc) / (len_r[rr, cand] ** 2)
    u = np.clip(u, 0.0, 1.0)
    dist_c = np.linalg.norm(d - u[..., None] * sc, axis=3)
    best = np.argmin(dist_c, axis=2)[..., None]
    seg = np.take_along_axis(cand, best, 2)[..., 0]
    u = np.take_along_axis(u, best, 2)[..., 0]
    dist = np.take_along_axis(dist_c, best, 2)[..., 0]
    t = s[rows, seg] + u * len_r[rows, seg]

    # turn each M ring to start at its smallest parameter along R
    j0 = np.argmin(np.where(valid_m, t, np.inf), axis=1)
    turn = np.where(valid_m, (col_m + j0[:, None]) % nm[:, None], 0)
    m_ids, pm, t, dist, seg = m_ids[rows, turn], pm[rows, turn], t[rows, turn], dist[rows, turn], seg[rows, turn]
    ok &= np.all((dist <= limit[:, None]) | ~valid_m, axis=1) & (nm >= 2)
    t_first, t_last = t[:, 0], t[:, 0] + total
    t_next = np.where(col_m + 1 < nm[:, None], np.roll(t, -1, axis=1), t_last[:, None])
    ok &= ~np.any((t_next - t <= 1e-9 * total[:, None]) & valid_m, axis=1)

    m_next = (col_m + 1) % nm[:, None]
    len_m = np.linalg.norm(pm[rows, m_next] - pm, axis=2)
    m_prev, r_prev = (col_m - 1) % nm[:, None], (col_r - 1) % nr[:, None]
    m_edge = np.minimum(len_m, len_m[rows, m_prev])
    r_edge = np.minimum(len_r, len_r[rows, r_prev])

    # the R vertex nearest along R to each M vertex (searchsorted, row by row)
    s_r = np.where(valid_r, s[:, :wr], np.inf)
    k1 = np.sum(s_r[:, None, :] < t[:, :, None], axis=2) % nr[:, None]
    k0 = (k1 - 1) % nr[:, None]
    tot = total[:, None]
    d0, d1 = _arc(s_r[rows, k0], t, tot), _arc(s_r[rows, k1], t, tot)
    k = np.where(d0 < d1, k0, k1)
    along = np.minimum(d0, d1)
    raw = np.linalg.norm(pm - pr[rows, k], axis=2)
    close = (along <= ZIP_MERGE_EDGE_FRACTION * np.minimum(r_edge[rows, k], m_edge)) & (raw <= limit[:, None]) & valid_m
    merge = _first_per_r(close, k, along)
    r_taken = np.zeros((b, wr), dtype=bool)
    r_taken[np.broadcast_to(rows, merge.shape)[merge], k[merge]] = True
    s_k = s_r[rows, k]
    t = np.where(merge, s_k + tot * np.round((t - s_k) / tot), t)
    t_first = t[:, 0]
    t_last = t_first + total

    mv = (t >= 0) & (t <= tot) & ~merge & valid_m
    frac = np.clip((t - s[rows, seg]) / len_r[rows, seg], 0.0, 1.0)
    move_to = pr[rows, seg] + frac[..., None] * seg_r[rows, seg]

    s_lo = np.where(s_r < t_first[:, None], s_r + tot, s_r)
    inner = (s_lo > t_first[:, None]) & (s_lo < t_last[:, None]) & ~r_taken & valid_r
    t_end = np.where(valid_m, t, np.inf)
    t_end = np.concatenate([t_end, np.full((b, 1), np.inf)], axis=1)
    t_end[np.arange(b), nm] = t_last
    jm = np.sum(t_end[:, None, :] <= s_lo[:, :, None], axis=2) - 1
    jm = np.clip(jm, 0, (nm - 1)[:, None])
    fm = (s_lo - t_end[rows, jm]) / (t_end[rows, jm + 1] - t_end[rows, jm])
    j2 = (jm + 1) % nm[:, None]
    on_edge = pm[rows, jm] + fm[..., None] * (pm[rows, j2] - pm[rows, jm])

    dev = _deviation(plan.incident, plan.face_normal, b,
                     [(m_ids, move_to - pm, mv), (m_ids, pr[rows, k] - pm, merge),
                      (m_ids[rows, jm], pr - on_edge, inner), (m_ids[rows, j2], pr - on_edge, inner)])
    # the retreat of M's border into its own faces that R's faces do not cover (zipper._propose)
    m_in, _ = _ring_inward(plan, m_ids, m_ids[rows, m_next], valid_m)
    r_in, r_normal = _ring_inward(plan, r_ids, r_ids[rows, nxt], valid_r)
    seg_in, seg_normal = r_in[rows, seg], r_normal[rows, seg]
    to_r, to_k = move_to - pm, pr[rows, k] - pm
    lost = [(uncovered(_retreat(m_in, m_prev, to_r)[mv], -to_r[mv], seg_in[mv], seg_normal[mv]), rows_of(mv)),
            (uncovered(_retreat(m_in, m_prev, to_k)[merge], -to_k[merge], seg_in[merge], seg_normal[merge]),
             rows_of(merge)),
            (uncovered(np.maximum(_dot(m_in[rows, jm], pr - on_edge), 0.0)[inner], (on_edge - pr)[inner],
                       r_in[inner], r_normal[inner]), rows_of(inner))]
    retreat = np.zeros(b)
    for value, row in lost:
        np.maximum.at(retreat, row, value)
    out: list[tuple | None] = []
    for i in range(b):
        if not ok[i]:
            out.append(None)
            continue
        mi, mm, ii = m_ids[i], merge[i], inner[i]
        at = seg[i, mv[i]]
        out.append((mi[mm], r_ids[i, k[i, mm]], mi[mv[i]], move_to[i, mv[i]],
                    (r_ids[i, at], r_ids[i, (at + 1) % nr[i]], frac[i, mv[i]], mi[mv[i]]),
                    (mi[jm[i, ii]], mi[j2[i, ii]], fm[i, ii], r_ids[i, ii]), float(dev[i]), float(retreat[i])))
    return out


def rows_of(mask: np.ndarray) -> np.ndarray:
    """The row of each True of a (b, l) mask, in row-major order."""
    return np.nonzero(mask)[0]


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("bij,bij->bi", x, y)


def _ring_inward(plan: ZipPlan, p: np.ndarray, q: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``zip_measures.edges_inward`` of the (b, l) ring edges p → q (zero where not valid)."""
    inward, normal = np.zeros(p.shape + (3,)), np.zeros(p.shape + (3,))
    inward[valid], normal[valid] = edges_inward(plan, p[valid], q[valid])
    return inward, normal


def _retreat(inward: np.ndarray, prev: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """(b, l) how far moving ring vertex j by delta[:, j] takes it into the faces of the ring
    edges on either side of it (j and prev[:, j]); 0 when it moves out of them."""
    rows = np.arange(len(inward))[:, None]
    return np.maximum(np.maximum(_dot(inward, delta), _dot(inward[rows, prev], delta)), 0.0)


def _arc(x: np.ndarray, y: np.ndarray, total: np.ndarray) -> np.ndarray:
    d = np.abs(x - y)
    return np.minimum(d, total - d)


def _first_per_r(close: np.ndarray, k: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Of the close M vertices of each row, the one nearest along R to each R vertex k
    (ties: the earliest), as ``zipper._propose`` picks them."""
    row, col = np.nonzero(close)
    order = np.lexsort((col, along[row, col], k[row, col], row))
    row, col = row[order], col[order]
    key = row * (k.max() + 1 if k.size else 1) + k[row, col]
    first = np.r_[True, key[1:] != key[:-1]] if len(key) else np.zeros(0, dtype=bool)
    out = np.zeros(close.shape, dtype=bool)
    out[row[first], col[first]] = True
    return out


def _deviation(incident, face_normal, b: int, parts) -> np.ndarray:
    """(b,) per row, the largest |delta · normal| over the faces around the vertices chosen
    by each part's mask (``zipper._off_surface_max``)."""
    start, face = incident
    out = np.zeros(b)
    for ids, delta, mask in parts:
        row, col = np.nonzero(mask)
        v = ids[row, col]
        lo, hi = start[v], start[v + 1]
        around = face[ranges(lo, hi)]
        owner = np.repeat(np.arange(len(v)), hi - lo)
        val = np.abs(np.einsum("ij,ij->i", face_normal[around], delta[row, col][owner]))
        np.maximum.at(out, row[owner], val)
    return out
