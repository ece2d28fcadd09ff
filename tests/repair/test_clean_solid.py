"""The clean-solid path: an input that is already one clean solid is said so, measured once and, when
large, checked by manifold3d only as far as its verdict needs; any defect takes the ordinary path."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from worker.repair import geometry
from worker.repair.finish import manifold_ahead, verify
from worker.repair.finish.verify import to_float32
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport


def _repair(vertices: np.ndarray, faces: np.ndarray):
    return repair_arrays(to_float32(vertices), np.asarray(faces, np.int64), InputReport(format="test"),
                         params=RepairParams())


def _sphere() -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=10.0)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces, np.int64)


def _defective(defect: str) -> tuple[np.ndarray, np.ndarray]:
    v, f = _sphere()
    f = f.copy()
    if defect == "flipped_face":
        f[0] = f[0, ::-1]
    elif defect == "hole":
        f = f[1:]
    elif defect == "duplicate_face":
        f = np.concatenate([f, f[:1]])
    elif defect == "inside_out":
        f = f[:, ::-1].copy()
    elif defect == "overlapping_shells":
        box = trimesh.creation.box(extents=(12.0, 12.0, 12.0))
        v = np.concatenate([v, np.asarray(box.vertices) + (8.0, 0.0, 0.0)])
        f = np.concatenate([f, np.asarray(box.faces, np.int64) + len(_sphere()[0])])
    return v, f


def test_a_clean_solid_takes_the_clean_path_and_comes_out_as_it_came_in() -> None:
    v, f = _sphere()
    out = _repair(v, f)
    r = out.report
    assert r.topology.clean_solid and r.status == "already_solid"
    assert r.verification.manifold3d_ok and r.verification.watertight and r.verification.shells == 1
    assert np.array_equal(out.faces, f) and np.array_equal(out.vertices, to_float32(v))
    # the volume verification reports is the shells stage's sum, the same number a fresh pass gives
    assert r.verification.volume == geometry.signed_volume_and_area(out.vertices, out.faces)[0]


def test_a_clean_solid_is_measured_once(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    real = verify.signed_volume_and_area

    def counting(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, float]:
        calls.append(len(faces))
        return real(vertices, faces)

    monkeypatch.setattr(verify, "signed_volume_and_area", counting)
    v, f = _sphere()
    assert _repair(v, f).report.verification.manifold3d_ok
    assert calls == []  # verification took the shells stage's sums
    assert _repair(*_defective("hole")).report.verification.manifold3d_ok
    assert calls == []  # one shell, unchanged after the fill: the same sharing
    _repair(*_defective("overlapping_shells"))
    assert len(calls) == 1  # two shells: the union's result is measured by verification itself


@pytest.mark.parametrize("defect", ["flipped_face", "hole", "duplicate_face", "inside_out", "overlapping_shells"])
def test_any_defect_takes_the_ordinary_path(defect: str) -> None:
    v, f = _defective(defect)
    out = _repair(v, f)
    r = out.report
    assert not r.topology.clean_solid
    assert r.verification.manifold3d_ok and r.verification.outward and r.verification.shells == 1
    assert r.status == ("already_solid" if defect == "inside_out" else "repaired")  # status: as before
    if defect == "flipped_face":  # the orientation follows face 0, then the shell is turned outward
        assert r.topology.faces_flipped_for_consistency in (1, len(f) - 1)
    elif defect == "hole":
        assert r.topology.borders == 1 and len(r.holes) == 1
    elif defect == "duplicate_face":
        assert r.cleanup.duplicate_faces == 1
    elif defect == "inside_out":
        assert np.array_equal(out.faces, f[:, ::-1])
    else:  # the union stage ran and merged the two shells
        assert r.intersections.pairs_intersecting > 0 and r.intersections.faces_removed_interior > 0


def test_a_large_clean_solid_has_manifold3d_stop_after_its_check(monkeypatch: pytest.MonkeyPatch) -> None:
    mesh = trimesh.creation.torus(major_radius=40, minor_radius=10, major_sections=400, minor_sections=200)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces, np.int64)
    monkeypatch.setattr(manifold_ahead, "AHEAD_MIN_FACES", 1000)
    r = _repair(v, f).report
    assert r.topology.clean_solid and r.verification.manifold3d_ok
    assert r.verification.manifold3d_scope == "manifold_check"
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]
    r = _repair(v, flipped).report
    assert not r.topology.clean_solid and r.verification.manifold3d_ok
    assert r.verification.manifold3d_scope == "ingest"  # the repaired mesh is judged by a whole ingest


def _obj_text(parts: list[tuple[np.ndarray, np.ndarray]]) -> str:
    lines, base = [], 1
    for i, (v, f) in enumerate(parts):
        lines.append(f"o part{i}")
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in to_float32(v)]
        lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in f]
        base += len(v)
    return "\n".join(lines) + "\n"


def test_a_file_of_several_clean_objects_is_not_one_clean_solid(tmp_path) -> None:
    from worker.repair.objects import repair_file

    v, f = _sphere()
    one, two = tmp_path / "one.obj", tmp_path / "two.obj"
    one.write_text(_obj_text([(v, f)]))
    two.write_text(_obj_text([(v, f), (v + (30.0, 0.0, 0.0), f)]))
    assert repair_file(one, {"stl": tmp_path / "one.stl"}).topology.clean_solid
    report = repair_file(two, {"stl": tmp_path / "two.stl"})
    assert len(report.objects) == 2 and all(o.status == "already_solid" for o in report.objects)
    assert not report.topology.clean_solid
