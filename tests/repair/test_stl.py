"""read_stl / write_stl: binary and ASCII, and every way a file can be unusable."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from worker.repair.errors import (
    EmptyMeshError,
    InvalidMeshError,
    NonFiniteMeshError,
    TruncatedMeshError,
    UnsupportedFormatError,
)
from worker.repair.geometry import FACE_BLOCK
from worker.repair.io.stl import read_binary_stl_file, read_stl, write_stl

RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def cube_soup(size: float = 10.0) -> np.ndarray:
    """(36, 3) float64: the 12 triangles of a cube, three corners each."""
    box = trimesh.creation.box(extents=(size, size, size))
    return np.asarray(box.vertices)[np.asarray(box.faces)].reshape(-1, 3)


def binary_stl(corners: np.ndarray, *, header: bytes = b"test", count: int | None = None) -> bytes:
    """Binary STL bytes for a soup (3m, 3); ``count`` overrides the header count."""
    m = len(corners) // 3
    records = np.zeros(m, RECORD)
    records["vertices"] = corners.reshape(m, 3, 3)
    n = m if count is None else count
    return header.ljust(80, b" ") + np.uint32(n).tobytes() + records.tobytes()


def ascii_stl(corners: np.ndarray, *, per_facet: int = 3, upper: bool = False) -> bytes:
    lines = ["solid cube"]
    for tri in corners.reshape(-1, per_facet, 3):
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [f"      vertex {x!r} {y!r} {z!r}" for x, y, z in tri.tolist()]
        lines += ["    endloop", "  endfacet"]
    lines.append("endsolid cube")
    text = "\n".join(lines) + "\n"
    return (text.upper() if upper else text).encode()


def test_write_read_stl_binary_roundtrip(tmp_path):
    soup = cube_soup()
    faces = np.arange(len(soup)).reshape(-1, 3)
    path = tmp_path / "cube.stl"
    write_stl(path, soup, faces)
    data = path.read_bytes()
    assert len(data) == 84 + 50 * 12
    assert not data.startswith(b"solid")

    result = read_stl(data)
    assert np.array_equal(result.vertices, soup.astype(np.float32).astype(np.float64))
    assert np.array_equal(result.faces, np.arange(36).reshape(12, 3))
    report = result.report
    assert (report.format, report.bytes, report.triangles_declared) == ("stl-binary", len(data), 12)
    assert (report.triangles_read, report.vertices_read) == (12, 36)
    assert report.bbox_min == (-5.0, -5.0, -5.0) and report.bbox_max == (5.0, 5.0, 5.0)
    assert report.bbox_diagonal == pytest.approx(10 * np.sqrt(3))
    assert report.warnings == []

    # stored normals are the outward unit normals of the (float32) corners
    records = np.frombuffer(data, RECORD, 12, 84)
    centroids = records["vertices"].mean(axis=1)
    normals = records["normal"].astype(np.float64)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert (np.einsum("ij,ij->i", normals, centroids) > 0).all()


def test_write_stl_degenerate_face_gets_zero_normal(tmp_path):
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    write_stl(tmp_path / "d.stl", vertices, np.array([[0, 1, 2]]))
    records = np.frombuffer((tmp_path / "d.stl").read_bytes(), RECORD, 1, 84)
    assert np.array_equal(records["normal"][0], [0, 0, 0])


def test_write_stl_many_blocks_records_are_the_float32_corners_and_their_normals(tmp_path):
    # more faces than one block, faces in shuffled order, some degenerate: every record is its face's
    # float32 corners and the unit normal of those corners (float64 cross product), 0 where degenerate
    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(5000, 3)) * 40
    m = 2 * FACE_BLOCK + 777
    faces = rng.integers(0, len(vertices), size=(m, 3))
    faces[::1000, 2] = faces[::1000, 1]  # repeated vertex: zero normal
    write_stl(tmp_path / "many.stl", vertices, faces)
    records = np.frombuffer((tmp_path / "many.stl").read_bytes(), RECORD, m, 84)
    corners = vertices.astype(np.float32)[faces]
    assert np.array_equal(records["vertices"], corners)
    wide = corners.astype(np.float64)
    cross = np.cross(wide[:, 1] - wide[:, 0], wide[:, 2] - wide[:, 0])
    length = np.linalg.norm(cross, axis=1)
    expected = np.divide(cross, length[:, None], out=np.zeros_like(cross), where=length[:, None] > 0)
    assert np.allclose(records["normal"], expected, atol=1e-6)
    assert np.array_equal(records["normal"][::1000], np.zeros((len(faces[::1000]), 3), np.float32))
    assert not records["attr"].any()


def test_read_binary_stl_file_reads_as_read_stl_does(tmp_path):
    data = binary_stl(cube_soup(), header=b"solid cube")
    path = tmp_path / "cube.stl"
    path.write_bytes(data)
    direct, from_file = read_stl(data), read_binary_stl_file(path)
    assert from_file is not None
    assert from_file.vertices.dtype == direct.vertices.dtype == np.float32
    assert np.array_equal(from_file.vertices, direct.vertices) and np.array_equal(from_file.faces, direct.faces)
    assert from_file.report == direct.report


@pytest.mark.parametrize("content", [
    pytest.param(lambda: binary_stl(cube_soup(), count=11), id="count-disagrees"),
    pytest.param(lambda: binary_stl(cube_soup(), header=b"PK\x03\x04"), id="zip-magic"),
    pytest.param(lambda: ascii_stl(cube_soup()), id="ascii"),
    pytest.param(lambda: b"solid x\n", id="short"),
])
def test_read_binary_stl_file_leaves_other_files_to_the_byte_reader(tmp_path, content):
    path = tmp_path / "x.stl"
    path.write_bytes(content())
    assert read_binary_stl_file(path) is None


def test_read_stl_binary_with_solid_header_is_binary():
    soup = cube_soup()
    data = binary_stl(soup, header=b"solid exported by a CAD tool")
    result = read_stl(data)
    assert result.report.format == "stl-binary"
    assert np.array_equal(result.vertices, soup)


@pytest.mark.parametrize("declared", [20, 5, 0])
def test_read_stl_header_count_disagrees_whole_records(declared):
    data = binary_stl(cube_soup(), count=declared)
    result = read_stl(data)
    assert result.report.triangles_declared == declared
    assert result.report.triangles_read == 12
    assert len(result.report.warnings) == 1
    assert f"declares {declared}" in result.report.warnings[0]


def test_read_stl_trailing_bytes_after_declared_triangles():
    data = binary_stl(cube_soup()) + b"\x00" * 7
    result = read_stl(data)
    assert result.report.triangles_read == 12
    assert "7 bytes" in result.report.warnings[0]


def test_read_stl_truncated_mid_record():
    data = binary_stl(cube_soup())[:-20]
    with pytest.raises(TruncatedMeshError, match="declares 12 triangles"):
        read_stl(data)


def test_read_stl_header_only_with_count_is_truncated():
    with pytest.raises(TruncatedMeshError):
        read_stl(b"x" * 80 + np.uint32(3).tobytes())


def test_read_stl_shorter_than_header():
    with pytest.raises(TruncatedMeshError, match="shorter than the 84-byte"):
        read_stl(b"\x01\x02\x03" * 10)


@pytest.mark.parametrize(
    "data", [b"", b"x" * 80 + np.uint32(0).tobytes(), b"solid empty\nendsolid empty\n"], ids=["zero-bytes", "zero-count", "ascii"]
)
def test_read_stl_empty(data):
    with pytest.raises(EmptyMeshError):
        read_stl(data)


def test_read_stl_nan_coordinates_counted():
    soup = cube_soup()
    soup[4, 1] = np.nan
    soup[5, 2] = np.inf
    with pytest.raises(NonFiniteMeshError, match="2 vertices in 1 of 12 triangles"):
        read_stl(binary_stl(soup))


def test_read_stl_random_garbage_is_not_a_mesh():
    data = np.random.default_rng(7).bytes(1000)
    with pytest.raises(UnsupportedFormatError) as err:
        read_stl(data)
    assert "\n" not in str(err.value)


def test_read_stl_text_that_is_not_stl():
    with pytest.raises(InvalidMeshError):
        read_stl(b"hello, this is a text file that is certainly not a mesh\n" * 5)


@pytest.mark.parametrize("upper", [False, True])
def test_read_stl_ascii_matches_binary(upper):
    soup = cube_soup()
    result = read_stl(ascii_stl(soup, upper=upper))
    assert result.report.format == "stl-ascii"
    assert result.report.triangles_declared is None
    assert result.report.triangles_read == 12
    assert np.array_equal(result.vertices, soup)
    assert np.array_equal(result.faces, np.arange(36).reshape(12, 3))


def test_read_stl_ascii_quad_facets_fan_triangulated():
    quads = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    result = read_stl(ascii_stl(quads, per_facet=4))
    assert result.report.triangles_read == 4
    assert np.array_equal(result.vertices[:6], quads[[0, 1, 2, 0, 2, 3]])
    assert "2 facets with more than 3 vertices" in result.report.warnings[0]


def test_read_stl_ascii_facet_with_two_vertices():
    text = b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid s\n"
    with pytest.raises(InvalidMeshError, match="fewer than 3 vertices"):
        read_stl(text)


def test_read_stl_ascii_bad_number():
    text = ascii_stl(cube_soup()).replace(b"vertex 5.0", b"vertex 5.0x", 1)
    with pytest.raises(InvalidMeshError, match="not a number"):
        read_stl(text)


def test_read_stl_ascii_truncated_inside_facet():
    text = ascii_stl(cube_soup())
    cut = text[: text.rfind(b"endloop")]
    with pytest.raises(TruncatedMeshError):
        read_stl(cut)


def test_read_stl_ascii_nan():
    text = ascii_stl(cube_soup()).replace(b"vertex 5.0", b"vertex nan", 1)
    with pytest.raises(NonFiniteMeshError, match="1 vertices in 1 of 12"):
        read_stl(text)


@pytest.mark.slow
def test_read_stl_million_triangles():
    # the speed is the benchmark's (bench/speed.py); this checks the count at scale
    rng = np.random.default_rng(0)
    records = np.zeros(1_000_000, RECORD)
    records["vertices"] = rng.random((1_000_000, 3, 3), dtype=np.float32)
    data = b"solid big".ljust(80) + np.uint32(1_000_000).tobytes() + records.tobytes()
    result = read_stl(data)
    assert result.report.triangles_read == 1_000_000
    assert np.array_equal(result.vertices.reshape(-1, 3, 3), records["vertices"])


def _read_result(path) -> tuple[np.ndarray, np.ndarray, dict]:
    got = read_binary_stl_file(path)
    assert got is not None
    return got.vertices, got.faces, got.report.model_dump()


@pytest.mark.parametrize("threads", [True, False])
def test_read_ahead_gives_the_read_of_the_file(tmp_path, monkeypatch, threads):
    """The read started ahead (the CLI starts it before importing the pipeline) is the file's read: the same
    soup and report as reading it then; with no core to spare nothing starts and the file is read then."""
    from worker.repair import background
    from worker.repair.io import stl_records

    monkeypatch.setattr(background, "THREADS", threads)
    corners = cube_soup() * np.array([1.0, -2.0, 3.0])
    corners[5] = [0.0, -0.0, 7.5]
    path = tmp_path / "cube.stl"
    path.write_bytes(binary_stl(corners))
    v0, f0, report0 = _read_result(path)
    assert stl_records.read_ahead(path) is threads
    v1, f1, report1 = _read_result(path)
    np.testing.assert_array_equal(v0, v1)
    np.testing.assert_array_equal(f0, f1)
    assert report0 == report1
    assert not stl_records._ahead  # handed over once
    from worker.repair.topology import weld

    assert len(weld._ahead) == int(threads and kernels_built())  # the corners' grouping made ahead, for v1 only
    welded0, welded1 = weld.weld_vertices(v0.copy(), f0), weld.weld_vertices(v1, f1)
    assert not weld._ahead  # taken by the weld of that very array
    for name in ("vertices", "faces", "inverse"):
        np.testing.assert_array_equal(getattr(welded0, name), getattr(welded1, name))
    assert (welded0.n_welded, welded0.n_unreferenced) == (welded1.n_welded, welded1.n_unreferenced) == (27, 0)


def kernels_built() -> bool:
    from worker.repair.topology import kernels

    return kernels.available()


def test_grouping_made_ahead_is_only_for_its_own_array():
    """The weld takes a grouping handed to it only for the very array it was made for (not an equal copy)."""
    from worker.repair.topology import weld

    soup = cube_soup().astype(np.float32)
    faces = np.arange(len(soup)).reshape(-1, 3)
    expected = weld.weld_vertices(soup, faces)
    weld.group_ahead(soup, weld.group_identical_rows(soup))
    copy = weld.weld_vertices(soup.copy(), faces)
    assert len(weld._ahead) == 1  # not taken by the copy
    same = weld.weld_vertices(soup, faces)
    assert not weld._ahead
    for got in (copy, same):
        np.testing.assert_array_equal(got.vertices, expected.vertices)
        np.testing.assert_array_equal(got.faces, expected.faces)


def test_read_ahead_of_a_file_changed_since_is_not_used(tmp_path, monkeypatch):
    """A file rewritten between the read ahead and the read is read again: its new soup, not the old one."""
    from worker.repair import background
    from worker.repair.io import stl_records

    monkeypatch.setattr(background, "THREADS", True)
    path = tmp_path / "cube.stl"
    path.write_bytes(binary_stl(cube_soup(10.0)))
    assert stl_records.read_ahead(path)
    stl_records._ahead[next(iter(stl_records._ahead))].result()  # the old file read
    path.write_bytes(binary_stl(np.vstack([cube_soup(20.0), cube_soup(5.0)])))
    vertices, faces, report = _read_result(path)
    assert len(faces) == 24 and tuple(report["bbox_max"]) == (10.0, 10.0, 10.0)
    stl_records._ahead.clear()
    other = tmp_path / "not.stl"
    other.write_bytes(b"PK\x03\x04" + b"\0" * 80)
    assert stl_records.read_ahead(other) and read_binary_stl_file(other) is None  # not a binary STL: None
    assert stl_records.read_ahead(tmp_path / "missing.stl") is False


def test_a_repair_refused_on_its_options_keeps_no_read_ahead(tmp_path, monkeypatch):
    """The CLI starts the read before parsing the repair's options; options it refuses (exit 2) read nothing, and
    the read started ahead is dropped, not left for the next repair in the process to find."""
    from worker.cli import main
    from worker.repair import background
    from worker.repair.io import stl_records

    monkeypatch.setattr(background, "THREADS", True)
    path = tmp_path / "cube.stl"
    path.write_bytes(binary_stl(cube_soup()))
    args = ["repair", str(path), "-o", str(tmp_path / "out.stl"), "-q", "--thickness", "1.0"]  # no --solidify
    assert main(args) == 2
    assert not stl_records._ahead
