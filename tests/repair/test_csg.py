"""CSG of solids (worker.repair.csg) and `printprep csg`, checked against manifold3d's booleans."""

from __future__ import annotations

import manifold3d
import numpy as np
import pytest

from tests import meshes
from worker.cli import main
from worker.repair.csg import csg_arrays
from worker.repair.finish.verify import signed_volume, verify_solid
from worker.repair.params import RepairParams


def _manifold(v, f):
    return manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.ascontiguousarray(v, np.float32),
                                               tri_verts=np.ascontiguousarray(f, np.uint32)))


def _operands():
    box = meshes.cube(10.0)
    ball = meshes.uv_sphere(32, 16, radius=6.5)
    return box, (ball[0] + 10.0, ball[1])


@pytest.mark.parametrize("op", ["union", "intersection", "difference"])
def test_csg_matches_manifold3d(op):
    box, ball = _operands()
    outcome = csg_arrays([box, ball], ["box", "ball"], op, params=RepairParams())
    v, f = outcome.results[op]
    a, b = _manifold(*box), _manifold(*ball)
    expected = {"union": a + b, "intersection": a ^ b, "difference": a - b}[op].volume()
    assert verify_solid(v, f).reasons == []
    assert signed_volume(v, f) == pytest.approx(expected, rel=1e-5)  # manifold3d works in float32
    assert outcome.report.status == "done" and outcome.report.results[op].intersections.pairs_intersecting > 0


def test_csg_repairs_an_open_operand_first():
    box, ball = _operands()
    open_box = (box[0], box[1][1:])  # one triangle missing: a hole the pipeline closes
    outcome = csg_arrays([open_box, ball], ["open", "ball"], "union", params=RepairParams())
    assert outcome.report.inputs[0].repaired_first and outcome.report.inputs[0].repair_status == "repaired"
    assert not outcome.report.inputs[1].repaired_first
    assert verify_solid(*outcome.results["union"]).reasons == []


def test_csg_of_disjoint_solids_has_an_empty_intersection():
    box, ball = _operands()
    far = (ball[0] + 100.0, ball[1])
    outcome = csg_arrays([box, far], ["box", "far"], "all", params=RepairParams())
    assert outcome.report.results["intersection"].empty
    assert signed_volume(*outcome.results["union"]) == pytest.approx(1000.0 + signed_volume(*far), rel=1e-9)


def test_printprep_csg_all_writes_three_results(tmp_path):
    box, ball = _operands()
    (tmp_path / "a.stl").write_bytes(meshes.stl_bytes(*box))
    (tmp_path / "b.stl").write_bytes(meshes.stl_bytes(*ball))
    out = tmp_path / "out.stl"
    assert main(["csg", str(tmp_path / "a.stl"), str(tmp_path / "b.stl"), "--op", "all", "-o", str(out),
                 "--report", str(tmp_path / "r.json")]) == 0
    volumes = {op: _manifold_from_stl(tmp_path / f"out.{op}.stl").volume() for op in ("union", "intersection",
                                                                                      "difference")}
    ball_volume = signed_volume(*ball)
    assert volumes["union"] == pytest.approx(1000.0 + ball_volume - volumes["intersection"], rel=1e-5)
    assert volumes["difference"] + volumes["intersection"] == pytest.approx(1000.0, rel=1e-5)
    assert '"kind": "csg"' in (tmp_path / "r.json").read_text()


def _manifold_from_stl(path):
    from worker.repair.io.formats import read_mesh
    from worker.repair.topology.cleanup import clean_soup

    read = read_mesh(path)
    clean = clean_soup(read.vertices, read.faces)
    solid = _manifold(clean.vertices, clean.faces)
    assert solid.status() == manifold3d.Error.NoError
    return solid
