"""Two overlapping drums with cracked rims (and a flipped cap, a hole in a side): the repair gives
their union, with no input surface kept as flat shells inside it (the drums of the synthetic set)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.drums import cracked_drum, true_drum
from tests.repair.intersections.helpers import (
    assert_solid,
    crossing_face_pairs,
    point_to_surface,
    surface_samples,
    to_manifold64,
)
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport


def _union_of_truths(*drums: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    solid = to_manifold64(*drums[0])
    for d in drums[1:]:
        solid = solid + to_manifold64(*d)
    mesh = solid.to_mesh()
    return np.asarray(mesh.vert_properties, np.float64)[:, :3], np.asarray(mesh.tri_verts, np.int64)


@pytest.mark.parametrize("flip_top, side_hole", [(False, False), (True, False), (True, True)],
                         ids=["cracked", "flipped_cap", "flipped_cap_and_hole"])
def test_repair_of_overlapping_cracked_drums_gives_their_union(flip_top, side_hole):
    a = dict(radius=10.0, height=8.0, centre=(0.0, 0.0))
    b = dict(radius=9.0, height=6.0, centre=(12.0, 3.0))
    va, fa = cracked_drum(**a, flip_top=flip_top, side_hole=side_hole)
    vb, fb = cracked_drum(**b, around=44, caps=31, flip_top=flip_top)
    vb = vb + (0.0, 0.0, 0.7)
    out = repair_arrays(np.vstack([va, vb]), np.vstack([fa, fb + len(va)]), InputReport(format="test"),
                        params=RepairParams())
    r = out.report
    assert r.verification.watertight and r.verification.manifold3d_ok
    assert r.verification.shells == 1  # no piece of drum B's surface kept as a flat shell inside drum A
    assert_solid(out.vertices, out.faces)
    assert crossing_face_pairs(out.vertices, out.faces) == 0
    ta, tb = true_drum(**a), true_drum(**b, around=44)
    vt, ft = _union_of_truths(ta, (tb[0] + (0.0, 0.0, 0.7), tb[1]))
    diag = float(np.linalg.norm(np.ptp(vt, axis=0)))
    assert r.verification.volume == pytest.approx(to_manifold64(vt, ft).volume(), rel=5e-3)
    # both ways within a few crack widths of the union of the true drums
    assert point_to_surface(surface_samples(out.vertices, out.faces, 4000), vt, ft).max() < 2e-3 * diag
    assert point_to_surface(surface_samples(vt, ft, 4000), out.vertices, out.faces).max() < 2e-3 * diag
