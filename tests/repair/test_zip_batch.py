"""The zipper's batched proposals (match/zip_batch.py) are the one-by-one proposals
(match/zipper.py ``_propose``), field for field, and zipping many rings gives one shared
polyline per ring.

Fixture: plugs in a plate. Each plug is a disk whose rim has its own vertex count, sitting in
a round hole of the plate a crack's width larger, rotated and jittered: the two rims of each
crack are the cyclic chains of one match, as a support piece's ring is against the part.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.match_stub import StubMatch
from worker.repair.match import zipper
from worker.repair.match.zip_batch import propose_rings


def _ring(centre, radius, n, phase, z=0.0):
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), np.full(n, z)], axis=1)


def plugged_plate(n_plugs: int, seed: int, gap: float = 0.02, jitter: float = 0.004):
    """(vertices, faces, matches): a plate of ``n_plugs`` holes, each with a disk in it; faces up."""
    rng = np.random.default_rng(seed)
    verts, faces, matches = [], [], []
    count = 0

    def add(v, f):
        nonlocal count
        verts.append(v)
        faces.append(np.asarray(f) + count)
        count += len(v)

    for i in range(n_plugs):
        c = np.array([3.0 * i, 0.0])
        n_in, n_out = (int(x) for x in rng.integers(16, 48, size=2))
        disk = _ring(c, 1.0, n_in, rng.uniform(0, 1)) + rng.uniform(-jitter, jitter, (n_in, 3)) * [1, 1, 0]
        centre = np.array([[c[0], c[1], 0.0]])
        j = np.arange(n_in)
        disk_ids = count + 1 + j
        add(np.r_[centre, disk], np.stack([np.zeros(n_in, int), 1 + j, 1 + (j + 1) % n_in], axis=1))
        hole = _ring(c, 1.0 + gap, n_out, rng.uniform(0, 1)) + rng.uniform(-jitter, jitter, (n_out, 3)) * [1, 1, 0]
        rim = _ring(c, 1.4, n_out, 0.0)
        k = np.arange(n_out)
        hole_ids = count + k
        quads_a = np.stack([k, n_out + k, n_out + (k + 1) % n_out], axis=1)
        quads_b = np.stack([k, n_out + (k + 1) % n_out, (k + 1) % n_out], axis=1)
        add(np.r_[hole, rim], np.r_[quads_a, quads_b])
        matches.append(StubMatch(i, disk_ids, hole_ids, cyclic=True, max_gap=gap + 2 * jitter))
    return np.concatenate(verts), np.concatenate(faces).astype(np.int64), matches


def _plan(v, f):
    return zipper._plan(v, f, [], epsilon=0.05)


def _same(p, q) -> bool:
    if p is None or q is None:
        return p is None and q is None
    fields = [p.merge_m, p.merge_r, p.move, p.move_to, *p.ins_r, *p.ins_m]
    other = [q.merge_m, q.merge_r, q.move, q.move_to, *q.ins_r, *q.ins_m]
    return all(np.array_equal(a, b) for a, b in zip(fields, other, strict=True)) and p.deviation == q.deviation and p.retreat == q.retreat


@pytest.mark.parametrize("seed", range(4))
def test_batched_proposals_equal_the_one_by_one_proposals(seed):
    v, f, matches = plugged_plate(30, seed)
    plan = _plan(v, f)
    rings = []
    for m in matches:
        limit = 2.0 * m.max_gap
        rings += [(m.chain_a, m.chain_b, limit), (m.chain_b, m.chain_a, limit)]
    # some too tight to zip, so refused rows are compared as well
    rings += [(m.chain_a, m.chain_b, 0.3 * m.max_gap) for m in matches[:5]]
    batched = propose_rings(plan, rings)
    single = [zipper._propose(plan, r, m, True, lim) for r, m, lim in rings]
    assert sum(p is not None for p in single) >= len(matches)  # the fixture zips
    assert any(p is None for p in single)
    for p, q in zip(batched, single, strict=True):
        assert _same(zipper._Proposal(*p) if p is not None else None, q)


def test_zipping_many_rings_is_the_same_batched_or_not(monkeypatch):
    v, f, matches = plugged_plate(40, seed=7)
    batched = zipper.zip_matches(v, f, matches, epsilon=0.05)
    monkeypatch.setattr(zipper, "batchable", lambda n_r, n_m: False)
    single = zipper.zip_matches(v, f, matches, epsilon=0.05)
    assert batched.zipped == single.zipped and len(batched.zipped) >= 30
    assert np.array_equal(batched.vertices, single.vertices) and np.array_equal(batched.faces, single.faces)
    out_v, out_f = batched.vertices, batched.faces
    # a zipped rim is one polyline: its edges are used by two faces, in opposite directions
    e = np.sort(np.stack([out_f, np.roll(out_f, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert counts.max() == 2
    zipped = set(batched.zipped)
    open_rims = sum(len(m.chain_b) + (0 if m.id in zipped else len(m.chain_a) + len(m.chain_b)) for m in matches)
    assert int(np.count_nonzero(counts == 1)) == open_rims
    assert len(crossing_pairs(out_v, out_f)) == 0
    assert np.abs(out_v[:, 2]).max() == 0.0  # the plate stays flat
