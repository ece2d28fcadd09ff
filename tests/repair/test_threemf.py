"""3MF through lib3mf (worker/repair/io/threemf.py) and per-object repair (worker/repair/objects.py),
on fixtures made with lib3mf: units, a multi-part production package, single-quoted attributes,
plates of several objects, hostile packages."""

from __future__ import annotations

import io
import json
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.meshes import cracked_cube, cube, flat_sheet, obj_bytes, uv_sphere
from worker.repair.errors import Invalid3mfError
from worker.repair.io.formats import read_mesh
from worker.repair.io.threemf import MAX_COMPONENT_DEPTH, read_3mf_model
from worker.repair.io.threemf_write import _locale_kept
from worker.repair.objects import repair_path

lib3mf = pytest.importorskip("lib3mf")

NS = 'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02"'


def _transform(tx: float = 0.0, ty: float = 0.0, tz: float = 0.0):
    t = lib3mf.Transform()
    for r in range(3):
        for c in range(3):
            t.Fields[r][c] = 1.0 if r == c else 0.0
    t.Fields[3][0], t.Fields[3][1], t.Fields[3][2] = tx, ty, tz
    return t


def _add_mesh(model, name: str, vertices: np.ndarray, faces: np.ndarray):
    mesh = model.AddMeshObject()
    mesh.SetName(name)
    positions = []
    for x, y, z in vertices.tolist():
        p = lib3mf.Position()
        p.Coordinates[0], p.Coordinates[1], p.Coordinates[2] = x, y, z
        positions.append(p)
    triangles = []
    for a, b, c in faces.tolist():
        t = lib3mf.Triangle()
        t.Indices[0], t.Indices[1], t.Indices[2] = a, b, c
        triangles.append(t)
    mesh.SetGeometry(positions, triangles)
    return mesh


def lib3mf_file(path: Path, objects: list[tuple[str, np.ndarray, np.ndarray, tuple[float, float, float]]], *,
                unit: str = "MilliMeter", production: bool = False) -> Path:
    """A package written by lib3mf: one build item per object (name, vertices, faces, translation)."""
    wrapper = lib3mf.get_wrapper()
    model = wrapper.CreateModel()
    model.SetUnit(getattr(lib3mf.ModelUnit, unit))
    for i, (name, v, f, offset) in enumerate(objects):
        mesh = _add_mesh(model, name, v, f)
        if production:  # each mesh in its own model part, as Bambu Studio and OrcaSlicer write them
            mesh.SetPackagePart(model.FindOrCreatePackagePart(f"/3D/Objects/object_{i + 1}.model"))
        model.AddBuildItem(mesh, _transform(*offset))
    with _locale_kept():  # lib3mf's writer leaves the process in the C locale
        model.QueryWriter("3mf").WriteToFile(str(path))
    return path


def package(model_xml: str, extra: dict[str, str] | None = None) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("[Content_Types].xml", '<?xml version="1.0" encoding="UTF-8"?><Types xmlns="http://schemas.'
                    'openxmlformats.org/package/2006/content-types"><Default Extension="rels" ContentType="'
                    'application/vnd.openxmlformats-package.relationships+xml"/><Default Extension="model" '
                    'ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>')
        zf.writestr("_rels/.rels", '<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.'
                    'openxmlformats.org/package/2006/relationships"><Relationship Target="/3D/3dmodel.model" '
                    'Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
        zf.writestr("3D/3dmodel.model", model_xml)
        for name, text in (extra or {}).items():
            zf.writestr(name, text)
    return buf.getvalue()


def read_back(path: Path) -> tuple[int, list[tuple[str, tuple[float, float, float]]], dict[str, str], bool]:
    """(unit, [(object name, build translation)], metadata, has thumbnail) as lib3mf reads ``path``."""
    model = lib3mf.get_wrapper().CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(path))
    items = model.GetBuildItems()
    placed = []
    while items.MoveNext():
        item = items.GetCurrent()
        t = item.GetObjectTransform().Fields
        placed.append((item.GetObjectResource().GetName(), (t[3][0], t[3][1], t[3][2])))
    group = model.GetMetaDataGroup()
    meta = {}
    for i in range(group.GetMetaDataCount()):
        entry = group.GetMetaData(i)
        meta[entry.GetName()] = entry.GetValue()
    return int(model.GetUnit()), placed, meta, bool(model.HasPackageThumbnailAttachment())


@pytest.mark.parametrize(("unit", "mm"), [("Inch", 25.4), ("MicroMeter", 0.001), ("CentiMeter", 10.0),
                                          ("MilliMeter", 1.0)])
