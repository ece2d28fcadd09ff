"""The float32 flat-shell fix: flat shells get a volume that is not negative once written."""

from __future__ import annotations

import numpy as np

from worker.repair.finish.shells import face_shells, flat_for_area, shell_areas, shell_volume_sums
from worker.repair.tolerances import FLOAT32_NOISE_STEPS


def orient_flat_shells(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Give flat shells a volume that is not negative when summed as written in float32.

    v : (n, 3) float64, already rounded to float32; f : (m, 3) int64; returns (m, 3) int64, the
    faces of flat shells reversed or rotated, the others as given.

    A flat shell (a stray facet and its back face, or a sliver a few float32 steps thick)
    has volume 0 up to rounding, and a negative sign would read as an inside-out solid. Reversing the shell fixes a thin
    sliver, not a facet and its twin (they swap roles): there the rounding depends on each
    face's first vertex, so faces are rotated to start at their smallest vertex id (a facet
    and its twin then cancel exactly), or else by one or two places, reversed or not,
    whichever first gives a volume ≥ 0 — summed both ways a reader may sum it: Σ(a·(b×c))/6
    and Σ(a·(b×c)/6), which round differently.
    """
    n, shell = face_shells(f, len(v))
    if n <= 1:
        return f
    area = shell_areas(v, f, shell, n)
    start = np.argmin(f, axis=1)
    rows = np.arange(len(f))[:, None]
    canonical = f[rows, (start[:, None] + np.arange(3)) % 3]
    out = f.copy()
    whole, per_face = shell_volume_sums(v, f, shell, n)
    volume = np.abs(whole)
    # rounding each corner to float32 moves it up to |x|·eps/2: a shell thinner than a few
    # such steps has a volume whose sign is rounding noise, whatever its shape
    noise = FLOAT32_NOISE_STEPS * area * float(np.abs(v).max()) * float(np.finfo(np.float32).eps)
    flat = flat_for_area(volume, area) | (volume < noise)
    pending = flat & ~((whole >= 0) & (per_face >= 0))
    rotations = [np.roll(canonical, -shift, axis=1) for shift in range(3)]
    trials = [f[:, ::-1], *rotations, *(r[:, ::-1] for r in rotations)]
    for trial in trials:
        if not np.any(pending):
            break
        whole, per_face = shell_volume_sums(v, trial, shell, n)
        ok = pending & (whole >= 0) & (per_face >= 0)
        out[ok[shell]] = trial[ok[shell]]
        pending &= ~ok
    return out
