"""The cut's budget checked on a few crowded faces before the broad phase (cut_probe.py): a plate
whose top is crossed by many small posts (support pieces standing on a part's big faces)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.shapes import Mesh, box, join, moved, rotation
from worker.repair.intersections import arrangement, candidates, cut_probe, engine
from worker.repair.intersections.budget import WorkBudget
from worker.repair.intersections.cut_probe import centroids_in_boxes
from worker.repair.intersections.segments import constraints_by_face


def plate_with_posts(n: int, *, open_posts: bool = False) -> Mesh:
    """A 2n x 2n x 1 plate (its top two triangles) crossed by n x n posts 0.4 wide, each turned a
    little; open posts have no end caps (support pieces: tubes standing through a part's face)."""
    plate = box((0, 0, 0), (2.0 * n, 2.0 * n, 1.0))
    v_post, f_post = box((-0.2, -0.2, -0.5), (0.2, 0.2, 0.5))
    post = (v_post, f_post[4:]) if open_posts else (v_post, f_post)  # faces 0-3: the caps
    posts = [moved(post, rotation(np.array([1.0, 0.4 + 0.1 * (i % 5), 0.3]), 3 + (7 * i) % 11),
                   (1.0 + 2.0 * (i % n), 1.0 + 2.0 * (i // n), 1.0)) for i in range(n * n)]
    return join(plate, *posts)


def test_crowded_faces_over_the_cut_budget_are_given_up_on_before_the_broad_phase(
        monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = plate_with_posts(20, open_posts=True)  # 400 tubes: ~1,600 segments in each top triangle
    early = WorkBudget(len(f))
    r = engine._resolve(v, f, None, early)
    assert not r.report.closed and "cut work (sum of squared segments per face) at least" in (r.report.note or "")
    assert "pairs" not in early.used  # no broad phase
    assert np.array_equal(r.faces, f) and np.array_equal(r.vertices, v)
    # without the probe the cut's own check gives up on the same mesh, on more than the floor
    monkeypatch.setattr(cut_probe, "PROBE_FACES", 0)
    exact = WorkBudget(len(f))
    r2 = engine._resolve(v, f, None, exact)
    assert not r2.report.closed and "cut work" in (r2.report.note or "") and "at least" not in (r2.report.note or "")
    assert exact.used["cut work"] >= early.used["cut work (floor)"] > exact.cut_limit()
    assert np.array_equal(r2.faces, r.faces)


def test_segments_floor_never_exceeds_what_the_cut_finds(monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = plate_with_posts(6)  # within the budget: resolved, the posts merged into the plate
    found: dict[int, list[int]] = {}

    def constraints(seg):  # type: ignore[no-untyped-def]
        got = constraints_by_face(seg)
        found.update(got)
        return got

    seen: dict[str, object] = {}

    def probe(vertices, faces, face_edges, normals, offsets, face_shell, tol, boxes, ids, budget):  # type: ignore[no-untyped-def]
        seen["floor"] = cut_probe.segments_floor(vertices, faces, face_edges, normals, offsets, face_shell, tol,
                                                 boxes, ids, np.arange(len(ids)))
        seen["ids"] = ids

    monkeypatch.setattr(arrangement, "constraints_by_face", constraints)
    monkeypatch.setattr(candidates, "probe_cut_work", probe)
    r = engine._resolve(v, f, None, WorkBudget(len(f)))
    assert r.report.closed
    exact = np.zeros(len(f), np.int64)
    for face, segs in found.items():
        exact[face] = len(segs)
    floor = np.zeros(len(f), np.int64)
    floor[seen["ids"]] = seen["floor"]
    assert (floor <= exact).all()
    top = [2, 3]  # the plate's top triangles: 8 segments per post or more (no coplanar pair there)
    assert np.array_equal(floor[top], exact[top]) and floor[top].sum() >= 8 * 36


def test_centroids_in_boxes_counts_every_centre_inside() -> None:
    rng = np.random.default_rng(0)
    lo = rng.uniform(0, 10, (300, 3))
    hi = lo + rng.uniform(0, 3, (300, 3))
    centre = 0.5 * (lo + hi)
    inside = np.all((centre[None] >= lo[:, None]) & (centre[None] <= hi[:, None]), axis=2).sum(axis=1)
    assert (centroids_in_boxes(lo, hi) >= inside).all()