def test_read_3mf_units_come_out_in_millimetres(tmp_path, unit, mm):
    v, f = cube(2.0)
    result = read_mesh(lib3mf_file(tmp_path / "u.3mf", [("cube", v, f, (1.0, 0.0, 0.0))], unit=unit))
    extent = np.subtract(result.report.bbox_max, result.report.bbox_min)
    assert extent == pytest.approx((2.0 * mm,) * 3, rel=1e-6)
    assert result.report.bbox_min[0] == pytest.approx(1.0 * mm, rel=1e-6)
    assert result.report.unit == {"Inch": "inch", "MicroMeter": "micron", "CentiMeter": "centimeter",
                                  "MilliMeter": "millimeter"}[unit]
    assert result.report.scale_to_mm == pytest.approx(mm)


def test_read_3mf_production_package_with_parts_in_3d_objects(tmp_path):
    v, f = cube(10.0)
    path = lib3mf_file(tmp_path / "prod.3mf", [("left", v, f, (0, 0, 0)), ("right", v, f, (20, 0, 0))],
                       production=True)
    assert any(n.startswith("3D/Objects/") for n in zipfile.ZipFile(path).namelist())
    model = read_3mf_model(path.read_bytes())
    assert [p.name for p in model.parts] == ["left", "right"]
    assert read_mesh(path).report.bbox_max == pytest.approx((30.0, 10.0, 10.0))


def test_read_3mf_single_quoted_attributes():
    v, f = cube(4.0)
    vs = "".join(f"<vertex x='{x}' y='{y}' z='{z}'/>" for x, y, z in v.tolist())
    ts = "".join(f"<triangle v1='{a}' v2='{b}' v3='{c}'/>" for a, b, c in f.tolist())
    xml = (f"<?xml version='1.0' encoding='UTF-8'?><model unit='inch' {NS.replace(chr(34), chr(39))}><resources>"
           f"<object id='1' type='model' name='quoted'><mesh><vertices>{vs}</vertices><triangles>{ts}</triangles>"
           "</mesh></object></resources><build><item objectid='1'/></build></model>")
    model = read_3mf_model(package(xml))
    assert model.parts[0].name == "quoted" and model.unit == "inch"
    assert np.ptp(model.merged()[0], axis=0) == pytest.approx((4 * 25.4,) * 3)


def test_hostile_packages_end_invalid_3mf_within_a_second():
    tri = ('<mesh><vertices><vertex x="0" y="0" z="0"/><vertex x="1" y="0" z="0"/><vertex x="0" y="1" z="0"/>'
           '</vertices><triangles><triangle v1="0" v2="1" v3="2"/></triangles></mesh>')
    chain = f'<object id="1" type="model">{tri}</object>' + "".join(
        f'<object id="{i}" type="model"><components><component objectid="{i - 1}"/></components></object>'
        for i in range(2, 32))
    cases = {
        "300k unclosed objects": f'<?xml version="1.0"?><model unit="millimeter" {NS}><resources>'
                                 + '<object id="1" type="model">' * 300_000,
        "30-level chain": f'<?xml version="1.0"?><model unit="millimeter" {NS}><resources>{chain}</resources>'
                          '<build><item objectid="31"/></build></model>',
        "cycle": f'<?xml version="1.0"?><model unit="millimeter" {NS}><resources><object id="1" type="model">'
                 '<components><component objectid="2"/></components></object><object id="2" type="model">'
                 '<components><component objectid="1"/></components></object></resources><build>'
                 '<item objectid="1"/></build></model>',
    }
    assert MAX_COMPONENT_DEPTH < 30
    for what, xml in cases.items():
        data = package(xml)
        t0 = time.perf_counter()
        with pytest.raises(Invalid3mfError) as err:
            read_mesh(data)
        assert time.perf_counter() - t0 < 1.0, what
        assert err.value.code == "invalid_3mf"
    assert len(package(cases["300k unclosed objects"])) < 40_000


