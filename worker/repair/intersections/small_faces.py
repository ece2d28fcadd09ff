"""The segment pairs of the faces crossed by a few segments, all such faces at once: which end of
one segment lies within tolerance of the other (a T-contact) and which pairs cross properly in the
face's projection (triple_points.register_crossings' triple points), as events in the order the face-by-face
pass met them, so that replaying them builds the same registries.

The distances are computed in bulk; where one lies so near the tolerance that a different order of
sums could put it on the other side, it is computed again as the face-by-face pass did (``point_segment``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import F64, I64

# A bulk distance this close to the tolerance (relative to the coordinates' size) is computed again
# one pair at a time: far above the rounding of a few products summed in another order.
RECHECK = 1e-9


@dataclass(frozen=True)
class Contact:
    """End point p of one segment lies within tolerance of segment target (of the pair sa, sb)."""

    target: int
    p: int
    sa: int
    sb: int


@dataclass(frozen=True)
class Cross:
    """Segments sa and sb cross properly, at fraction ta of sa."""

    sa: int
    sb: int
    ta: float


def point_segment(p: F64, a: F64, b: F64) -> tuple[float, float]:
    """Distance from p to segment ab and the parameter of the foot along it."""
    d = b - a
    ll = float(d @ d)
    t = float((p - a) @ d) / ll if ll > 0 else 0.0
    foot = a + d * min(max(t, 0.0), 1.0)
    return float(np.linalg.norm(p - foot)), t


def small_face_events(coords: F64, segs_of: list[list[int]], axes: I64, p0: I64, p1: I64,
                      reach: float) -> list[list[Contact | Cross]]:
    """For each face (its segments segs_of[i], its projection's axes (faces, 2)): the events of its
    segment pairs (a < b in its list) that share no end, pair by pair: the T-contacts of the ends of
    b on a, a's ends on b (within reach), else a proper crossing."""
    events: list[list[Contact | Cross]] = [[] for _ in segs_of]
    pairs = [(i, s[a], s[b]) for i, s in enumerate(segs_of) for a in range(len(s)) for b in range(a + 1, len(s))]
    if not pairs:
        return events
    face, sa, sb = (np.asarray(c, np.int64) for c in zip(*pairs, strict=True))
    a0, a1, b0, b1 = p0[sa], p1[sa], p0[sb], p1[sb]
    apart = ~((a0 == b0) | (a0 == b1) | (a1 == b0) | (a1 == b1))
    face, sa, sb, a0, a1, b0, b1 = (x[apart] for x in (face, sa, sb, a0, a1, b0, b1))
    # the four ends against the other segment, in the face-by-face pass's order
    checks = ((b0, a0, a1, sa), (b1, a0, a1, sa), (a0, b0, b1, sb), (a1, b0, b1, sb))
    near = np.stack([_within(coords, p, s, e, reach) for p, s, e, _ in checks], axis=1)
    touch = np.asarray(near.any(axis=1), bool)
    cross, ta = _crossing(coords, axes[face], a0, a1, b0, b1)
    cross &= ~touch
    for r in np.flatnonzero(touch | cross).tolist():
        i, fa, fb = int(face[r]), int(sa[r]), int(sb[r])
        if not touch[r]:
            events[i].append(Cross(fa, fb, float(ta[r])))
            continue
        for k in np.flatnonzero(near[r]).tolist():
            p, _, _, target = checks[k]
            events[i].append(Contact(int(target[r]), int(p[r]), fa, fb))
    return events


def _within(coords: F64, p: I64, a: I64, b: I64, reach: float) -> np.ndarray:
    """(n,) is point p within reach of segment ab (``point_segment``'s distance)?"""
    q, s, e = coords[p], coords[a], coords[b]
    d = e - s
    ll = _dot(d, d)
    t = np.where(ll > 0, _dot(q - s, d) / np.where(ll > 0, ll, 1.0), 0.0)
    off = q - (s + d * np.clip(t, 0.0, 1.0)[:, None])
    dist = np.sqrt(_dot(off, off))
    scale = np.abs(q).max(axis=1) + np.abs(s).max(axis=1) + np.abs(e).max(axis=1)
    inside = dist <= reach
    for r in np.flatnonzero(np.abs(dist - reach) <= RECHECK * scale).tolist():
        inside[r] = point_segment(q[r], s[r], e[r])[0] <= reach
    return inside


def _dot(x: F64, y: F64) -> F64:
    return (x[:, 0] * y[:, 0] + x[:, 1] * y[:, 1]) + x[:, 2] * y[:, 2]  # type: ignore[no-any-return]


def _crossing(coords: F64, axes: I64, a0: I64, a1: I64, b0: I64, b1: I64) -> tuple[np.ndarray, F64]:
    """(n,) do segments a and b cross properly in the projection on axes (n, 2), and (n,) the
    fraction along a where they do (the face-by-face pass's orientation tests, element by element)."""
    rows = np.arange(len(a0))
    x = [coords[p][rows, axes[:, 0]] for p in (a0, a1, b0, b1)]
    y = [coords[p][rows, axes[:, 1]] for p in (a0, a1, b0, b1)]
    dax, day = x[1] - x[0], y[1] - y[0]
    dbx, dby = x[3] - x[2], y[3] - y[2]
    o1 = dax * (y[2] - y[0]) - day * (x[2] - x[0])
    o2 = dax * (y[3] - y[0]) - day * (x[3] - x[0])
    o3 = dbx * (y[0] - y[2]) - dby * (x[0] - x[2])
    o4 = dbx * (y[1] - y[2]) - dby * (x[1] - x[2])
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return cross, np.where(cross, o3 / np.where(cross, o3 - o4, 1.0), 0.0)
