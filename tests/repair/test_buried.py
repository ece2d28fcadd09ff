"""Stray flat pieces piercing a solid: their parts inside it cut away when shallow, split off and kept
floating when deep."""

from __future__ import annotations

import numpy as np
import pytest

from tests import meshes
from tests.repair.crossings import crossing_pairs
from tests.repair.intersections.helpers import volume
from tests.repair.intersections.shapes import box, join
from worker.repair.finish.buried import BURIED_REACH, BuriedCut, cut_buried_flat_shells
from worker.repair.finish.shells import face_shells
from worker.repair.finish.union import KEPT_NEAR
from worker.repair.io.stl import read_stl
from worker.repair.pipeline import repair_file
from worker.repair.report import FACE_KINDS
from worker.repair.solidify.distance import points_within
from worker.repair.topology.weld import weld_vertices

DIAGONAL = float(np.sqrt(3.0)) * 10.0


def _fin(depth: float) -> tuple[np.ndarray, np.ndarray]:
    """A triangle standing across the box's top face (z = 10), its lower corner ``depth`` below it."""
    return np.array([[3.0, 4.1, 12.0], [6.0, 5.3, 12.0], [4.4, 4.6, 10.0 - depth]]), np.array([[0, 1, 2]])


def _flat_shell(fin: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    v, f = fin
    return v, np.concatenate([f, f[:, ::-1]])


def _areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    t = v[f]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def _kinds(n: int) -> np.ndarray:
    return np.full(n, FACE_KINDS.index("original"), np.int8)


def test_a_shallow_fin_loses_its_part_inside_and_keeps_the_rest():
    depth = 0.5 * BURIED_REACH * DIAGONAL
    v, f = join(box((0, 0, 0), (10, 10, 10)), _flat_shell(_fin(depth)))
    assert len(crossing_pairs(v, f)) > 0
    cut = cut_buried_flat_shells(v, f, _kinds(len(f)))
    assert cut.shells_cut == 1 and cut.kept_because is None
    assert len(crossing_pairs(cut.vertices, cut.faces)) == 0
    _, shell = face_shells(cut.faces, len(cut.vertices))
    solid = shell == shell[0]  # the box's faces come first, as they were
    assert solid.sum() == 12
    assert abs(volume(cut.vertices, cut.faces[solid]) - 1000.0) < 1e-9
    fin = cut.faces[~solid]
    top = cut.vertices[fin]
    assert top[:, :, 2].min() >= 10.0 - 1e-9  # nothing of it below the box's top face
    # the part below the top face is a triangle similar to the fin at its lower corner: it goes
    fv, _ = _fin(depth)
    whole = float(_areas(fv, np.array([[0, 1, 2]]))[0])
    below = whole * (depth / (2.0 + depth)) ** 2
    assert abs(cut.area_removed - below) < 1e-6 * whole
    assert abs(_areas(cut.vertices, fin).sum() / 2 - (whole - below)) < 1e-3 * whole  # pieces inset a little
    edges = np.sort(np.concatenate([fin[:, [0, 1]], fin[:, [1, 2]], fin[:, [2, 0]]]), axis=1)
    assert (np.unique(edges, axis=0, return_counts=True)[1] == 2).all()  # closed by back faces



def _split_beside_box(sheet: tuple[np.ndarray, np.ndarray]) -> tuple[BuriedCut, np.ndarray]:
    """The sheet, as a flat shell beside a 10 mm box it crosses, split along the box's surface: the
    cut (checked: split, no crossing, the box kept whole) and which faces are the box's."""
    v, f = join(box((0, 0, 0), (10, 10, 10)), _flat_shell(sheet))
    cut = cut_buried_flat_shells(v, f, _kinds(len(f)))
    assert (cut.shells_cut, cut.shells_split) == (0, 1)
    assert len(crossing_pairs(cut.vertices, cut.faces)) == 0
    _, shell = face_shells(cut.faces, len(cut.vertices))
    solid = shell == shell[0]
    assert solid.sum() == 12 and abs(volume(cut.vertices, cut.faces[solid]) - 1000.0) < 1e-9
    return cut, solid

def test_a_deep_fin_is_split_along_the_surface_and_every_part_kept():
    depth = 4.0 * BURIED_REACH * DIAGONAL
    cut, solid = _split_beside_box(_fin(depth))
    fin = cut.vertices[cut.faces[~solid]]
    z = fin[:, :, 2]
    assert (z < 10.0).any() and (z > 10.0).any()  # parts on both sides of the top face ...
    assert np.abs(z - 10.0).min() > 0.0  # ... none of them touching it
    below = fin[(z < 10.0).any(axis=1)]
    assert below[:, :, 2].max() < 10.0  # a piece is wholly inside or wholly outside
    fv, _ = _fin(depth)
    whole = float(_areas(fv, np.array([[0, 1, 2]]))[0])
    kept = _areas(cut.vertices, cut.faces[~solid]).sum() / 2  # both layers of each piece
    assert abs(kept - whole) < 1e-3 * whole  # only the pieces' insets lost


def test_a_flap_folded_onto_the_surface_goes():
    """A facet standing on the box's top face at a tiny angle (a fold): the surface stands for it."""
    rise = 0.5 * KEPT_NEAR * DIAGONAL
    flap = np.array([[3.0, 4.0, 10.0], [6.0, 4.0, 10.0], [4.5, 6.0, 10.0 + rise]]), np.array([[0, 1, 2]])
    v, f = join(box((0, 0, 0), (10, 10, 10)), _flat_shell(flap))
    cut = cut_buried_flat_shells(v, f, _kinds(len(f)))
    assert cut.shells_cut == 1 and len(cut.faces) == 12
    assert abs(volume(cut.vertices, cut.faces) - 1000.0) < 1e-9


def _check_one_layer_kept(cut: BuriedCut, quad: np.ndarray) -> None:
    """The quad fin cut across the box's top face: no crossing pair once rounded to float32, the box
    whole, the pieces closed by back faces, the fin above the box within the merge radius of them."""
    assert cut.shells_cut + cut.shells_split >= 1 and cut.kept_because is None
    assert len(crossing_pairs(cut.vertices.astype(np.float32).astype(np.float64), cut.faces)) == 0
    _, shell = face_shells(cut.faces, len(cut.vertices))
    solid = shell == shell[0]
    assert solid.sum() == 12 and abs(volume(cut.vertices, cut.faces[solid]) - 1000.0) < 1e-9
    sheet = cut.faces[~solid]
    edges = np.sort(np.concatenate([sheet[:, [0, 1]], sheet[:, [1, 2]], sheet[:, [2, 0]]]), axis=1)
    assert (np.unique(edges, axis=0, return_counts=True)[1] == 2).all()  # closed by back faces
    # the fin above the box is still there: points of it within the merge radius of the pieces kept
    s, t = np.meshgrid(np.linspace(0.02, 0.98, 15), np.linspace(0.02, 0.98, 15))
    s, t = s.ravel()[:, None], t.ravel()[:, None]
    points = (1 - t) * ((1 - s) * quad[0] + s * quad[1]) + t * ((1 - s) * quad[3] + s * quad[2])
    above = points[points[:, 2] > 10.0 + 0.05]
    assert len(above) > 50
    assert points_within(above, cut.vertices[sheet], KEPT_NEAR * DIAGONAL).all()


@pytest.mark.parametrize("depth", [0.005, 0.05, 3.0])
def test_a_fin_whose_two_sides_are_triangulated_apart_is_cut_once(depth):
    """A quad fin across the box's top face, closed by its back side on the same four corners but the
    other diagonal (no face has its back face on its own vertices: a thin wall's two sides): cut
    side by side, each piece inset on its own, the sides' pieces overlap in one plane and cross once
    rounded to float32 (main: 8, 16, 40 pairs). One side stands for the other."""
    quad = np.array([[3.0, 4.1, 12.0], [6.0, 5.3, 12.0], [6.4, 5.46, 10.0 - depth], [2.6, 3.94, 10.5 - depth]])
    fin = (quad, np.array([[0, 1, 2], [0, 2, 3], [1, 0, 3], [1, 3, 2]]))
    v, f = join(box((0, 0, 0), (10, 10, 10)), fin)
    _check_one_layer_kept(cut_buried_flat_shells(v, f, _kinds(len(f))), quad)


def test_two_flat_shells_over_one_another_keep_one_layer():
    """The quad fin twice, as two flat shells (each face with its back face) on corners of their own,
    triangulated by the two diagonals, across the box's top face: cut side by side, the second's pieces
    lie in the first's plane and cross them once rounded to float32 (main: 40 pairs). One layer stays."""
    quad = np.array([[3.0, 4.1, 12.0], [6.0, 5.3, 12.0], [6.4, 5.46, 7.0], [2.6, 3.94, 7.5]])
    first = (quad, np.array([[0, 1, 2], [0, 2, 3], [2, 1, 0], [3, 2, 0]]))
    second = (quad, np.array([[1, 3, 0], [1, 2, 3], [0, 3, 1], [3, 2, 1]]))
    v, f = join(join(box((0, 0, 0), (10, 10, 10)), first), second)
    _check_one_layer_kept(cut_buried_flat_shells(v, f, _kinds(len(f))), quad)


def test_a_flat_piece_apart_from_the_solid_is_not_touched():
    v, f = join(box((0, 0, 0), (10, 10, 10)), _flat_shell((_fin(0.0)[0] + [0.0, 0.0, 5.0], np.array([[0, 1, 2]]))))
    cut = cut_buried_flat_shells(v, f, _kinds(len(f)))
    assert cut.shells_cut == 0 and cut.kept_because is None and cut.faces is f


def test_repair_of_a_box_with_a_stray_fin_writes_no_crossing_faces(tmp_path):
    v, f = join(box((0, 0, 0), (10, 10, 10)), _fin(0.5 * BURIED_REACH * DIAGONAL))  # the fin a lone open facet
    source, written = tmp_path / "in.stl", tmp_path / "out.stl"
    source.write_bytes(meshes.stl_bytes(v, f))
    report = repair_file(source, {"stl": written})
    read = read_stl(written.read_bytes())
    weld = weld_vertices(read.vertices, read.faces)
    assert len(crossing_pairs(weld.vertices, weld.faces)) == 0
    assert [r.count for r in report.removed if r.kind == "buried_flat_pieces"] == [1]
    assert report.verification.watertight


def _arch(sections: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """An open strip of a cylinder (radius 2, axis along y at x = 5, z = 10) from -60° to 240°: a
    curved sheet standing across the box's top face, 1.7 deep inside it and 2 above."""
    angle = np.linspace(-np.pi / 3, 4 * np.pi / 3, sections + 1)
    ring = np.stack([5.0 + 2.0 * np.cos(angle), 10.0 + 2.0 * np.sin(angle)], axis=1)
    v = np.concatenate([np.column_stack([ring[:, 0], np.full(len(ring), y), ring[:, 1]]) for y in (3.0, 6.0)])
    a = np.arange(sections)
    b = a + sections + 1
    return v, np.concatenate([np.stack([a, a + 1, b + 1], axis=1), np.stack([a, b + 1, b], axis=1)])


def test_a_curved_sheet_through_the_solid_keeps_every_piece():
    # a curved sheet's own winding number is no ±1/2 (it drifts with the bend), so a difference and an
    # intersection with the solid, each asking it to change across a piece, dropped pieces of it: every
    # piece is now inside or outside by the solid's winding number alone
    arch = _arch()
    cut, solid = _split_beside_box(arch)
    whole = _areas(*arch).sum()
    kept = _areas(cut.vertices, cut.faces[~solid]).sum() / 2  # both layers of each piece
    assert abs(kept - whole) < 1e-3 * whole  # only the pieces' insets lost
