"""Cracked drums: a cylinder whose side and caps were tessellated separately (the side with one
count around, each cap with another, each cap pulled in by the crack's gap), so no vertex is
shared, as syn_*_drums (shared/corpus/gen/make_cracked.py) builds them."""

from __future__ import annotations

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray]


def _ring(radius: float, n: int, z: float, centre: tuple[float, float]) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t), np.full(n, z)])


def _cap(radius: float, n: int, z: float, centre: tuple[float, float], up: bool) -> Mesh:
    """A fan around the centre; faces up (+z) or down."""
    v = np.vstack([[centre[0], centre[1], z], _ring(radius, n, z, centre)])
    i = np.arange(n)
    f = np.column_stack([np.zeros(n, np.int64), 1 + i, 1 + (i + 1) % n])
    return v, f if up else f[:, ::-1]


def _side(radius: float, height: float, centre: tuple[float, float], around: int, rings: int) -> Mesh:
    v = np.vstack([_ring(radius, around, height * k / rings, centre) for k in range(rings + 1)])
    i = np.arange(around)
    j = (i + 1) % around
    f = [np.vstack([np.column_stack([lo + i, lo + j, lo + around + j]),
                    np.column_stack([lo + i, lo + around + j, lo + around + i])])
         for lo in range(0, rings * around, around)]
    return v, np.vstack(f)


def cracked_drum(radius: float, height: float, centre: tuple[float, float] = (0.0, 0.0), *, around: int = 40,
                 caps: int = 29, gap: float = 0.02, flip_top: bool = False, side_hole: bool = False) -> Mesh:
    """A closed cylinder z in [0, height] with cracks of width ``gap`` along both rims (the caps shrunk,
    ``caps`` points on their rims against ``around`` on the side's, the side in 4 rings).
    ``flip_top``: the top cap's faces reversed (a flipped patch); ``side_hole``: the two triangles of
    one quad of the side's second ring dropped."""
    v_side, side = _side(radius, height, centre, around, 4)
    if side_hole:
        side = np.delete(side, [2 * around, 3 * around], axis=0)
    cap_b = _cap(radius - gap, caps, 0.0, centre, up=False)
    cap_t = _cap(radius - gap, caps, height, centre, up=True)
    top_faces = cap_t[1][:, ::-1] if flip_top else cap_t[1]
    v = np.vstack([v_side, cap_b[0], cap_t[0]])
    f = np.vstack([side, cap_b[1] + len(v_side), top_faces + len(v_side) + len(cap_b[0])])
    return v, f


def true_drum(radius: float, height: float, centre: tuple[float, float] = (0.0, 0.0), around: int = 40) -> Mesh:
    """The uncracked cylinder with the side's tessellation: the truth the repair should give back."""
    bottom, top = _ring(radius, around, 0.0, centre), _ring(radius, around, height, centre)
    i = np.arange(around)
    j = (i + 1) % around
    side = np.vstack([np.column_stack([i, j, around + j]), np.column_stack([i, around + j, around + i])])
    n = len(bottom) * 2
    centres = np.array([[centre[0], centre[1], 0.0], [centre[0], centre[1], height]])
    caps = np.vstack([np.column_stack([np.full(around, n), j, i]), np.column_stack([np.full(around, n + 1),
                                                                                     around + i, around + j])])
    return np.vstack([bottom, top, centres]), np.vstack([side, caps])
