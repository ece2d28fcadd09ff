"""manifold3d's level set, the one place solidify touches manifold3d (verification stays in
``finish/verify.py``): a field on ``lattice.Lattice`` in, a closed oriented mesh out."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from worker.repair.solidify.lattice import Field, Lattice, lookup


def extract_level_set(lattice: Lattice, field: Field) -> tuple[np.ndarray, np.ndarray]:
    """The zero level of ``field`` (positive inside): vertices (n, 3) float64, faces (m, 3) int64,
    outward. Raises RuntimeError when this manifold3d samples another lattice than ``Lattice``
    describes (the lookup would then read wrong values)."""
    import manifold3d

    if not _lattice_agrees():
        raise RuntimeError("manifold3d's level set samples another lattice than lattice.Lattice")
    solid = manifold3d.Manifold.level_set(lookup(lattice, field), lattice.bounds, lattice.edge)
    mesh = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    return np.ascontiguousarray(vertices), np.asarray(mesh.tri_verts, dtype=np.int64).reshape(-1, 3)


@lru_cache(maxsize=1)
def _lattice_agrees() -> bool:
    """Whether the installed manifold3d calls the field at exactly ``Lattice``'s points (a 4×5×6
    probe: each point once, no other)."""
    import manifold3d

    lattice = Lattice(np.zeros(3), np.array([3.0, 4.4, 5.5]), 1.0)
    seen: list[tuple[float, float, float]] = []

    def record(x: float, y: float, z: float) -> float:
        seen.append((x, y, z))
        return -1.0

    manifold3d.Manifold.level_set(record, lattice.bounds, lattice.edge)
    expected = [np.stack(np.meshgrid(*lattice.axes(c), indexing="ij"), axis=-1).reshape(-1, 3) for c in (False, True)]
    want = np.unique(np.concatenate(expected), axis=0)
    got = np.unique(np.array(seen), axis=0)
    return len(seen) == len(want) and np.array_equal(want, got)
