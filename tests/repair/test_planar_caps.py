"""Planar caps laid flat (topology/planar_caps.py): a box cracked at its rim whose lid is ear-clipped
from its outline, the front edge's points a fan of needles from the front-left corner, jittered
across the fan's rays and off the lid's plane as the generator's crack does, so the needles turn
over and the input crosses itself."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import assert_solid, point_to_surface, surface_samples, volume
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport
from worker.repair.topology.analysis import analyze_topology
from worker.repair.topology.planar_caps import flatten_caps

L, W, H = 40.0, 20.0, 10.0
GAP = 0.03  # the lid sits this far inside the walls' rim
JITTER = 0.02  # 4e-4 of the diagonal, across the fan's rays and off the lid's plane
K = 40  # points along the lid's front edge


def _lid(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The lid: front edge P_0 … P_K (jittered inside, the corners kept), then the back corners;
    faces the fan (P_0, P_i, P_i+1) and two faces to the back, facing up."""
    x = np.linspace(GAP, L - GAP, K + 1)
    front = np.column_stack([x, np.full(K + 1, GAP), np.full(K + 1, H)])
    front[1:-1, 1:] += rng.choice([-1.0, 1.0], size=(K - 1, 2)) * rng.uniform(0.5, 1.0, (K - 1, 2)) * JITTER
    back = np.array([[L - GAP, W - GAP, H], [GAP, W - GAP, H]])
    v = np.concatenate([front, back])
    i = np.arange(1, K)
    faces = np.concatenate([np.column_stack([np.zeros(K - 1, np.int64), i, i + 1]),
                            [[0, K, K + 1], [0, K + 1, K + 2]]])
    return v, faces


def _open_box() -> tuple[np.ndarray, np.ndarray]:
    """Walls and bottom, open at z = H; the front wall's rim has K // 2 + 1 points (its own
    tessellation), the other walls' rims only their corners."""
    m = K // 2
    x = np.linspace(0.0, L, m + 1)
    rim = np.column_stack([x, np.zeros(m + 1), np.full(m + 1, H)])
    foot = np.column_stack([x, np.zeros(m + 1), np.zeros(m + 1)])
    corners = np.array([[L, W, H], [0, W, H], [L, W, 0], [0, W, 0]], float)
    v = np.concatenate([rim, foot, corners])
    p, q = np.arange(m + 1), m + 1 + np.arange(m + 1)
    bh, ah, bl, al = 2 * m + 2 + np.arange(4)  # back right/left, high/low
    j = np.arange(m)
    faces = np.concatenate([
        np.column_stack([q[j], q[j + 1], p[j + 1]]), np.column_stack([q[j], p[j + 1], p[j]]),  # front
        [[q[m], bl, bh], [q[m], bh, p[m]]],  # right
        [[bl, al, ah], [bl, ah, bh]],  # back
        [[al, q[0], p[0]], [al, p[0], ah]],  # left
        np.column_stack([np.full(m, al), q[j + 1], q[j]]), [[al, bl, q[m]]],  # bottom
    ])
    return v, faces


def cracked_box(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    lid_v, lid_f = _lid(np.random.default_rng(seed))
    box_v, box_f = _open_box()
    return np.concatenate([box_v, lid_v]), np.concatenate([box_f, lid_f + len(box_v)]).astype(np.int64)


def test_the_lid_crosses_itself() -> None:
    v, f = cracked_box()
    assert len(crossing_pairs(v, f)) > 0


def test_flatten_caps_lays_the_lid_flat_and_keeps_its_outline() -> None:
    v, f = cracked_box()
    topo = analyze_topology(v, f)
    caps = flatten_caps(topo.split.vertices, topo.oriented.faces, topo.oriented.component,
                        tuple(topo.borders.loops), topo.borders.loop_component)
    assert caps.caps == 1  # the lid; the open box has inner edges' vertices off its rim
    assert caps.max_move <= np.sqrt(2) * JITTER
    lid = caps.faces[len(caps.faces) - (K + 1):]
    assert len(crossing_pairs(caps.vertices, caps.faces)) == 0
    n = np.cross(caps.vertices[lid[:, 1]] - caps.vertices[lid[:, 0]], caps.vertices[lid[:, 2]] - caps.vertices[lid[:, 0]])
    assert np.all(n[:, 2] > 0)
    again = analyze_topology(caps.vertices, caps.faces)
    assert [len(lp) for lp in again.borders.loops] == [len(lp) for lp in topo.borders.loops]


def test_repair_of_the_cracked_box_is_clean_and_faithful() -> None:
    v, f = cracked_box()
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    assert out.report.status == "repaired", out.report.reason
    assert_solid(out.vertices, out.faces)
    assert len(crossing_pairs(out.vertices, out.faces)) == 0
    assert volume(out.vertices, out.faces) == pytest.approx(L * W * H, rel=0.01)
    diag = float(np.linalg.norm([L, W, H]))
    assert point_to_surface(surface_samples(v, f, n=4000), out.vertices, out.faces).max() <= 1e-3 * diag


class _CountedEq(np.ndarray):
    """A component array that counts its ``==`` scans (each a pass over every face)."""

    scans = 0

    def __eq__(self, other: object) -> np.ndarray:  # type: ignore[override]
        type(self).scans += 1
        return np.asarray(self) == other


def _fans(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n open squares away from the box, each four faces about a centre: one loop of four, no cap."""
    k = np.arange(n, dtype=float)[:, None]
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0.2]])
    v = (square[None] + np.stack([100 + 2 * k, 0 * k, 0 * k], axis=2)).reshape(-1, 3)
    fan = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    return v, (fan[None] + 5 * np.arange(n)[:, None, None]).reshape(-1, 3)


def test_flatten_caps_among_many_open_pieces_looks_only_at_the_lid() -> None:
    box_v, box_f = cracked_box()
    fan_v, fan_f = _fans(200)
    v, f = np.concatenate([box_v, fan_v]), np.concatenate([box_f, fan_f + len(box_v)])
    alone = analyze_topology(box_v, box_f)
    alone_caps = flatten_caps(alone.split.vertices, alone.oriented.faces, alone.oriented.component,
                              tuple(alone.borders.loops), alone.borders.loop_component)
    topo = analyze_topology(v, f)
    assert len(topo.borders.loops) == 202
    _CountedEq.scans = 0
    caps = flatten_caps(topo.split.vertices, topo.oriented.faces, topo.oriented.component.view(_CountedEq),
                        tuple(topo.borders.loops), topo.borders.loop_component)
    assert caps.caps == 1
    # the lid's faces are found; the box (one loop, more faces) and the squares (four faces, a loop of four) are not
    assert _CountedEq.scans == 1
    assert np.array_equal(caps.vertices[:len(box_v)], alone_caps.vertices)
    assert np.array_equal(caps.faces[:len(box_f)], alone_caps.faces)
    assert np.array_equal(caps.vertices[len(box_v):], topo.split.vertices[len(box_v):])
