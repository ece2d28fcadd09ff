"""read_mesh / write_mesh: content sniffing and every format giving the same triangles."""

from __future__ import annotations

import io
import zipfile
from typing import get_args

import numpy as np
import pytest
import trimesh

from worker.repair.errors import (
    EmptyMeshError,
    Invalid3mfError,
    InvalidMeshError,
    NonFiniteMeshError,
    TruncatedMeshError,
    UnsupportedFormatError,
)
from worker.repair.io.formats import EXTENSIONS, format_from_extension, read_mesh, write_mesh
from worker.repair.io.stl import write_stl
from worker.repair.params import MeshFormat


def cube() -> tuple[np.ndarray, np.ndarray]:
    box = trimesh.creation.box(extents=(2.0, 3.0, 4.0))
    return np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int64)


def triangle_set(soup: np.ndarray) -> set[tuple]:
    """Oriented triangles as a set: each rotated to start at its smallest corner."""
    out = set()
    for tri in map(tuple, soup.reshape(-1, 3, 3).tolist()):
        corners = [tuple(c) for c in tri]
        k = corners.index(min(corners))
        out.add(tuple(corners[k:] + corners[:k]))
    return out


def model_xml(vertices: np.ndarray, faces: np.ndarray, transform: str | None = None) -> str:
    vs = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in vertices.tolist())
    ts = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in faces.tolist())
    item = f'<item objectid="1" transform="{transform}"/>' if transform else '<item objectid="1"/>'
    return (
        '<?xml version="1.0"?><model unit="millimeter" '
        'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02"><resources>'
        f'<object id="1" type="model"><mesh><vertices>{vs}</vertices><triangles>{ts}</triangles></mesh></object>'
        f"</resources><build>{item}</build></model>"
    )


def threemf_bytes(xml: str) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as archive:
        archive.writestr("3D/3dmodel.model", xml)
    return buf.getvalue()


@pytest.mark.parametrize("fmt", ["obj", "ply", "off"])
def test_read_mesh_trimesh_formats_same_triangles(fmt):
    vertices, faces = cube()
    exported = trimesh.Trimesh(vertices, faces, process=False).export(file_type=fmt)
    data = exported.encode() if isinstance(exported, str) else exported
    result = read_mesh(data)
    assert result.report.format == fmt
    assert result.report.triangles_read == 12
    assert result.report.vertices_read == 8
    expected = vertices[faces].reshape(-1, 3)
    tol = 1e-6 if fmt == "ply" else 1e-9  # trimesh writes PLY as float32
    assert np.allclose(result.vertices, expected, atol=tol)
    assert np.array_equal(result.faces, np.arange(36).reshape(12, 3))


def test_read_mesh_3mf_same_triangles():
    vertices, faces = cube()
    result = read_mesh(threemf_bytes(model_xml(vertices, faces)))
    assert result.report.format == "3mf"
    assert triangle_set(result.vertices) == triangle_set(vertices[faces])


def test_read_mesh_3mf_applies_build_transform():
    vertices, faces = cube()
    result = read_mesh(threemf_bytes(model_xml(vertices, faces, "1 0 0 0 1 0 0 0 1 10 20 30")))
    assert result.report.bbox_min == pytest.approx((9.0, 18.5, 28.0))
    assert result.report.bbox_max == pytest.approx((11.0, 21.5, 32.0))


def test_read_mesh_3mf_undefined_object():
    xml = model_xml(*cube()).replace('<item objectid="1"/>', '<item objectid="9"/>')
    with pytest.raises(Invalid3mfError, match="lib3mf refuses"):
        read_mesh(threemf_bytes(xml))


def test_read_mesh_zip_without_model():
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as archive:
        archive.writestr("readme.txt", "hi")
    with pytest.raises(Invalid3mfError, match="no 3D model part"):
        read_mesh(buf.getvalue())


def test_read_mesh_obj_polygons_and_unused_vertices_noted():
    data = b"# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 9 9 9\nf 1 2 3 4\n"
    result = read_mesh(data)
    assert result.report.triangles_read == 2
    assert result.report.vertices_read == 5
    warnings = " ".join(result.report.warnings)
    assert "1 faces in the file were triangulated" in warnings
    assert "1 of 5 vertices are used by no face" in warnings
    assert triangle_set(result.vertices) == triangle_set(
        np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], float)
    )


