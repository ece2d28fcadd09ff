"""Orient every closed shell outward, with cavities inward, and measure each shell.

After gap filling each shell is closed and consistently oriented, but its global sign is
arbitrary: the selection (§5.3) decides only relative orientations. A shell nested inside
an odd number of other shells bounds a cavity and must face inward; every other shell
faces outward. Nesting is decided by the generalized winding number of a shell's
vertices with respect to each other shell; shells that interpenetrate (some vertices in,
some out) are not nested: both face outward, their union is the solid.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from worker.repair.geometry import (
    MeshMeasures,
    mesh_volume_and_area,
    six_volumes_and_areas,
    six_volumes_rowwise,
    triangle_areas,
    triangle_volumes_areas,
)
from worker.repair.tolerances import INSIDE_WINDING, MIN_SHELL_COMPACTNESS, NESTED_FRACTION, SAMPLES_PER_SHELL
from worker.repair.topology.adjacency import canonical_labels
from worker.repair.topology.components import connected_labels

# Shells whose candidate holders are found at once (a block × all shells of booleans).
HELD_BLOCK = 256


@dataclass(frozen=True)
class ShellOrientation:
    """faces : (m, 3) int64, shells reversed where needed; shell : (m,) int64 shell id per face."""

    faces: np.ndarray
    shell: np.ndarray
    n_shells: int
    shell_volume: np.ndarray  # (s,) signed volume after orienting
    shell_area: np.ndarray  # (s,)
    face_area: np.ndarray  # (m,)
    nesting_depth: np.ndarray  # (s,) number of shells containing each shell
    reversed_shells: tuple[int, ...]
    # one shell left as it was: its volume and area as verification sums them (the same pass serves both)
    measures: MeshMeasures | None = None


def face_shells(faces: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Shells = face components joined through shared vertices (as the scorer counts them).

    returns : (s, (m,) int64 shell of each face), shells numbered by their smallest face
    """
    m = len(faces)
    if m == 0:
        return 0, np.zeros(0, dtype=np.int64)
    # each face joins its first vertex to the other two: components on the vertices label the faces
    n, labels = connected_labels(np.repeat(faces[:, 0], 2), faces[:, 1:].reshape(-1), n_vertices)
    shell = canonical_labels(n, labels[faces[:, 0]])
    return int(shell.max()) + 1, shell  # unreferenced vertices are components without a face


def shell_volumes(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, n: int) -> np.ndarray:
    return shell_volume_sums(vertices, faces, shell, n)[0]


def shell_volume_sums(v: np.ndarray, f: np.ndarray, shell: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each shell's signed volume summed both ways, row-wise as readers do: (Σ(a·(b×c))/6,
    Σ(a·(b×c)/6)), (n,) each. The two round differently; a flat shell is kept only when
    both are ≥ 0 (``pipeline``)."""
    six = six_volumes_rowwise(v, f)
    return np.bincount(shell, weights=six, minlength=n) / 6.0, np.bincount(shell, weights=six / 6.0, minlength=n)


def flat_for_area(volume: np.ndarray, area: np.ndarray) -> np.ndarray:
    """(s,) bool: shells of these volumes and areas that enclose no volume for their area (a sheet
    closed by its own back faces, a sliver)."""
    return np.abs(volume) < MIN_SHELL_COMPACTNESS * area ** 1.5


def shell_areas(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, n: int) -> np.ndarray:
    return np.bincount(shell, weights=triangle_areas(vertices, faces), minlength=n)


def shell_boxes(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box of each shell: (lo (n, 3), hi (n, 3)), from its vertices."""
    vertex_shell = np.full(len(vertices), -1, dtype=np.int64)
    vertex_shell[faces.ravel()] = np.repeat(shell, 3)
    used = np.flatnonzero(vertex_shell >= 0)
    order = used[np.argsort(vertex_shell[used], kind="stable")]
    starts = np.searchsorted(vertex_shell[order], np.arange(n))
    return np.minimum.reduceat(vertices[order], starts), np.maximum.reduceat(vertices[order], starts)


def winding_numbers(points: np.ndarray, tri: np.ndarray, chunk: int = 8192) -> np.ndarray:
    """Generalized winding number of each point (k,3) w.r.t. triangles (t,3,3) (van Oosterom–Strackee)."""
    total = np.zeros(len(points))
    for start in range(0, len(tri), chunk):
        total += _solid_angles(points, tri[start : start + chunk])
    return total / (4.0 * np.pi)


