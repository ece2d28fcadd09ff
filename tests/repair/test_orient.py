"""Consistent orientation per component (§4): BFS parity, non-orientable detection."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from worker.repair.topology.adjacency import edge_face_adjacency
from worker.repair.topology.orient import orient_faces

from .test_topology import box, torus_grid, weld


def icosphere() -> tuple[np.ndarray, np.ndarray]:
    s = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)


def reverse(faces: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = faces.copy()
    out[mask] = faces[mask][:, [0, 2, 1]]
    return out


def all_consistent(faces: np.ndarray) -> bool:
    return bool(edge_face_adjacency(faces).consistent.all())


def mobius_strip(n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A strip of n quads around a circle with a half twist: top_i = 2i, bottom_i = 2i + 1."""
    t = 2 * np.pi * np.arange(n) / n
    d = np.column_stack([np.cos(t / 2) * np.cos(t), np.cos(t / 2) * np.sin(t), np.sin(t / 2)])
    c = np.column_stack([5 * np.cos(t), 5 * np.sin(t), np.zeros(n)])
    v = np.empty((2 * n, 3))
    v[0::2], v[1::2] = c + d, c - d
    faces = []
    for i in range(n):
        a, b = 2 * i, 2 * i + 1
        # after a full turn the half twist swaps top and bottom
        na, nb = (2 * i + 2, 2 * i + 3) if i < n - 1 else (1, 0)
        faces += [(a, b, nb), (a, nb, na)]
    return v, np.array(faces, dtype=np.int64)


def test_orient_faces_clean_icosphere_unchanged():
    _, f = icosphere()
    r = orient_faces(f)
    assert r.faces is f
    assert r.n_components == 1 and not r.flipped.any() and not r.non_orientable.any()
    np.testing.assert_array_equal(r.component, np.zeros(len(f)))


def test_orient_faces_reversed_half_is_fixed_exactly():
    v, f = icosphere()
    mask = v[f].mean(axis=1)[:, 2] > 0.1
    if mask[0]:
        mask = ~mask  # the seed (face 0) keeps its orientation
    broken = reverse(f, mask)
    assert not all_consistent(broken)
    r = orient_faces(broken)
    np.testing.assert_array_equal(r.flipped, mask)
    assert r.flipped.sum() == mask.sum()
    np.testing.assert_array_equal(r.faces, f)
    assert all_consistent(r.faces) and not r.non_orientable.any()
    assert trimesh.Trimesh(v, r.faces, process=False).is_winding_consistent


def test_orient_faces_each_component_keeps_its_seed_orientation():
    va, fa = box()
    vb, fb = box((3, 0, 0), (4, 1, 1))
    v, f = weld([(va, fa), (vb, fb[:, ::-1])])  # second cube inside out, but consistent
    r = orient_faces(f)
    assert r.n_components == 2 and not r.flipped.any() and r.faces is f

    mask = np.zeros(len(f), bool)
    mask[12 + np.array([1, 4, 5])] = True  # three faces of the second cube, not its seed
    r = orient_faces(reverse(f, mask))
    np.testing.assert_array_equal(r.flipped, mask)
    np.testing.assert_array_equal(r.faces, f)
    np.testing.assert_array_equal(r.component, np.repeat([0, 1], 12))


def test_orient_faces_mobius_strip_flagged_non_orientable():
    _, f = mobius_strip()
    assert np.all(edge_face_adjacency(f).count <= 2)
    r = orient_faces(f)
    assert r.n_components == 1
    np.testing.assert_array_equal(r.non_orientable, [True])
    # the BFS tree orients all but the closing edge(s): exactly one inconsistent edge remains
    assert np.count_nonzero(~edge_face_adjacency(r.faces).consistent) == 1


def test_orient_faces_mobius_next_to_orientable_flags_only_the_strip():
    vm, fm = mobius_strip()
    vb, fb = box((20, 0, 0), (21, 1, 1))
    _, f = weld([(vb, fb), (vm, fm)])
    f = reverse(f, np.arange(len(f)) % 3 == 1)
    r = orient_faces(f)
    np.testing.assert_array_equal(r.non_orientable, [False, True])
    assert all_consistent(r.faces[:12])


def test_orient_faces_does_not_mutate_input():
    _, f = icosphere()
    broken = reverse(f, np.arange(len(f)) % 2 == 1)
    before = broken.copy()
    orient_faces(broken)
    np.testing.assert_array_equal(broken, before)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    mesh=st.sampled_from(["torus", "two_boxes", "open_torus"]),
)
def test_orient_faces_metamorphic_permutation_and_rotation(seed, mesh):
    rng = np.random.default_rng(seed)
    if mesh == "torus":
        _, f = torus_grid(9, 7)
    elif mesh == "open_torus":
        _, f = torus_grid(9, 7)
        f = f[rng.random(len(f)) > 0.3]
    else:
        _, f = weld([box(), box((2, 0, 0), (3, 1, 1))])
    f = reverse(f, rng.random(len(f)) < 0.4)
    a = orient_faces(f)

    perm = rng.permutation(len(f))
    rot = rng.integers(0, 3, len(f))
    g = np.take_along_axis(f[perm], (np.arange(3)[None, :] + rot[:, None]) % 3, axis=1)
    b = orient_faces(g)

    assert a.n_components == b.n_components
    assert not a.non_orientable.any() and not b.non_orientable.any()
    assert all_consistent(a.faces) and all_consistent(b.faces)
    flip_b = np.empty(len(f), bool)
    flip_b[perm] = b.flipped
    comp_b = np.empty(len(f), np.int64)
    comp_b[perm] = b.component
    for c in range(a.n_components):
        on = a.component == c
        assert len(np.unique(comp_b[on])) == 1  # same face sets
        same, complement = np.all(flip_b[on] == a.flipped[on]), np.all(flip_b[on] != a.flipped[on])
        assert same or complement


timing = pytest.mark.skipif(not os.environ.get("PRINTPREP_TIMING"), reason="set PRINTPREP_TIMING=1 to time 1M faces")


@pytest.mark.slow
@timing
def test_orient_faces_million_faces_timing():
    _, f = torus_grid(1000, 500)
    c0 = time.process_time()
    r = orient_faces(f)
    assert time.process_time() - c0 < 1.0
    assert r.faces is f
    broken = reverse(f, np.arange(len(f)) % 2 == 1)
    c0 = time.process_time()
    r = orient_faces(broken)
    assert time.process_time() - c0 < 2.0
    assert r.flipped.sum() == len(f) // 2 and all_consistent(r.faces)
