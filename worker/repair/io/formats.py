"""Read any supported mesh file as a raw triangle soup; write results in every output format.

The format is sniffed from the content (a filename only breaks ties): binary STL by
its size equation, 3MF by its zip signature, PLY/OFF by their magic words, ASCII STL
by ``solid`` + text, OBJ by its ``v``/``f`` lines. STL and OBJ (``obj.py``) are read by us, 3MF
through lib3mf (``threemf.py``), PLY and OFF through trimesh with processing off
(``process=False``, ``maintain_order=True``): nothing is merged or fixed on load. Polygons are
triangulated (fans / quad splits), which the input report notes.
Every reader returns the soup (three vertices per triangle) so that welding is one
recorded stage for every format.

The OBJ writer prints the shortest repr of each float64, so reading a written file back gives the
same coordinates bit for bit (trimesh's OBJ export rounds to 8 decimals).
"""

from __future__ import annotations

import io
import logging
import os
import re

import numpy as np

from worker.repair.errors import EmptyMeshError, InvalidMeshError, UnsupportedFormatError
from worker.repair.io.obj import read_obj
from worker.repair.io.soup import soup_result
from worker.repair.io.stl import ReadResult, read_binary_stl_file, read_stl, write_stl
from worker.repair.io.stl_records import GLB_MAGIC, HEADER_BYTES, RECORD_BYTES, ZIP_MAGIC
from worker.repair.io.threemf import ThreeMFModel, read_3mf_model
from worker.repair.io.threemf_write import write_3mf
from worker.repair.params import MeshFormat

log = logging.getLogger(__name__)

# File extension of each output format (media types are the app's: ``app.core.formats``).
EXTENSIONS: dict[MeshFormat, str] = {"stl": ".stl", "3mf": ".3mf", "obj": ".obj", "ply": ".ply"}

_EXTENSIONS = {".stl": "stl", ".3mf": "3mf", ".obj": "obj", ".ply": "ply", ".off": "off"}
_OFF_MAGIC = re.compile(rb"\A\s*(?:#[^\n]*\n\s*)*(?:ST)?C?N?4?OFF\b")
_OBJ_VERTEX = re.compile(rb"(?m)^[ \t]*v[ \t]+\S+[ \t]+\S+[ \t]+\S+")
_CONTROL = re.compile(rb"[\x00-\x08\x0e-\x1f]")
_PLY_FACES = re.compile(rb"element\s+face\s+(\d+)")



def read_mesh(path_or_bytes: str | os.PathLike[str] | bytes, *, filename_hint: str | None = None) -> ReadResult:
    """Read STL (binary/ASCII), OBJ, PLY, OFF or 3MF into a triangle soup.

    returns : ReadResult, vertices (3m, 3) float64 unwelded (float32 from binary STL), faces arange(3m).reshape(m, 3).
    Raises the InvalidMeshError family with a one-line message on unusable input.
    """
    if isinstance(path_or_bytes, bytes | bytearray | memoryview):
        data = bytes(path_or_bytes)
    else:
        binary_stl = read_binary_stl_file(path_or_bytes)
        if binary_stl is not None:
            return binary_stl
        with open(path_or_bytes, "rb") as fh:
            data = fh.read()
        filename_hint = filename_hint or os.fspath(path_or_bytes)
    fmt = _sniff(data, filename_hint)
    if fmt == "stl":
        return read_stl(data)
    if fmt == "3mf":
        return threemf_result(read_3mf_model(data), len(data))
    if fmt == "obj":
        obj = read_obj(data)
        return _indexed_result(obj.vertices, obj.faces, fmt, len(data), obj.polygons)
    vertices, faces = _read_trimesh(data, fmt)
    return _indexed_result(vertices, faces, fmt, len(data), _declared_polygons(data, fmt))


def write_mesh(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray, fmt: MeshFormat) -> None:
    """Write ``(vertices (n,3) float64, faces (m,3) int64)`` as STL, 3MF, OBJ or PLY.

    STL and PLY are binary float32 (PLY via trimesh, process=False), as verification
    judges the mesh; 3MF and OBJ are text with exact float64 reprs.
    """
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if fmt == "stl":
        write_stl(path, vertices, faces)
    elif fmt == "3mf":
        write_3mf(path, vertices, faces)
    elif fmt == "obj":
        _write_obj(path, vertices, faces)
    elif fmt == "ply":
        import trimesh

        mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
        exported = mesh.export(file_type="ply", encoding="binary")
        assert isinstance(exported, bytes)
        with open(path, "wb") as fh:
            fh.write(exported)
    else:
        raise ValueError(f"unknown output format {fmt!r}; expected one of {sorted(EXTENSIONS)}")