def _solid_angles(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    a = tri[None, :, 0, :] - points[:, None, :]
    b = tri[None, :, 1, :] - points[:, None, :]
    c = tri[None, :, 2, :] - points[:, None, :]
    la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
    det = np.einsum("kti,kti->kt", a, np.cross(b, c))
    den = (
        la * lb * lc
        + np.einsum("kti,kti->kt", a, b) * lc
        + np.einsum("kti,kti->kt", b, c) * la
        + np.einsum("kti,kti->kt", c, a) * lb
    )
    # a point in a face's plane (det exactly 0, of either sign) takes the face's principal value, 0: the
    # mean of its two sides, so a vertex lying on the holder's face has winding number 1/2 (on it),
    # not 1 or 0 by the sign of a zero (arctan2(+-0, den < 0) = +-pi)
    return 2.0 * np.where(det == 0.0, 0.0, np.arctan2(det, den)).sum(axis=1)


def _sample_vertices(faces: np.ndarray, shell: np.ndarray, n_shells: int) -> list[np.ndarray]:
    """Up to ``SAMPLES_PER_SHELL`` of each shell's vertices, evenly spread over their sorted ids."""
    key = np.unique(shell[:, None] * (int(faces.max(initial=0)) + 1) + faces)
    owner, verts = np.divmod(key, int(faces.max(initial=0)) + 1)
    bounds = np.searchsorted(owner, np.arange(n_shells + 1))
    out = []
    for s in range(n_shells):
        mine = verts[bounds[s] : bounds[s + 1]]
        if len(mine) > SAMPLES_PER_SHELL:
            mine = mine[np.linspace(0, len(mine) - 1, SAMPLES_PER_SHELL).astype(np.int64)]
        out.append(mine)
    return out


def orient_shells_outward(
    vertices: np.ndarray, faces: np.ndarray, shells: tuple[int, np.ndarray] | None = None,
    terms: tuple[np.ndarray, np.ndarray] | None = None,
) -> ShellOrientation:
    """Reverse shells so that outer shells have positive and cavities negative volume.

    vertices : (n, 3) float64; faces : (m, 3) int64, each shell closed and consistently oriented.
    shells : ``face_shells(faces, n)`` if the caller knows it (the face components of a mesh
        whose every vertex has one fan are its shells)
    terms : ``six_volumes_and_areas(vertices, faces)`` if the caller has it (used for one shell)
    """
    n_shells, shell = shells if shells is not None else face_shells(faces, len(vertices))
    whole: tuple[float, float] | None = None
    if n_shells == 1:  # the shell is the mesh: its sums are verification's (``signed_volume_and_area``)
        six, area_f = terms if terms is not None else six_volumes_and_areas(vertices, faces)
        whole = mesh_volume_and_area(six, area_f)
        volume, area = np.array([whole[0]]), np.array([whole[1]])
    else:
        six, area_f = triangle_volumes_areas(vertices, faces)
        volume = np.bincount(shell, weights=six, minlength=n_shells) / 6.0
        area = np.bincount(shell, weights=area_f, minlength=n_shells)
    depth = _nesting_depths(vertices, faces, shell, volume) if n_shells > 1 else np.zeros(n_shells, np.int64)
    want_positive = depth % 2 == 0
    flip = (volume < 0) == want_positive
    out = faces
    if flip.any():
        flip_faces = flip[shell]
        out = faces.copy()
        out[flip_faces] = out[flip_faces][:, ::-1]
    volume = np.where(flip, -volume, volume)
    return ShellOrientation(
        faces=out,
        shell=shell,
        n_shells=n_shells,
        shell_volume=volume,
        shell_area=area,
        face_area=area_f,
        nesting_depth=depth,
        reversed_shells=tuple(int(s) for s in np.flatnonzero(flip)),
        measures=MeshMeasures(vertices, faces, *whole) if whole is not None and not flip.any() else None,
    )


def _could_hold(lo: np.ndarray, hi: np.ndarray, size: np.ndarray) -> Iterator[tuple[int, np.ndarray]]:
    """(j, held (s,) bool) for each shell j of some size: the shells it could hold, smaller and with their
    box [lo, hi] (s, 3) inside j's; computed for HELD_BLOCK shells j at a time, axis by axis."""
    rows = np.flatnonzero(size > 0)
    for start in range(0, len(rows), HELD_BLOCK):
        block = rows[start:start + HELD_BLOCK]
        held = size[None, :] < size[block, None]
        for k in range(3):
            held &= (lo[None, :, k] >= lo[block, None, k]) & (hi[None, :, k] <= hi[block, None, k])
        yield from zip(block.tolist(), held, strict=True)


def _nesting_depths(vertices: np.ndarray, faces: np.ndarray, shell: np.ndarray, volume: np.ndarray) -> np.ndarray:
    """Number of shells holding each shell: (s,) int64 (winding numbers of sampled vertices)."""
    n_shells = len(volume)
    lo, hi = shell_boxes(vertices, faces, shell, n_shells)
    depth = np.zeros(n_shells, dtype=np.int64)
    size = np.abs(volume)
    samples: list[np.ndarray] | None = None
    for j, held in _could_hold(lo, hi, size):
        candidates = np.flatnonzero(held)
        if len(candidates) == 0:
            continue
        samples = _sample_vertices(faces, shell, n_shells) if samples is None else samples
        holder = vertices[faces[shell == j]]
        # each candidate's first sample first: with it outside, can the rest still reach the fraction?
        count = np.array([len(samples[i]) for i in candidates])
        first = winding_numbers(vertices[[samples[i][0] for i in candidates]], holder) * np.sign(volume[j])
        candidates = candidates[(np.abs(first) > INSIDE_WINDING) | ((count - 1) / count >= NESTED_FRACTION)]
        if len(candidates) == 0:
            continue
        owner = np.repeat(np.arange(len(candidates)), [len(samples[i]) for i in candidates])
        w = winding_numbers(vertices[np.concatenate([samples[i] for i in candidates])], holder) * np.sign(volume[j])
        inside = np.bincount(owner, weights=np.abs(w) > INSIDE_WINDING) / np.bincount(owner)
        depth[candidates[inside >= NESTED_FRACTION]] += 1
    return depth
