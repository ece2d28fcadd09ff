"""Cracks along curved edges (issue 11): the two sides of an edge cut it into different
chords, the crack is the coarser side's sagitta, varying along the edge. Matching votes
within ε plus the local chord error (match/chord.py), so each such crack is matched end to
end instead of in pieces between hole fills, and the repair is one closed shell.

Fixtures: tests/repair/curved_parts.py (a torus meshed face by face).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from tests.repair.curved_parts import chorded_torus, max_sagitta, torus_distance
from tests.repair.surface import point_surface_distance
from worker.repair.match import chord
from worker.repair.match.chord import chord_error, pairs_within
from worker.repair.match.footprints import discretize_loops
from worker.repair.match.match import match_border_portions
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport
from worker.repair.topology.analysis import analyze_topology
from worker.repair.topology.regions import count_crack_regions

# two half tori, each cutting the two meridian circles where they meet into 11 and 17 chords
# (sagitta 0.61 and 0.26 of a 15 mm tube, 3.8e-3 of the diagonal): wider than the 5 s of the
# wide voting round over most of each crack
BIG, SMALL, CUTS, COUNTS = 40.0, 15.0, (2, 1), ((24, 11), (30, 17))


def _torus():
    return chorded_torus(BIG, SMALL, *CUTS, counts=COUNTS)


def _samples(v: np.ndarray, f: np.ndarray, k: int = 4) -> np.ndarray:
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    ok = i + j <= k
    w = np.stack([i[ok], j[ok], k - i[ok] - j[ok]], -1) / k
    return np.einsum("pk,fkd->fpd", w, v[f]).reshape(-1, 3)


def test_chord_error_is_the_sagitta_on_a_curve_and_zero_at_corners():
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    circle = np.stack([10 * np.cos(t), 10 * np.sin(t), np.zeros(24)], -1)
    square = np.array([[0, 0, 0], [5, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], dtype=np.float64)
    v = np.vstack([circle, square])
    loops = [np.arange(24), 24 + np.arange(5)]
    fp = discretize_loops(v, loops, 0.1)
    err = chord_error(v, loops, fp)
    sagitta = 10 * (1 - np.cos(np.pi / 24))
    on_circle = fp.loop == 0
    assert np.allclose(err[on_circle], sagitta, rtol=0.01)
    assert np.all(err[~on_circle] == 0.0)  # straight edges, or beside a corner


def test_pairs_within_widens_only_where_asked():
    p = np.array([[0.0, 0, 0], [0.3, 0, 0], [10, 0, 0], [10.3, 0, 0]])
    assert pairs_within(p, 0.2, None).tolist() == []
    extra = np.array([0.2, 0.0, 0.0, 0.0])  # only point 0 carries a chord error
    assert pairs_within(p, 0.2, extra).tolist() == [[0, 1]]


def _brute_pairs(p: np.ndarray, eps: float, extra: np.ndarray) -> set[tuple[int, int]]:
    reach = eps + np.where(extra > 0.05 * eps, extra, 0.0)  # a widening under 5% of ε is none
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    i, j = np.nonzero(np.triu(d <= np.maximum(reach[:, None], reach[None]), 1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def _tube_rims(count: int, sides: int = 16) -> np.ndarray:
    """Footprint-like points on ``count`` rows of small open tubes' rims (circles of radius 1,
    a unit apart, 0.1 spacing): a support structure's borders, every one of them curved."""
    t = np.linspace(0, 2 * np.pi, 63, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], -1)
    centres = np.stack([2.05 * np.arange(count), np.zeros(count), np.zeros(count)], -1)
    rims = [ring + c + [0, 0, h] for c in centres for h in (0.0, 0.12)]
    return np.concatenate(rims)