def format_from_extension(path: str | os.PathLike[str]) -> MeshFormat:
    """Output format named by a path's extension: 'out/part.3MF' -> '3mf'.

    Raises UnsupportedFormatError unless it is one that ``write_mesh`` writes.
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    for fmt, extension in EXTENSIONS.items():
        if ext == extension:
            return fmt
    raise UnsupportedFormatError(
        f"cannot write {ext or 'a file without extension'!r}; output formats: "
        + ", ".join(EXTENSIONS.values())
    )


def _sniff(data: bytes, filename_hint: str | None) -> str:
    """Format from the content; the filename extension only when the content is mute."""
    size = len(data)
    if size == 0:
        raise EmptyMeshError("empty file: 0 bytes")
    if data[:4] == ZIP_MAGIC:
        return "3mf"
    if data[:4] == GLB_MAGIC:
        raise UnsupportedFormatError("glTF binary (GLB) is a scene format, not one printprep reads: "
                                     "export the model as STL, 3MF, OBJ, PLY or OFF")
    if size >= HEADER_BYTES + 4:
        count = int.from_bytes(data[HEADER_BYTES : HEADER_BYTES + 4], "little")
        if HEADER_BYTES + 4 + RECORD_BYTES * count == size:
            return "stl"
    head = data[:4096]
    text = not _CONTROL.search(head)
    stripped = head.lstrip()
    if stripped[:3] == b"ply" and stripped[3:4] in (b"\n", b"\r"):
        return "ply"
    if text and _OFF_MAGIC.match(head):
        return "off"
    if stripped[:5].lower() == b"solid":
        return "stl"
    if text and _OBJ_VERTEX.search(head):
        return "obj"
    if filename_hint:
        ext = os.path.splitext(filename_hint)[1].lower()
        if ext in _EXTENSIONS:
            return _EXTENSIONS[ext]
    if size >= HEADER_BYTES + 4 and not text:
        return "stl"  # a binary STL whose count disagrees: read_stl says truncated or not a mesh
    raise UnsupportedFormatError(
        "unrecognised file: not STL, OBJ, PLY, OFF or 3MF" + (" (looks like text)" if text else "")
    )


def _read_trimesh(data: bytes, fmt: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    try:
        mesh = trimesh.load_mesh(io.BytesIO(data), file_type=fmt, process=False, maintain_order=True)
        vertices = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    except ImportError:  # a module the loader needs is missing here: our failure, not the file's
        raise
    except Exception as err:  # any other loader failure means the file is unusable
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise InvalidMeshError(f"{fmt}: could not be read: {message}") from None
    return vertices, faces


def _declared_polygons(data: bytes, fmt: str) -> int | None:
    """Face records in the file (before triangulation), when cheaply known."""
    if fmt == "ply":
        found = _PLY_FACES.search(data[:65536])
        return int(found.group(1)) if found else None
    if fmt == "off":
        body = re.sub(rb"#[^\n]*", b"", data[:65536])
        counts = re.search(rb"OFF\s+(\d+)\s+(\d+)", body)
        return int(counts.group(2)) if counts else None
    return None


def threemf_result(model: ThreeMFModel, size: int) -> ReadResult:
    """A 3MF build, every part placed, as one soup; the report says the unit it came in."""
    vertices, faces = model.merged()
    read = _indexed_result(vertices, faces, "3mf", size, None)
    report = read.report
    report.unit, report.scale_to_mm, report.objects = model.unit, model.scale_to_mm, len(model.parts)
    report.metadata = dict(model.metadata)
    report.warnings.extend(model.warnings)
    if model.unit != "millimeter":
        report.warnings.append(f"3mf: the file is in {model.unit}; converted to mm (x {model.scale_to_mm:g})")
    return read


def _indexed_result(
    vertices: np.ndarray, faces: np.ndarray, fmt: str, size: int, polygons: int | None
) -> ReadResult:
    """Indexed mesh -> soup result, noting triangulation and unreferenced vertices."""
    if len(faces) == 0:
        raise EmptyMeshError(f"{fmt}: no faces")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InvalidMeshError(f"{fmt}: a face references vertex {faces.max()} of {len(vertices)}")
    warnings = []
    if polygons is not None and polygons != len(faces):
        warnings.append(
            f"{polygons} faces in the file were triangulated by the loader into {len(faces)} triangles"
        )
    used = np.zeros(len(vertices), bool)
    used[faces.reshape(-1)] = True
    if not used.all():
        warnings.append(f"{int((~used).sum())} of {len(vertices)} vertices are used by no face and were ignored")
    return soup_result(vertices[faces].reshape(-1, 3), fmt, size, None, warnings, vertices_read=len(vertices))


def _write_obj(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray) -> None:
    with open(path, "w", encoding="ascii") as fh:
        fh.write("# printprep\n")
        fh.write(("v {!r} {!r} {!r}\n" * len(vertices)).format(*vertices.reshape(-1).tolist()))
        fh.write(("f {} {} {}\n" * len(faces)).format(*(faces.reshape(-1) + 1).tolist()))