def test_read_mesh_obj_index_out_of_range():
    with pytest.raises(InvalidMeshError):
        read_mesh(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 7\n")


def test_read_mesh_obj_nan():
    with pytest.raises(NonFiniteMeshError):
        read_mesh(b"v 0 0 nan\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")


def test_read_mesh_textured_obj_needs_no_material_or_image():
    # a Rhino-style export: mtllib and usemtl, texture coordinates and normals on every corner, a
    # polygon continued over two lines; the material file and its image are not there
    data = (b"mtllib 00.mtl\nusemtl \nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n"
            b"vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
            b"f 1/1/1 2/2/1 3/3/1 \\\n 4/4/1\nf -5/1/1 -4/2/1 -1/3/1\n")
    result = read_mesh(data, filename_hint="wall.obj")
    assert result.report.triangles_read == 3
    assert triangle_set(result.vertices) == triangle_set(np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0], [1, 0, 0], [0, 0, 1]], float))


def test_read_mesh_obj_vertex_zero_is_invalid():
    with pytest.raises(InvalidMeshError, match="vertex 0"):
        read_mesh(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nf 0 1 2\n")


def test_read_mesh_glb_says_what_it_is():
    with pytest.raises(UnsupportedFormatError, match="glTF binary"):
        read_mesh(b"glTF" + bytes(200))


def test_read_mesh_missing_loader_module_is_not_the_files_fault(monkeypatch):
    # a module trimesh needs for a PLY is missing: that is an internal error, not invalid input
    def missing(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'PIL'")

    monkeypatch.setattr(trimesh, "load_mesh", missing)
    vertices, faces = cube()
    buf = io.BytesIO()
    trimesh.Trimesh(vertices, faces, process=False).export(buf, file_type="ply")
    with pytest.raises(ModuleNotFoundError):
        read_mesh(buf.getvalue())


def test_read_mesh_binary_stl_wins_over_misleading_extension(tmp_path):
    vertices, faces = cube()
    path = tmp_path / "part.obj"
    write_stl(path, vertices, faces)
    result = read_mesh(path)
    assert result.report.format == "stl-binary"
    assert result.report.triangles_read == 12


def test_read_mesh_truncated_stl_by_hint(tmp_path):
    vertices, faces = cube()
    write_stl(tmp_path / "a.stl", vertices, faces)
    with pytest.raises(TruncatedMeshError):
        read_mesh((tmp_path / "a.stl").read_bytes()[:-10], filename_hint="a.stl")


@pytest.mark.parametrize(
    ("data", "error"),
    [
        (b"", EmptyMeshError),
        (np.random.default_rng(3).bytes(5000), UnsupportedFormatError),
        (b"just some words\n", UnsupportedFormatError),
    ],
    ids=["empty", "garbage", "text"],
)
def test_read_mesh_unusable(data, error):
    with pytest.raises(error) as err:
        read_mesh(data)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("fmt", ["stl", "3mf", "obj", "ply"])
def test_write_mesh_roundtrip(tmp_path, fmt):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=7.3)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64)
    path = tmp_path / f"out{EXTENSIONS[fmt]}"
    write_mesh(path, vertices, faces, fmt)
    result = read_mesh(path)
    stored = vertices.astype(np.float32).astype(np.float64) if fmt in ("stl", "ply", "3mf") else vertices
    assert result.report.triangles_read == len(faces)
    if fmt == "3mf":  # lib3mf prints float32 to 9 decimals, not always the nearest: within an ulp
        assert np.allclose(result.vertices, stored[faces].reshape(-1, 3), rtol=2e-7, atol=1e-12)
    else:
        assert np.array_equal(result.vertices, stored[faces].reshape(-1, 3))


def test_write_mesh_unknown_format(tmp_path):
    with pytest.raises(ValueError, match="unknown output format"):
        write_mesh(tmp_path / "x.off", *cube(), "off")  # type: ignore[arg-type]


def test_format_extensions_cover_every_format_name():
    assert EXTENSIONS["stl"] == ".stl" and EXTENSIONS["3mf"] == ".3mf"
    assert set(EXTENSIONS) == set(get_args(MeshFormat))
    assert format_from_extension("dir/Part.STL") == "stl"
    assert format_from_extension("x.3mf") == "3mf"
    with pytest.raises(UnsupportedFormatError):
        format_from_extension("x.off")


def test_read_binary_stl_path_same_as_its_bytes(tmp_path):
    # a path to a binary STL is read straight into a numpy buffer (io.stl.read_binary_stl_file):
    # the same soup and report as the file's bytes, for the whole-file and the per-object readers
    from worker.repair.io.parts import read_mesh_parts

    path = tmp_path / "cube.stl"
    write_stl(path, *cube())
    by_bytes = read_mesh(path.read_bytes())
    for read in (read_mesh(path), read_mesh_parts(path).whole, read_mesh_parts(path).parts[0].read):
        assert read.vertices.dtype == by_bytes.vertices.dtype == np.float32
        assert np.array_equal(read.vertices, by_bytes.vertices) and np.array_equal(read.faces, by_bytes.faces)
        assert read.report == by_bytes.report
