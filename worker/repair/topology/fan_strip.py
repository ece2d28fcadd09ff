"""The strip that replaces a needle fan: Steiner points on its chord at float32 positions, the
chain and the chord zipped in order along it, and the across face made a fan over the split chord
(``needles``' docstring tells why and what is kept)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worker.repair.topology.needle_fans import Fan

# Positions tried along the chord for each Steiner point, for the float32 point nearest it.
SLIDE_SAMPLES = 1024


@dataclass(frozen=True)
class _Frame:
    """The fan's chord apex–chain[-1] and plane: origin (3,) the apex, chord (3,), its length and unit
    u, the plane's unit normal (the faces' as read), and the chain's coordinates along (k,) the chord
    and side (k,) across it (negative on the faces' side)."""

    origin: np.ndarray
    chord: np.ndarray
    length: float
    u: np.ndarray
    normal: np.ndarray
    along: np.ndarray
    side: np.ndarray


def strip_fan(v: np.ndarray, fan: Fan, q: int, flat: float, first_id: int,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Steiner points (s, 3), faces (t, 3) replacing the fan and its across face (apex, chain[-1], q),
    and which of them replace the across face (t,) bool; None when the chain lies off the fan's plane
    by more than ``flat``, or a new face would fold (non-positive area in the fan's plane, or in the
    across face's plane, with the Steiner points at their float32 values)."""
    frame = _fan_frame(v, fan, flat)
    if frame is None:
        return None
    picks = _steiner_picks(frame.along, frame.length)
    if len(picks) == 0:
        return None
    steiner = first_id + np.arange(len(picks))
    tris = _zip_chain_and_chord(fan, frame.along, picks, steiner)
    cut = np.concatenate([[fan.apex], steiner, [fan.chain[-1]]])
    fan_q = np.stack([cut[:-1], cut[1:], np.full(len(cut) - 1, q)], axis=1)
    points = _unfolding_points(v, fan, q, frame, picks, tris, steiner)
    if points is None:
        return None
    faces = np.concatenate([tris, fan_q])
    if fan.mirrored:
        faces = faces[:, ::-1]
    return points, faces, np.r_[np.zeros(len(tris), bool), np.ones(len(fan_q), bool)]


def _fan_frame(v: np.ndarray, fan: Fan, flat: float) -> _Frame | None:
    """The fan's frame, or None when its faces span no plane or the chain lies more than ``flat`` off it."""
    origin = v[fan.apex]
    chord = v[fan.chain[-1]] - origin
    length = float(np.linalg.norm(chord))
    u = chord / length
    rel = v[fan.chain] - origin
    along = rel @ u
    normal = np.cross(rel[:-1], rel[1:]).sum(axis=0)  # the faces' as read (backwards when mirrored)
    if not np.linalg.norm(normal) > 0:
        return None
    normal /= np.linalg.norm(normal)
    if np.abs(rel @ normal).max() > flat:
        return None
    side = rel @ np.cross(normal, u)
    return _Frame(origin, chord, length, u, normal, along, side)


def _steiner_picks(along: np.ndarray, length: float) -> np.ndarray:
    """The chain vertices whose feet on the chord become Steiner points: every r-th (r = ⌈√(k−1)⌉)
    of those strictly inside the chord."""
    k = len(along)
    r = int(math.ceil(math.sqrt(k - 1)))
    picks = np.arange(r, k - 1, r)
    return picks[(along[picks] > 0) & (along[picks] < length)]


def _zip_chain_and_chord(fan: Fan, along: np.ndarray, picks: np.ndarray, steiner: np.ndarray) -> np.ndarray:
    """The strip's faces (t, 3) between the chain and the chord's points (the apex, then the Steiner
    points), zipped in order along the chord; at a tie the chain vertex comes first."""
    chain = fan.chain
    k = len(chain)
    top = np.concatenate([[fan.apex], steiner])
    top_along = np.concatenate([[0.0], along[picks]])
    events = np.concatenate([along[1:], top_along[1:]])
    is_chain = np.concatenate([np.ones(k - 1, bool), np.zeros(len(picks), bool)])
    order = np.lexsort((~is_chain, events))
    is_chain = is_chain[order]
    i = np.cumsum(is_chain)  # chain index reached after each event
    j = np.cumsum(~is_chain)  # chord index reached after each event
    return np.where(is_chain[:, None],
                    np.stack([top[j], chain[i - 1], chain[np.minimum(i, k - 1)]], axis=1),
                    np.stack([top[np.maximum(j - 1, 0)], chain[i], top[np.minimum(j, len(top) - 1)]], axis=1))


def _unfolding_points(v: np.ndarray, fan: Fan, q: int, frame: _Frame, picks: np.ndarray, tris: np.ndarray,
                      steiner: np.ndarray) -> np.ndarray | None:
    """The Steiner points (s, 3) as float32 points next to the chord with which no face of the strip
    (in the fan's plane) nor of the across face's fan (in its plane) folds; None when none do.

    Float32 points, as the output stores them (the float32 round trip moves nothing here), the faces
    on both sides checked with them as they are; where the across face is nearly flat itself, points
    sliding up to a quarter of the chain's smallest step are tried too."""
    a, chain = fan.apex, fan.chain
    k = len(chain)
    origin, along, side = frame.origin, frame.along, frame.side
    local = np.full(int(steiner[-1]) + 1, -1, np.int64)  # vertex id -> index into (xs, ys)
    local[chain] = np.arange(k)
    local[steiner] = k + np.arange(len(picks))
    local[a] = k + len(picks)
    q_normal = np.cross(frame.chord, v[q] - origin)
    feet = origin + (along[picks] / frame.length)[:, None] * frame.chord
    for samples in (1, SLIDE_SAMPLES):
        points = _float32_near_line(feet, origin, frame.u, float(np.diff(along).min()) / 4, samples)
        xs = np.concatenate([along, (points - origin) @ frame.u, [0.0]])
        ys = np.concatenate([side, (points - origin) @ np.cross(frame.normal, frame.u), [0.0]])
        cut_points = np.concatenate([origin[None], points, v[chain[-1]][None]])
        q_area = np.cross(cut_points[1:] - cut_points[:-1], v[q] - cut_points[:-1]) @ q_normal
        # the chain in order along the chord and strictly on one side of it: the fan's polygon is
        # simple (even where its own faces fold over one another), and a strip of positive faces tiles it
        if side[:-1].max() < 0.0 and _area2d(xs, ys, local[tris]).min() > 0.0 and q_area.min() > 0.0:
            return points
    return None


_STEPS = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T


def _float32_near_line(points: np.ndarray, origin: np.ndarray, u: np.ndarray, reach: float, samples: int,
                       ) -> np.ndarray:
    """Per point (s, 3) on the line origin + t·u, the float32 point nearest the line among those one
    float32 step either way per axis around ``samples`` points within ``reach`` of it along the
    line (just the point itself when samples is 1), as float64: a line in general position passes
    far nearer some float32 points than others."""
    slide = np.linspace(-reach, reach, samples) if samples > 1 else np.zeros(1)
    near = (points[:, None] + slide[None, :, None] * u).astype(np.float32)  # (s, w, 3)
    up = np.nextafter(near, np.float32(np.inf)).astype(np.float64) - near
    down = near - np.nextafter(near, np.float32(-np.inf)).astype(np.float64)
    steps = _STEPS[None, None]
    cand = (near.astype(np.float64)[:, :, None] + np.where(steps > 0, up[:, :, None], down[:, :, None]) * steps
            ).reshape(len(points), -1, 3)
    rel = cand - origin
    off = rel - (rel @ u)[..., None] * u
    best = np.linalg.norm(off, axis=2).argmin(axis=1)
    return cand[np.arange(len(points)), best]


def _area2d(x: np.ndarray, y: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles tri (t, 3) of the points (x, y)."""
    ax, ay = x[tri[:, 0]], y[tri[:, 0]]
    return (x[tri[:, 1]] - ax) * (y[tri[:, 2]] - ay) - (x[tri[:, 2]] - ax) * (y[tri[:, 1]] - ay)
