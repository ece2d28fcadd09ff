"""The same cracked part in millimetres, inches and metres repairs alike (issue 11).

The length defaults are the paper's millimetres (s = 0.1 mm, §8), scaled by the part's size
outside 2–200 mm only to the range's end: a 30 mm box written in metres (0.03 units, s = 1.5 mm)
or in inches (1.2 units, s = 1.5 mm) was sampled coarser than its own ~0.6 mm border edges. Where
the typical border edge holds fewer than two steps, s is a tenth of it (match/scale.py), so there
the repair is the same in either unit.

Fixture: a box whose six sides are meshed each on its own grid, no vertex shared between
sides: every edge of the box a zero-width crack full of T-junctions, ~0.5–0.8 mm border edges.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport

SIZE = np.array([30.0, 20.0, 15.0])
CELLS_PER_30MM = (37, 41, 43, 47, 53, 59)  # each side its own density: T-junctions along every edge
UNITS = {"mm": 1.0, "inch": 1 / 25.4, "metre": 1e-3}


def _grid(origin: np.ndarray, u: np.ndarray, v: np.ndarray, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """origin + [0, 1] u + [0, 1] v as an nu × nv grid of quads, two triangles each (normal u × v)."""
    a, b = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    points = origin + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    p, q, r, s = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return points, np.concatenate([np.stack([p, q, r], 1), np.stack([p, r, s], 1)])


def tjunction_box() -> tuple[np.ndarray, np.ndarray]:
    ex, ey, ez = np.diag(SIZE)
    o = np.zeros(3)
    sides = [(o, ey, ex), (o + ez, ex, ey), (o, ex, ez), (o + ey, ez, ex), (o, ez, ey), (o + ex, ey, ez)]
    vertices, faces, n = [], [], 0
    for (origin, u, v), cells in zip(sides, CELLS_PER_30MM, strict=True):
        p, f = _grid(origin, u, v, *(max(1, round(cells * np.linalg.norm(w) / 30.0)) for w in (u, v)))
        vertices.append(p)
        faces.append(f + n)
        n += len(p)
    return np.vstack(vertices), np.vstack(faces)


@functools.cache
def _repaired(unit: str) -> tuple[np.ndarray, np.ndarray, float]:
    """The repair of the box in that unit, its vertices back in millimetres, and its s in mm."""
    v, f = tjunction_box()
    k = UNITS[unit]
    out = repair_arrays(v * k, f, InputReport(format="test"), params=RepairParams())
    assert out.report.status == "repaired"
    return out.vertices / k, out.faces, out.report.parameters["discretization"].value / k


def _euler(faces: np.ndarray) -> int:
    edges = np.unique(np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    return len(np.unique(faces)) - len(edges) + len(faces)


@pytest.mark.parametrize("unit", list(UNITS))
def test_cracked_box_repairs_alike_in_every_unit(unit):
    v, f, _ = _repaired(unit)
    mm_v, mm_f, _ = _repaired("mm")
    diag = float(np.linalg.norm(SIZE))
    edges, counts = np.unique(np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0, return_counts=True)
    assert np.all(counts == 2)  # closed, manifold
    assert _euler(f) == _euler(mm_f) == 2  # one sphere-like shell, as in millimetres
    signed = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    assert signed == pytest.approx(float(np.prod(SIZE)), rel=1e-6)
    off_box = np.minimum(np.abs(v), np.abs(v - SIZE)).min(axis=1)  # every vertex on the box's surface
    assert off_box.max() <= 1e-6 * diag
    assert len(crossing_pairs(v, f, tol=1e-9 * diag)) == 0  # metres on main: 859 crossing pairs


def test_inch_and_metre_files_get_the_same_repair():
    # both are finer than s in their unit's size-scaled default: s is a tenth of the typical border edge
    # in both, the same length, so the same footprints, matches and stitch (main: 12,856 and 13,080 faces)
    in_v, in_f, in_s = _repaired("inch")
    m_v, m_f, m_s = _repaired("metre")
    assert in_s == pytest.approx(m_s, rel=1e-6)
    assert len(in_f) == len(m_f)
