"""Consistent match selection (§5.3) against brute-force Choose-1 on small instances."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from worker.repair.match.select import select_consistent_matches


@dataclass(frozen=True)
class Cand:
    loop_a: int
    loop_b: int
    inverted: bool
    score: float


def _satisfied(c: Cand, loop_component, flip) -> bool:
    """An accepted match is consistent when an inverted one joins equally flipped
    components and a direct one exactly one flipped component."""
    a, b = loop_component[c.loop_a], loop_component[c.loop_b]
    return bool(flip[a] ^ flip[b]) == (not c.inverted)


def _brute_force(cands, loop_component, n_components) -> float:
    """Choose-1: the best total score over all 2^c component orientations."""
    best = 0.0
    for bits in itertools.product([False, True], repeat=n_components):
        flip = np.array(bits)
        best = max(best, sum(c.score for c in cands if _satisfied(c, loop_component, flip)))
    return best


@st.composite
def instances(draw):
    n_comp = draw(st.integers(1, 5))
    loop_component = np.array(draw(st.lists(st.integers(0, n_comp - 1), min_size=n_comp, max_size=8)))
    loop_component[:n_comp] = np.arange(n_comp)  # every component owns a border
    n_loops = len(loop_component)
    cands = draw(st.lists(st.builds(
        Cand,
        st.integers(0, n_loops - 1), st.integers(0, n_loops - 1), st.booleans(),
        st.floats(1.0, 100.0, allow_nan=False),
    ), max_size=9))
    return cands, loop_component, n_comp


@settings(max_examples=300, deadline=None)
@given(instances())
def test_select_against_brute_force(inst):
    cands, loop_component, n_comp = inst
    sel = select_consistent_matches(cands, loop_component, n_comp)
    flip = sel.flip_component
    accepted = [c for c, a in zip(cands, sel.accepted, strict=True) if a]
    # (b) every accepted match agrees with the returned flips
    assert all(_satisfied(c, loop_component, flip) for c in accepted)
    # (c) every rejected match contradicts the accepted ones: its two components are
    # joined by accepted matches (so their relative orientation is forced) the other way
    for c, a, why in zip(cands, sel.accepted, sel.reasons, strict=True):
        if not a:
            assert why is not None
            ca, cb = loop_component[c.loop_a], loop_component[c.loop_b]
            assert sel.group[ca] == sel.group[cb]
            assert not _satisfied(c, loop_component, flip)
    best = _brute_force(cands, loop_component, n_comp)
    got = sum(c.score for c in accepted)
    assert got <= best + 1e-9
    # (a) a consistent instance: everything accepted, which is optimal
    consistent = np.isclose(best, sum(c.score for c in cands))
    assert sel.report.consistent == consistent
    if consistent:
        assert sel.accepted.all() and sel.report.method == "dfs"
        assert np.isclose(got, best)
    else:
        assert sel.report.method == "union_find"
        assert sel.report.rejected_inconsistent == int((~sel.accepted).sum()) > 0


def test_select_direct_match_flips_exactly_one_component():
    # components 0-1-2 in a chain, the 1-2 match direct: component 2 (or 0 and 1) flips
    cands = [Cand(0, 1, True, 50.0), Cand(1, 2, False, 40.0)]
    sel = select_consistent_matches(cands, np.array([0, 1, 2]), 3, component_faces=np.array([100, 100, 30]))
    assert sel.accepted.all() and sel.report.consistent
    assert sel.flip_component.tolist() == [False, False, True]  # the smaller side flips
    assert sel.report.components_flipped == [2] and sel.report.faces_flipped == 30
    sel = select_consistent_matches(cands, np.array([0, 1, 2]), 3, component_faces=np.array([10, 10, 300]))
    assert sel.flip_component.tolist() == [True, True, False]
    assert sel.report.faces_flipped == 20


def test_select_rejects_lower_score_of_a_contradiction():
    # a triangle 0-1-2 with an odd number of direct matches cannot be satisfied
    cands = [Cand(0, 1, True, 30.0), Cand(1, 2, True, 20.0), Cand(0, 2, False, 10.0)]
    sel = select_consistent_matches(cands, np.array([0, 1, 2]), 3)
    assert sel.accepted.tolist() == [True, True, False]
    assert not sel.report.consistent and sel.report.method == "union_find"
    assert not sel.flip_component.any()


def test_select_direct_match_within_one_component_is_rejected():
    # two borders of component 0 matched directly: gluing would make it non-orientable
    cands = [Cand(0, 1, False, 99.0), Cand(0, 2, True, 5.0)]
    sel = select_consistent_matches(cands, np.array([0, 0, 1]), 2)
    assert sel.accepted.tolist() == [False, True]
    assert sel.report.artificial_matches == 1  # component 0 has two borders


def test_select_no_candidates():
    sel = select_consistent_matches([], np.array([0, 1]), 2)
    assert sel.accepted.shape == (0,) and not sel.flip_component.any() and sel.report.consistent