def test_repair_plate_object_by_object_keeps_names_transforms_metadata(tmp_path):
    """A plate: two cracked cubes and a solid one, each its own object; the output 3MF keeps them."""
    crack_v, crack_f = cracked_cube(size=10.0)
    solid_v, solid_f = cube(10.0)
    src = lib3mf_file(tmp_path / "plate.3mf", [("bracket", crack_v, crack_f, (0, 0, 0)),
                                               ("spacer", solid_v, solid_f, (30, 0, 0)),
                                               ("lid", crack_v, crack_f, (0, 30, 0))], unit="CentiMeter")
    out3, outs = tmp_path / "out.3mf", tmp_path / "out.stl"
    run = repair_path(src, {"3mf": out3, "stl": outs}, job_id="job-1", thumbnail=lambda v, f, k: b"\x89PNG fake")
    report = run.outcome.report
    assert report.status == "repaired" and report.input.unit == "centimeter" and report.input.objects == 3
    assert [(o.name, o.status, o.in_output) for o in report.objects] == [
        ("bracket", "repaired", True), ("spacer", "already_solid", True), ("lid", "repaired", True)]
    assert report.objects[0].matches > 0 and report.objects[1].matches == 0
    assert report.objects[2].transform is not None and report.objects[2].transform[7] == pytest.approx(300.0)
    unit, placed, meta, thumb = read_back(out3)
    assert unit == 1 and thumb  # millimetres
    assert [name for name, _ in placed] == ["bracket", "spacer", "lid"]
    assert [t for _, t in placed] == [pytest.approx((0, 0, 0)), pytest.approx((300, 0, 0)), pytest.approx((0, 300, 0))]
    assert meta["Application"] == "printprep" and meta["Title"] == "plate" and meta["job_id"] == "job-1"
    assert json.loads(meta["repair"])["objects"] == 3
    stl = read_mesh(outs)
    assert stl.report.triangles_read == len(run.outcome.faces)
    assert stl.report.bbox_max == pytest.approx((400.0, 400.0, 100.0), abs=1e-3)
    assert report.verification.watertight and report.verification.manifold3d_ok
    assert not any("overlap" in w for w in report.warnings)


def test_repair_plate_names_overlapping_objects(tmp_path):
    v, f = cube(10.0)
    src = lib3mf_file(tmp_path / "p.3mf", [("a", v, f, (0, 0, 0)), ("b", v, f, (5, 5, 5)), ("c", v, f, (50, 0, 0))])
    report = repair_path(src, {"stl": tmp_path / "o.stl"}).outcome.report
    assert [w for w in report.warnings if "overlap" in w] == ["objects 'a' and 'b' overlap in the build (bounding boxes)"]


def test_repair_plate_a_failing_object_does_not_sink_the_others(tmp_path):
    solid_v, solid_f = cube(10.0)
    sheet_v, sheet_f = flat_sheet()
    src = lib3mf_file(tmp_path / "plate.3mf", [("good", solid_v, solid_f, (0, 0, 0)),
                                               ("sheet", sheet_v, sheet_f, (40, 0, 0))])
    run = repair_path(src, {"3mf": tmp_path / "o.3mf"})
    report = run.outcome.report
    assert report.ok
    assert [(o.name, o.status, o.in_output) for o in report.objects] == [("good", "already_solid", True),
                                                                         ("sheet", "refused", False)]
    assert any("'sheet' left out" in w for w in report.warnings)
    assert [name for name, _ in read_back(tmp_path / "o.3mf")[1]] == ["good"]


def test_build_item_that_flattens_its_object_is_not_reported_solid(tmp_path):
    """An item whose transform scales x by 0 places a flat square: repaired in its own frame the
    cube would be "already_solid" while the file written is flat; repaired as placed it is
    refused (no volume), and a rotated, mirrored, scaled placement still keeps its frame."""
    v, f = cube(10.0)
    body = "".join(f'<vertex x="{x}" y="{y}" z="{z}"/>' for x, y, z in v)
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in f)

    def model(transform: str) -> str:
        return (f'<?xml version="1.0" encoding="UTF-8"?><model unit="millimeter" {NS}><resources><object id="1" '
                f'type="model"><mesh><vertices>{body}</vertices><triangles>{tris}</triangles></mesh></object>'
                f'</resources><build><item objectid="1" transform="{transform}"/></build></model>')

    flat = tmp_path / "flat.3mf"
    flat.write_bytes(package(model("0 0 0 0 1 0 0 0 1 5 0 0")))
    report = repair_path(flat, {"stl": tmp_path / "flat.stl"}).outcome.report
    assert report.status == "refused" and report.verification.volume == 0.0
    assert not (tmp_path / "flat.stl").exists()
    kept = tmp_path / "mirrored.3mf"
    kept.write_bytes(package(model("0 -2 0 2 0 0 0 0 -2 5 0 0")))  # a quarter turn, mirrored, scaled by 2
    run = repair_path(kept, {"stl": tmp_path / "m.stl"})
    assert run.outcome.report.status == "already_solid" and run.outcome.report.objects == []
    assert run.outcome.report.verification.volume == pytest.approx(8000.0)
    out = read_mesh(tmp_path / "m.stl")
    assert out.report.bbox_min == pytest.approx((5.0, -20.0, -20.0)) and out.report.bbox_max == pytest.approx((25.0, 0.0, 0.0))


