"""solidify=thicken|wrap: open sheets and soups the repair refuses, made into solids on request."""

from __future__ import annotations

import json

import manifold3d
import numpy as np
import pytest
from pydantic import ValidationError

from tests import meshes
from worker.repair.finish.verify import verify_solid
from worker.repair.geometry import triangle_areas
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import FACE_KINDS, InputReport
from worker.repair.solidify.level_set import _lattice_agrees
from worker.repair.solidify.solidify import solidify_surface


def _repair(vertices, faces, **params):
    return repair_arrays(vertices, faces, InputReport(format="test"), params=RepairParams(**params))


def _bumpy_sheet(n: int = 16, size: float = 16.0) -> tuple[np.ndarray, np.ndarray]:
    """An open height field z = 0.8 sin(x / 2.5) cos(y / 3) over [0, size]²."""
    params, faces, _ = meshes.grid_patch(n, n)
    x, y = params[:, 0] * size, params[:, 1] * size
    return np.column_stack([x, y, 0.8 * np.sin(x / 2.5) * np.cos(y / 3)]), faces


def _sphere_patches(radius: float = 10.0, step: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere cut into its eight octants, each with its own vertices and every other one
    pushed ``step`` outwards: eight open pieces with gaps and steps between them."""
    v, f = meshes.uv_sphere(48, 24, radius=radius)
    centre = v[f].mean(axis=1)
    octant = (centre[:, 0] > 0) * 1 + (centre[:, 1] > 0) * 2 + (centre[:, 2] > 0) * 4
    parts_v, parts_f = [], []
    for k in range(8):
        used, local = np.unique(f[octant == k], return_inverse=True)
        scale = 1 + step * (k % 2) / radius
        parts_f.append(local.reshape(-1, 3) + sum(len(p) for p in parts_v))
        parts_v.append(v[used] * scale)
    return np.concatenate(parts_v), np.concatenate(parts_f)


def _manifold_volume(vertices, faces) -> float:
    solid = manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.ascontiguousarray(vertices, np.float32),
                                                tri_verts=np.ascontiguousarray(faces, np.uint32)))
    assert solid.status() == manifold3d.Error.NoError
    return solid.volume()


def test_thicken_bumpy_sheet_gives_an_outward_solid_of_area_times_thickness():
    v, f = _bumpy_sheet()
    out = _repair(v, f, solidify="thicken", thickness=1.0)
    r = out.report
    assert r.status == "repaired" and r.reason is None
    assert r.verification.manifold3d_ok and r.verification.watertight and r.verification.outward
    assert r.verification.shells == 1 and r.solidify.applied and r.solidify.shells == 1
    assert np.all(out.face_kind == FACE_KINDS.index("solidify"))
    area, perimeter, t = triangle_areas(v, f).sum(), 4 * 16.0, 1.0
    # the slab, and round its border a half disc of radius t / 2
    expected = area * t + perimeter * np.pi * t**2 / 8
    assert _manifold_volume(out.vertices, out.faces) == pytest.approx(expected, rel=0.01)
    assert r.solidify.volume == pytest.approx(expected, rel=0.01)
    assert any(w.startswith("solidify=thicken:") for w in r.warnings)


def test_thicken_flat_sheet_surface_lies_at_half_the_thickness():
    v, f = meshes.flat_sheet(8, 12.0)
    out = _repair(v, f, solidify="thicken", thickness=1.0)
    s = out.report.solidify
    assert out.report.status == "repaired" and s.offset == 0.5 and s.source == "user"
    p = out.vertices
    dx, dy = (np.maximum(0, np.abs(p[:, a] - 6.0) - 6.0) for a in (0, 1))
    exact = np.sqrt(dx**2 + dy**2 + p[:, 2] ** 2)  # distance to the square [0, 12]² in z = 0
    assert np.abs(exact - 0.5).max() < 0.1 * s.resolution + 1e-4  # float32 rounding of the written mesh
    assert s.output_to_input_max == pytest.approx(exact.max(), abs=1e-4)
    assert s.input_to_output_max == pytest.approx(0.5, abs=0.1 * s.resolution)


def test_wrap_sphere_patches_gives_one_closed_solid_within_distance():
    v, f = _sphere_patches()
    distance = 1.0
    solid = solidify_surface(v, f, params=RepairParams(solidify="wrap", wrap_distance=distance), needed=True)
    r = solid.report
    assert r.applied and r.shells == 1 and r.method == "wrap" and r.wrap_distance == distance
    check = verify_solid(solid.vertices, solid.faces)
    assert check.reasons == [] and check.shells == 1
    h = r.resolution
    assert distance - h < r.input_to_output_mean and r.input_to_output_max <= distance + h
    assert r.output_to_input_max <= distance + h
    # the cavity is filled: a ball of radius R + distance, not a shell 2·distance thick
    assert 4 / 3 * np.pi * 10.9**3 < check.volume < 4 / 3 * np.pi * 11.3**3


def test_wrap_refused_soup_gives_closed_solids():
    v, f = meshes.triangle_soup(12)
    default = _repair(v, f).report
    assert default.status == "refused"
    r = _repair(v, f, solidify="wrap", wrap_distance=3.0).report
    assert r.status == "repaired" and r.verification.manifold3d_ok and r.verification.watertight
    assert r.solidify.applied and r.solidify.output_to_input_max <= 3.0 + r.solidify.resolution
    assert r.verification.shells == r.solidify.shells >= 1


def test_default_still_refuses_an_open_sheet():
    v, f = _bumpy_sheet()
    r = _repair(v, f).report
    assert r.status == "refused" and r.solidify.method == "none" and not r.solidify.applied


def test_thicken_on_a_closed_solid_is_not_applied_and_says_so():
    v, f = meshes.cube()
    out = _repair(v, f, solidify="thicken", thickness=1.0)
    r = out.report
    assert r.status == "already_solid" and len(out.faces) == 12
    assert not r.solidify.applied and "not applied" in (r.solidify.note or "")
    assert any("solidify=thicken not applied" in w for w in r.warnings)


def test_thickness_too_large_for_the_part_keeps_the_refusal_and_says_why():
    v, f = meshes.flat_sheet(4, 10.0)
    r = _repair(v, f, solidify="thicken", thickness=8.0).report
    assert r.status == "refused" and not r.solidify.applied
    assert "solidify=thicken not applied" in (r.reason or "") and "diagonal" in (r.reason or "")


def test_default_thickness_is_a_fraction_of_the_diagonal(monkeypatch):
    from worker.repair.solidify import solidify

    # the real default (1 %) needs the whole lattice budget: ten times it keeps the test quick
    monkeypatch.setattr(solidify, "THICKNESS_DIAGONAL", 10 * solidify.THICKNESS_DIAGONAL)
    v, f = _bumpy_sheet()
    s = _repair(v, f, solidify="thicken").report.solidify
    diagonal = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    assert s.source == "default" and s.thickness == pytest.approx(0.1 * diagonal) and s.applied


@pytest.mark.parametrize("params", [
    {"thickness": 1.0}, {"solidify": "wrap", "thickness": 1.0}, {"solidify": "thicken", "wrap_distance": 1.0},
    {"solidify_resolution": 0.1}, {"solidify": "thicken", "thickness": 0.0}, {"solidify": "wrap", "wrap_distance": -1},
    {"solidify": "thicken", "thickness": 5000.0}, {"solidify": "melt"},
])
def test_params_reject_solidify_options_that_do_not_apply_or_make_no_sense(params):
    with pytest.raises(ValidationError):
        RepairParams(**params)


def test_level_set_lattice_agrees_with_the_installed_manifold3d():
    assert _lattice_agrees()


def test_cli_solidify_thicken(tmp_path):
    from worker.cli import main

    v, f = meshes.flat_sheet(6, 10.0)
    (tmp_path / "in.stl").write_bytes(meshes.stl_bytes(v, f))
    args = ["repair", str(tmp_path / "in.stl"), "-o", str(tmp_path / "out.stl"), "-q", "--report"]
    assert main([*args, str(tmp_path / "none.json")]) == 1
    assert json.loads((tmp_path / "none.json").read_text())["status"] == "refused"
    assert main([*args, str(tmp_path / "r.json"), "--solidify", "thicken", "--thickness", "1.0"]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "repaired" and report["solidify"]["applied"]
    assert report["solidify"]["thickness"] == 1.0
    assert _manifold_volume(*_read(tmp_path / "out.stl")) == pytest.approx(100 + 40 * np.pi / 8, rel=0.02)
    assert main([*args, str(tmp_path / "bad.json"), "--thickness", "1.0"]) == 2  # without --solidify thicken


def _read(path):
    from worker.repair.io.stl import read_stl

    read = read_stl(path.read_bytes())  # a soup: corners welded where bit-identical
    vertices, inverse = np.unique(read.vertices, axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1)[read.faces]
