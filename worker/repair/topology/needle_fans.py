"""Find the needle fans of a mesh: runs of needle faces around one apex, each sharing a ray with
the next (``needles`` re-strips them; its docstring tells the shape)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# A face is a needle when its width (twice its area over its longest edge) is below this share
# of that edge: the fans' faces are ~1e-7, a well-shaped mesh's slenderest faces ~1e-2.
NEEDLE_ASPECT = 1e-3
# Fans of fewer faces are left as they are: their k² pairs are few.
MIN_FAN_FACES = 8


@dataclass(frozen=True)
class Fan:
    """apex, chain (k,) vertex ids with faces (apex, chain[i], chain[i+1]) (k−1,), mirrored when the
    fan's chord is apex–chain[0] (the chain is then reversed and every face reads backwards)."""

    apex: int
    chain: np.ndarray
    faces: np.ndarray
    mirrored: bool


def find_fans(v: np.ndarray, f: np.ndarray) -> list[Fan]:
    """The fans of MIN_FAN_FACES needles or more: runs of needles around one apex, each sharing the
    ray apex–chain[i] with the next (list ranking by pointer doubling, no walk over the faces)."""
    needle, apex_corner = _needles(v, f)
    if len(needle) < MIN_FAN_FACES:
        return []
    rows = np.arange(len(needle))
    apex = f[needle, apex_corner]
    x = f[needle, (apex_corner + 1) % 3]
    y = f[needle, (apex_corner + 2) % 3]
    n = len(v)
    key_x, key_y = apex * n + x, apex * n + y
    order = np.argsort(key_x, kind="stable")
    pos = np.clip(np.searchsorted(key_x[order], key_y), 0, len(order) - 1)
    nxt = np.where(key_x[order][pos] == key_y, order[pos], -1)  # the needle across the ray apex–y
    has_prev = np.zeros(len(needle), bool)
    has_prev[nxt[nxt >= 0]] = True
    # distance to the end of each run and the run's last needle, by doubling
    dist = (nxt >= 0).astype(np.int64)
    last = np.where(nxt >= 0, nxt, rows)
    jump = last.copy()
    for _ in range(int(math.ceil(math.log2(len(needle) + 1)))):
        more = nxt[jump] >= 0
        dist = dist + np.where(more, dist[jump], 0)
        jump = np.where(more, jump[jump], jump)
        last = jump
    # a cycle of needles (a whole fan round a vertex) has no start: it is left alone
    start = ~has_prev
    run = np.full(len(needle), -1, np.int64)
    run_of_start = np.flatnonzero(start)
    run[run_of_start] = run_of_start
    head_of_last = np.full(len(needle), -1, np.int64)
    head_of_last[last[run_of_start]] = run_of_start
    run = head_of_last[last]
    out = []
    sizes = np.bincount(run[run >= 0], minlength=len(needle))
    for head in np.flatnonzero(sizes >= MIN_FAN_FACES):
        mine = np.flatnonzero(run == head)
        mine = mine[np.argsort(-dist[mine], kind="stable")]
        chain = np.concatenate([x[mine], y[mine[-1:]]])
        if len(np.unique(chain)) != len(chain):
            continue
        a = int(apex[head])
        # the chord is the ray to the farthest chain vertex: the faces before it and those after it
        # (read backwards) are two fans along that one chord
        far = int(np.linalg.norm(v[chain] - v[a], axis=1).argmax())
        for part in (_fan(v, a, chain[:far + 1], needle[mine[:far]], False),
                     _fan(v, a, chain[far:][::-1], needle[mine[far:]][::-1], True)):
            if part is not None:
                out.append(part)
    out.sort(key=lambda fan: -len(fan.faces))
    return out


def _needles(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Needle faces (k,) and, per needle, the corner opposite its shortest edge (the fan's apex).

    Edge j runs corner j -> j+1. Computed one coordinate column at a time (the arithmetic of
    ``np.linalg.norm`` and ``np.cross`` on (m, 3, 3) corner arrays, in the same order, without
    building them: a clean 1M-face mesh has no needle and paid ~0.9 s of CPU for the arrays)."""
    corner = [np.asarray(f[:, j]) for j in range(3)]
    column = [np.ascontiguousarray(v[:, i]) for i in range(3)]
    edges = []  # edges[j][i]: coordinate i of edge j
    for j in range(3):
        head, tail = corner[(j + 1) % 3], corner[j]
        edges.append([column[i][head] - column[i][tail] for i in range(3)])
    length = [np.sqrt(_squared_norm(e)) for e in edges]
    (ax, ay, az), (bx, by, bz) = edges[0], edges[1]
    area2 = np.sqrt(_squared_norm([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx]))
    longest = np.maximum(np.maximum(length[0], length[1]), length[2])
    needle = np.flatnonzero((area2 < NEEDLE_ASPECT * longest ** 2) & (longest > 0))
    shortest = np.stack([x[needle] for x in length], axis=1).argmin(axis=1)
    return needle, (shortest + 2) % 3


def _squared_norm(xyz: list[np.ndarray]) -> np.ndarray:
    """x² + y² + z², summed in that order (as ``np.linalg.norm`` reduces a row of three)."""
    x, y, z = xyz
    out = x * x
    out += y * y
    out += z * z
    return out


def _fan(v: np.ndarray, apex: int, chain: np.ndarray, faces: np.ndarray, mirrored: bool) -> Fan | None:
    """The fan's start that runs in order along its chord, if it has MIN_FAN_FACES faces."""
    chain = _simple_prefix(v[chain] - v[apex], chain)
    if len(chain) <= MIN_FAN_FACES:
        return None
    return Fan(apex, chain, faces[:len(chain) - 1], mirrored)


def _simple_prefix(rel: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """The longest start of the chain (rel (k, 3) its points from the apex) that runs strictly
    forward along the ray to its own last vertex and, but for that vertex, strictly on one side of
    it (in the plane of the faces): the fan's polygon is then simple, whatever its faces do."""
    end = len(chain) - 1
    while end > 0:
        normal = np.cross(rel[:end], rel[1:end + 1]).sum(axis=0)
        size = np.linalg.norm(normal)
        u = rel[end] / np.linalg.norm(rel[end])
        if not size > 0:
            return chain[:1]
        along = rel[:end + 1] @ u
        side = rel[:end] @ np.cross(normal / size, u)
        back = np.flatnonzero(np.diff(along) <= 0)  # vertex back[0] + 1 steps back: end before it
        touch = np.flatnonzero(side >= 0)  # vertex touch[0] reaches the ray: it can end the chain
        cut = min(int(back[0]) if len(back) else end, int(touch[0]) if len(touch) else end)
        if along[0] >= 0 and cut == end:
            return chain[:end + 1]
        end = cut if cut < end else 0
    return chain[:1]
