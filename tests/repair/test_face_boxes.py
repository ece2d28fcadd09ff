"""FaceBoxes.near: the two-tree pass finds the same (query, face) pairs, in the same order, as the box
test pair by pair and as one ball query per box."""

import numpy as np
import pytest

from worker.repair.finish import face_boxes
from worker.repair.finish.face_boxes import FaceBoxes


def _boxes(rng: np.random.Generator, n: int, size: float) -> tuple[np.ndarray, np.ndarray]:
    centre = rng.uniform(0.0, 1.0, (n, 3))
    half = size * rng.uniform(0.1, 1.0, (n, 3))
    return centre - half, centre + half


def _mesh_of(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles whose boxes are exactly [lo, hi]: corners lo, hi and a mix of the two."""
    mid = np.column_stack([lo[:, 0], hi[:, 1], lo[:, 2]])
    vertices = np.stack([lo, hi, mid], axis=1).reshape(-1, 3)
    return vertices, np.arange(len(vertices)).reshape(-1, 3)


def _brute_force(face_lo, face_hi, lo, hi) -> set[tuple[int, int]]:
    meet = np.all((face_lo[None] <= hi[:, None]) & (face_hi[None] >= lo[:, None]), axis=2)
    return set(zip(*(x.tolist() for x in np.nonzero(meet)), strict=True))


def _near(boxes: FaceBoxes, lo, hi, margin, monkeypatch, spread: float):
    with monkeypatch.context() as m:
        m.setattr(face_boxes, "SPREAD", spread)
        return boxes.near(lo, hi, margin)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_tree_pass_matches_the_box_test_and_the_ball_queries(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    boxes = FaceBoxes(*_mesh_of(*_boxes(rng, 4000, 0.05)))
    lo, hi = _boxes(rng, 600, 0.03)
    assert len(lo) * 4000 > face_boxes.DIRECT_TESTS  # the trees are used, not the direct test
    query, face = _near(boxes, lo, hi, 0.0, monkeypatch, face_boxes.SPREAD)
    ball_query, ball_face = _near(boxes, lo, hi, 0.0, monkeypatch, 0.0)  # one ball query per box
    assert np.array_equal(query, ball_query) and np.array_equal(face, ball_face)
    found = set(zip(query.tolist(), face.tolist(), strict=True))
    assert len(found) == len(query) > 1000
    assert found == _brute_force(boxes.lo, boxes.hi, lo, hi)


def test_touching_boxes_of_a_grid_are_decided_as_by_the_ball_queries(monkeypatch):
    """Boxes that share a side, where a centre distance rounded either way decides."""
    corner = np.stack(np.meshgrid(*[np.arange(16) * 0.1] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    boxes = FaceBoxes(*_mesh_of(corner, corner + 0.1))
    lo, hi = corner[::7] + 0.1, corner[::7] + 0.2
    assert len(lo) * len(corner) > face_boxes.DIRECT_TESTS
    query, face = _near(boxes, lo, hi, 0.0, monkeypatch, face_boxes.SPREAD)
    ball_query, ball_face = _near(boxes, lo, hi, 0.0, monkeypatch, 0.0)
    assert np.array_equal(query, ball_query) and np.array_equal(face, ball_face)
    assert len(query) > len(lo)
