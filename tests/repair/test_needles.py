"""Needle fans re-stripped (topology/needles.py): a long box whose front face is a strip of many
short quads, so its top and bottom faces meet a chain of T-vertices and are fans of needles."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.intersections.helpers import assert_solid, hausdorff, volume
from tests.repair.intersections.shapes import box
from worker.repair.topology.needles import FAN_FLATNESS, split_needle_fans

LENGTH = 100.0


def fanned_box(n: int, width: float, bend: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """[0, LENGTH] x [0, 1] x [0, 1] with n quads along its front (y = 0): the top is a fan from
    A = (0, width, 1) to the front's n + 1 top vertices (a thin triangle of that width at its
    left end) and the bottom a fan from the back-left corner; ``bend`` lifts the top chain by
    bend · sin(pi x / LENGTH) (a fan that is not flat)."""
    x = np.linspace(0.0, LENGTH, n + 1)
    top = np.column_stack([x, np.zeros(n + 1), 1.0 + bend * np.sin(np.pi * x / LENGTH)])
    bottom = np.column_stack([x, np.zeros(n + 1), np.zeros(n + 1)])
    corners = np.array([[0, 1, 0], [LENGTH, 1, 0], [LENGTH, 1, 1], [0, 1, 1], [0, width, 1]], float)
    v = np.concatenate([top, bottom, corners])
    p, q = np.arange(n + 1), n + 1 + np.arange(n + 1)
    c0, c1, b1, b0, a = 2 * n + 2 + np.arange(5)
    i = np.arange(n)
    faces = [
        np.column_stack([q[i], q[i + 1], p[i + 1]]), np.column_stack([q[i], p[i + 1], p[i]]),  # front
        np.column_stack([np.full(n, a), p[i], p[i + 1]]), [[a, p[n], b1], [a, b1, b0]],  # top
        np.column_stack([np.full(n, c0), q[i + 1], q[i]]), [[c0, c1, q[n]]],  # bottom
        [[c0, b0, b1], [c0, b1, c1]],  # back
        [[q[0], p[0], a], [q[0], a, b0], [q[0], b0, c0]], [[q[n], c1, b1], [q[n], b1, p[n]]],  # left, right
    ]
    return v, np.concatenate([np.asarray(x_, np.int64) for x_ in faces])


def box_pairs(v: np.ndarray, f: np.ndarray) -> int:
    """Pairs of faces whose bounding boxes overlap (what any box broad phase must examine)."""
    t = v[f]
    lo, hi = t.min(axis=1), t.max(axis=1)
    overlap = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
    return int((overlap.sum() - len(f)) // 2)


@pytest.mark.parametrize("width", [0.5, 1e-3, 1e-6])
def test_split_needle_fans_box_stays_the_same_solid(width: float) -> None:
    v, f = fanned_box(200, width)
    out = split_needle_fans(v, f)
    assert out.fans >= 2  # the top's fan and the bottom's
    assert_solid(out.vertices, out.faces)
    assert np.array_equal(out.vertices[:len(v)], v)
    assert volume(out.vertices, out.faces) == pytest.approx(volume(v, f), rel=1e-12)
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    assert hausdorff((v, f), (out.vertices, out.faces)) <= FAN_FLATNESS * diag
    assert box_pairs(out.vertices, out.faces) * 5 < box_pairs(v, f)
    # every output face lies on the input face it came from (same plane, inside its box)
    normal = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    off = np.einsum("ijk,ik->ij", out.vertices[out.faces] - v[f[out.source, :1]], normal[out.source])
    assert np.abs(off).max() <= 1e-5


def test_split_needle_fans_leaves_a_bent_fan() -> None:
    v, f = fanned_box(200, 0.5, bend=1e-3)  # the chain 1e-3 off the fan's plane: the strip would move it
    out = split_needle_fans(v, f)
    top = np.isin(out.source, np.arange(400, 600))  # the top's fan faces
    assert top.sum() == 200 and np.array_equal(out.faces[top], f[400:600])
    assert_solid(out.vertices, out.faces)


def test_split_needle_fans_leaves_a_mesh_without_needles() -> None:
    v, f = box((0, 0, 0), (3, 1, 2))
    out = split_needle_fans(v, f)
    assert out.fans == 0 and out.vertices is not None
    assert np.array_equal(out.faces, f) and np.array_equal(out.vertices, v)


def test_repair_restrips_the_fans_and_keeps_the_solid() -> None:
    from worker.repair.params import RepairParams
    from worker.repair.pipeline import repair_arrays
    from worker.repair.report import InputReport

    v, f = fanned_box(200, 1e-3)
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    assert out.report.verification.watertight and out.report.verification.manifold3d_ok
    assert [r.kind for r in out.report.removed] == ["needle_fans_restripped"]
    assert box_pairs(out.vertices, out.faces) * 5 < box_pairs(v, f)
    assert out.report.status == "repaired"
    assert volume(out.vertices, out.faces) == pytest.approx(LENGTH, rel=1e-6)
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    assert hausdorff((v, f), (out.vertices, out.faces)) <= FAN_FLATNESS * diag
    assert repair_arrays(v, f, InputReport(format="test"),
                         params=RepairParams(remove_intersections=False)).faces.shape == f.shape


def test_repair_leaves_the_fans_where_the_union_cannot_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """Over the intersection stage's face limit the union does not run, so nothing needs the fans
    re-stripped: the mesh is kept as it is (and a clean 1M-face mesh is not searched for fans)."""
    from worker.repair.intersections import budget
    from worker.repair.params import RepairParams
    from worker.repair.pipeline import repair_arrays
    from worker.repair.report import InputReport

    v, f = fanned_box(200, 1e-3)
    monkeypatch.setattr(budget, "MAX_FACES", len(f) - 1)
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    assert out.report.verification.watertight and out.report.verification.manifold3d_ok
    assert "needle_fans_restripped" not in [r.kind for r in out.report.removed]
    assert out.faces.shape == f.shape
    assert volume(out.vertices, out.faces) == pytest.approx(LENGTH, rel=1e-9)
