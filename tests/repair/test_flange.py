"""Folds over a plane flat only to its noise (match/flange.py, issue 11: syn_s2_026, syn_s3_026).

A block with one rounded vertical edge, each face meshed on its own with jittered points: the
fillet's two chords meet the bottom and the top along an arc the planes cut into many. The fill
between chord and arc lies on the planes' flange facing the other way; unfold.py's plane test
(1e-6 of the diagonal) misses it under the jitter, and triangles with every corner on the arc have
no corner to lift. The union cancelled fold and flange, cutting both planes back to the chords:
their sagitta, 1.25e-2 of the diagonal, off the input.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.curved_parts import filleted_block, filleted_block_volume
from tests.repair.test_unfold import _input_to_output
from worker.repair.match.flange import FLAT, tent_noisy_folds
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport

JITTER = 1.2e-3  # 2e-5 of the block's diagonal, as the generator's jitter_mm on syn_s2_026


@pytest.mark.parametrize("seed", [0, 1])
def test_jittered_planes_keep_their_rim_where_the_fillet_is_coarser(seed):
    v, f = filleted_block(jitter=JITTER, seed=seed)
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    check = out.report.verification
    assert out.report.status == "repaired"
    assert check.watertight and check.manifold3d_ok and check.shells == 1
    # main: 1.25e-2, the planes cut back to the fillet's chords
    assert _input_to_output(v, f, out.vertices, out.faces) < 1e-4
    assert len(crossing_pairs(out.vertices, out.faces)) == 0
    # the fillet's two chords cut 0.5 % off the true solid; nothing else is lost
    assert abs(check.volume / filleted_block_volume() - 1) < 0.006


def test_exact_planes_are_left_to_unfold():
    v, f = filleted_block()
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams(remove_intersections=False))
    assert not any("noise" in r.reason for r in out.report.removed)


def _jittered_fold() -> tuple[np.ndarray, np.ndarray, int]:
    """A fan disk in z ≈ 0 facing -z (points jittered by 1e-3 in z), the wall below one of its
    border chords, and two fill triangles over the disk between that chord's ends and the disk's
    arc points, each with every corner on the disk. Input faces first."""
    rng = np.random.default_rng(3)
    t = 2 * np.pi * np.arange(12) / 12
    disk = np.c_[10 * np.cos(t), 10 * np.sin(t), rng.uniform(-1e-3, 1e-3, 12)]
    v = np.vstack([disk, [[0.0, 0.0, 0.0]], [[9.0, 3.0, -5.0]]])
    k = np.arange(12)
    fan = np.stack([np.full(12, 12), (k + 1) % 12, k], -1)  # facing -z
    wall = [[0, 3, 13]]  # below the chord from 0° to 90°, skipping the arc points at 30° and 60°
    fill = [[3, 0, 1], [3, 1, 2]]  # over the disk's faces (0, 1, 12), (1, 2, 12), facing +z
    return v, np.vstack([fan, wall, fill]).astype(np.int64), len(fan) + 1


def test_noisy_plane_is_flattened_and_the_folds_edge_in_it_split_raised():
    v, f, n_input = _jittered_fold()
    out = tent_noisy_folds(v, f, n_input)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    assert out.folds == 2 and out.splits == 1  # the diagonal (3, 1) between arc points, not the disk's edges
    disk = out.vertices[:13]
    centred = disk - disk.mean(axis=0)
    assert np.linalg.svd(centred, compute_uv=False)[2] < 1e-9  # the disk's points on one plane
    assert np.abs(disk - v[:13]).max() <= FLAT * diag
    mid = out.vertices[len(v)]
    assert np.allclose(mid[:2], (v[3, :2] + v[1, :2]) / 2) and mid[2] < (disk[1, 2] + disk[3, 2]) / 2 - 1e-6 * diag  # raised to the wall's side
    assert len(out.faces) == len(f) + 2  # both fills split in two