@pytest.mark.parametrize(("share", "merged"), [(1.0, True), (0.02, False)])
def test_pairs_within_every_footprint_widened_a_little_is_exact(share, merged, monkeypatch):
    # share 1: every point in the first band, one search at its radius; share 0.02: a few
    # widened points, searched on their own; a handful far wider (a coarse curve) in both
    p = _tube_rims(12)
    rng = np.random.default_rng(3)
    extra = np.where(rng.random(len(p)) < share, rng.uniform(0.01, 0.035, len(p)), 0.0)  # under √2 ε
    extra[rng.choice(len(p), 5, replace=False)] = 0.4
    asked: list[bool] = []
    rule = chord._merge_first_band
    monkeypatch.setattr(chord, "_merge_first_band", lambda *a: asked.append(rule(*a)) or asked[-1])
    got = pairs_within(p, 0.1, extra)
    assert asked == [merged]
    assert got.shape[1] == 2 and np.all(got[:, 0] < got[:, 1])
    pairs = set(map(tuple, got.tolist()))
    assert len(pairs) == len(got)  # each pair once
    assert pairs == _brute_pairs(p, 0.1, extra)


def _borders(v, f):
    topo = analyze_topology(v, f)
    return topo.split.vertices, topo.oriented.faces, topo.borders, topo.oriented.n_components


def test_each_curved_crack_is_matched_end_to_end():
    v, f, borders, n_comp = _borders(*_torus())
    assert n_comp == 2 and len(borders.loops) == 4
    kw = dict(epsilon=0.15, discretization=0.1, faces=f, loop_edges=borders.loop_edges)
    local = match_border_portions(v, borders.loops, borders.loop_component, local_epsilon=True, **kw)
    glob = match_border_portions(v, borders.loops, borders.loop_component, **kw)
    # one global ε leaves most of each crack (where its width exceeds ε) to hole filling
    assert len(glob.candidates) > 2
    assert all(not m.cyclic for m in glob.candidates)
    # with the local chord error each meridian crack is one cyclic match, every vertex on it
    assert len(local.candidates) == 2 and all(m.cyclic for m in local.candidates)
    for m in local.candidates:
        assert len(m.chain_a) == len(borders.loops[m.loop_a]) and len(m.chain_b) == len(borders.loops[m.loop_b])


def test_curved_cracks_join_regions():
    v, f, borders, n_comp = _borders(*_torus())
    regions = count_crack_regions(v, borders.loops, borders.loop_component, n_comp, reach=0.15, discretization=0.1)
    assert regions == 1
    without = count_crack_regions(v, borders.loops, borders.loop_component, n_comp, reach=0.15,
                                  discretization=0.1, local_epsilon=False)
    assert without == 1  # the sides touch where their chords cross: one region either way


@pytest.fixture
def local_epsilon(monkeypatch):
    """The pipeline's matching with the local chord error (off by default, see match.py)."""
    import worker.repair.match.match as match_module

    monkeypatch.setattr(match_module, "match_border_portions",
                        functools.partial(match_module.match_border_portions, local_epsilon=True))


def test_repair_chorded_torus_is_one_closed_shell_on_the_torus(local_epsilon):
    v, f = _torus()
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    rep = out.report
    assert rep.status == "repaired"
    assert rep.verification.shells == 1 and rep.verification.watertight
    accepted = [m for m in rep.matches if m.accepted]
    assert len(accepted) == 2 and not rep.holes  # no part of a crack left to hole filling
    assert not any("closed shells" in w for w in rep.warnings)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    sag = max_sagitta(BIG, SMALL, *CUTS, COUNTS)
    po, pi = _samples(out.vertices, out.faces), _samples(v, f)
    # no farther from the true torus than the input's own chords are, to 1e-3 of the diagonal
    assert torus_distance(po, BIG, SMALL).max() <= torus_distance(pi, BIG, SMALL).max() + 1e-3 * diag
    # the input surface is all there, and what closes a crack stays within its width
    assert point_surface_distance(pi, out.vertices, out.faces).max() <= 1e-3 * diag
    assert point_surface_distance(po, v, f).max() <= sag


def test_repair_warns_when_curved_cracks_are_closed_on_each_side():
    v, f = _torus()
    out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams(min_votes=10**6))
    assert out.report.verification.shells == 2
    assert any("2 closed shells" in w and "make 1 across its cracks" in w for w in out.report.warnings)