def test_repair_obj_groups_object_by_object(tmp_path):
    v, f = cracked_cube(size=10.0)
    w, g = cube(5.0)
    text = obj_bytes(np.vstack([v, w + 20]), np.vstack([f, g + len(v)])).decode().splitlines()
    first_face = next(i for i, line in enumerate(text) if line.startswith("f "))
    text.insert(first_face + len(f), "o small")
    text.insert(first_face, "o big")
    src = tmp_path / "groups.obj"
    src.write_text("\n".join(text) + "\n")
    report = repair_path(src, {"stl": tmp_path / "o.stl"}).outcome.report
    assert [(o.name, o.status) for o in report.objects] == [("big", "repaired"), ("small", "already_solid")]
    assert report.ok and report.input.objects == 2


def test_obj_groups_of_one_surface_stay_one_object(tmp_path):
    """One closed solid written with a group per part of its surface (per material or CAD face,
    as exporters do), the groups' faces on shared vertices. Split into objects, the two halves of
    a sphere were each closed across the equator into two touching solids, and a cube's six
    sides were six flat sheets, all refused; as one surface each is a solid as read. A body on
    vertices of its own stays its own object, also where it touches another at equal coordinates."""
    v, f = uv_sphere(24, 12)
    north = v[f].mean(axis=1)[:, 2] > 0
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
    for name, half in (("north", north), ("south", ~north)):
        lines += [f"g {name}", f"usemtl {name}"] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f[half]]
    halves = tmp_path / "halves.obj"
    halves.write_text("\n".join(lines) + "\n")
    run = repair_path(halves, {"stl": tmp_path / "h.stl"})
    report = run.outcome.report
    assert report.status == "already_solid" and report.input.objects == 1 and report.objects == []
    assert report.verification.watertight and len(run.outcome.faces) == len(f)
    assert report.verification.volume == pytest.approx(float(np.sum(np.einsum("ij,ij->i", v[f[:, 0]],
                                                        np.cross(v[f[:, 1]], v[f[:, 2]])))) / 6.0)

    cv, cf = cube(10.0)
    side = np.arange(len(cf)) // 2  # two triangles per side
    lines = [f"v {x} {y} {z}" for x, y, z in cv] + [f"v {x + 10} {y} {z}" for x, y, z in cv]
    for k in range(6):
        lines += [f"o side{k}"] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in cf[side == k]]
    lines += ["o spare"] + [f"f {a + 9} {b + 9} {c + 9}" for a, b, c in cf]  # touches side3 at x = 10
    sides = tmp_path / "sides.obj"
    sides.write_text("\n".join(lines) + "\n")
    report = repair_path(sides, {"stl": tmp_path / "s.stl"}).outcome.report
    assert report.ok and report.input.objects == 2
    assert [(o.name, o.status, o.in_output) for o in report.objects] == [("side0", "already_solid", True),
                                                                         ("spare", "already_solid", True)]
    assert report.verification.volume == pytest.approx(2000.0)


def test_single_object_repair_matches_the_pipeline(tmp_path):
    from worker.repair.pipeline import repair_file as pipeline_repair_file

    src = tmp_path / "c.stl"
    from tests.meshes import cracked_cube_stl

    src.write_bytes(cracked_cube_stl())
    mine = repair_path(src, {"stl": tmp_path / "a.stl"}).outcome.report
    theirs = pipeline_repair_file(src, {"stl": tmp_path / "b.stl"})
    assert mine.objects == [] and mine.status == theirs.status
    assert len(mine.matches) == len(theirs.matches) and len(mine.holes) == len(theirs.holes)
    assert (tmp_path / "a.stl").read_bytes() == (tmp_path / "b.stl").read_bytes()


@pytest.mark.skipif(__import__("shutil").which("prusa-slicer") is None, reason="prusa-slicer is not installed")
def test_prusaslicer_reads_repaired_plate_as_manifold(tmp_path):
    import subprocess

    crack_v, crack_f = cracked_cube(size=10.0)
    src = lib3mf_file(tmp_path / "plate.3mf", [("a", crack_v, crack_f, (0, 0, 0)), ("b", *cube(10.0), (30, 0, 0))],
                      unit="CentiMeter")
    from worker.render.preview import render_thumbnail

    repair_path(src, {"3mf": tmp_path / "o.3mf", "stl": tmp_path / "o.stl"}, thumbnail=render_thumbnail)
    for out in ("o.3mf", "o.stl"):
        info = subprocess.run(["prusa-slicer", "--info", str(tmp_path / out)], capture_output=True, text=True,
                              timeout=60).stdout
        assert "manifold = yes" in info and "manifold = no" not in info, info
    assert zipfile.ZipFile(tmp_path / "o.3mf").read("Metadata/thumbnail.png")[:4] == b"\x89PNG"
