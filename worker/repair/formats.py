"""Read any supported mesh file as a raw triangle soup; write results in every output format.

The format is sniffed from the content (a filename only breaks ties): binary STL by
its size equation, 3MF by its zip signature, PLY/OFF by their magic words, ASCII STL
by ``solid`` + text, OBJ by its ``v``/``f`` lines. STL and 3MF are read here; OBJ,
PLY and OFF through trimesh with processing off (``process=False``,
``maintain_order=True``): nothing is merged or fixed on load. Their loaders
triangulate polygons (fans / quad splits), which the input report notes.
Every reader returns the soup (three vertices per triangle) so that welding is one
recorded stage for every format.

3MF is read and written with the standard library (trimesh needs lxml for it,
which the project does not depend on). The 3MF writer and the OBJ writer print
the shortest repr of each float64, so reading a written file back gives the same
coordinates bit for bit (trimesh's OBJ export rounds to 8 decimals).
"""

from __future__ import annotations

import io
import logging
import os
import re
import zipfile
from typing import Literal

import numpy as np

from worker.repair.errors import EmptyMeshError, InvalidMeshError, UnsupportedFormatError
from worker.repair.stl import HEADER_BYTES, RECORD_BYTES, ReadResult, read_stl, soup_result, write_stl

log = logging.getLogger(__name__)

MeshFormat = Literal["stl", "3mf", "obj", "ply"]

# Output format -> (media type, file extension); PLY has no registered model/ type.
FORMAT_CONTENT_TYPES: dict[str, tuple[str, str]] = {
    "stl": ("model/stl", ".stl"),
    "3mf": ("model/3mf", ".3mf"),
    "obj": ("model/obj", ".obj"),
    "ply": ("model/ply", ".ply"),
}

_EXTENSIONS = {".stl": "stl", ".3mf": "3mf", ".obj": "obj", ".ply": "ply", ".off": "off"}
_OFF_MAGIC = re.compile(rb"\A\s*(?:#[^\n]*\n\s*)*(?:ST)?C?N?4?OFF\b")
_OBJ_VERTEX = re.compile(rb"(?m)^[ \t]*v[ \t]+\S+[ \t]+\S+[ \t]+\S+")
_OBJ_FACE = re.compile(rb"(?m)^[ \t]*f[ \t]")
_CONTROL = re.compile(rb"[\x00-\x08\x0e-\x1f]")
_PLY_FACES = re.compile(rb"element\s+face\s+(\d+)")

_3MF_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
_3MF_MODEL_TYPE = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"


def read_mesh(path_or_bytes: str | os.PathLike[str] | bytes, *, filename_hint: str | None = None) -> ReadResult:
    """Read STL (binary/ASCII), OBJ, PLY, OFF or 3MF into a triangle soup.

    returns : ReadResult, vertices (3m, 3) float64 unwelded (float32 from binary STL), faces arange(3m).reshape(m, 3).
    Raises the InvalidMeshError family with a one-line message on unusable input.
    """
    if isinstance(path_or_bytes, bytes | bytearray | memoryview):
        data = bytes(path_or_bytes)
    else:
        with open(path_or_bytes, "rb") as fh:
            data = fh.read()
        filename_hint = filename_hint or os.fspath(path_or_bytes)
    fmt = _sniff(data, filename_hint)
    if fmt == "stl":
        return read_stl(data)
    if fmt == "3mf":
        vertices, faces = _read_3mf(data)
        return _indexed_result(vertices, faces, "3mf", len(data), None)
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
        _write_3mf(path, vertices, faces)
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
        raise ValueError(f"unknown output format {fmt!r}; expected one of {sorted(FORMAT_CONTENT_TYPES)}")


def format_from_extension(path: str | os.PathLike[str]) -> MeshFormat:
    """Output format named by a path's extension: 'out/part.3MF' -> '3mf'.

    Raises UnsupportedFormatError unless it is one that ``write_mesh`` writes.
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    for fmt, (_, extension) in FORMAT_CONTENT_TYPES.items():
        if ext == extension:
            return fmt  # type: ignore[return-value]
    raise UnsupportedFormatError(
        f"cannot write {ext or 'a file without extension'!r}; output formats: "
        + ", ".join(e for _, e in FORMAT_CONTENT_TYPES.values())
    )


def _sniff(data: bytes, filename_hint: str | None) -> str:
    """Format from the content; the filename extension only when the content is mute."""
    size = len(data)
    if size == 0:
        raise EmptyMeshError("empty file: 0 bytes")
    if data[:4] == b"PK\x03\x04":
        return "3mf"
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
    except Exception as err:  # any loader failure means the file is unusable
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise InvalidMeshError(f"{fmt}: could not be read: {message}") from None
    return vertices, faces


def _declared_polygons(data: bytes, fmt: str) -> int | None:
    """Face records in the file (before triangulation), when cheaply known."""
    if fmt == "obj":
        return len(_OBJ_FACE.findall(data))
    if fmt == "ply":
        found = _PLY_FACES.search(data[:65536])
        return int(found.group(1)) if found else None
    if fmt == "off":
        body = re.sub(rb"#[^\n]*", b"", data[:65536])
        counts = re.search(rb"OFF\s+(\d+)\s+(\d+)", body)
        return int(counts.group(2)) if counts else None
    return None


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


# -- 3MF ---------------------------------------------------------------------------------

_TAG = r"<(?:[\w.-]+:)?{name}\b([^>]*?)(/?)>"
_ATTR = re.compile(r'([\w:.-]+)\s*=\s*"([^"]*)"')
_OBJECT = re.compile(r"<(?:[\w.-]+:)?object\b([^>]*)>(.*?)</(?:[\w.-]+:)?object\s*>", re.S)
_VERTEX_FAST = re.compile(r'<(?:[\w.-]+:)?vertex\s+x="([^"]*)"\s+y="([^"]*)"\s+z="([^"]*)"')
_TRIANGLE_FAST = re.compile(r'<(?:[\w.-]+:)?triangle\s+v1="([^"]*)"\s+v2="([^"]*)"\s+v3="([^"]*)"')


def _read_3mf(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """The build of a 3MF package as one indexed mesh, item and component transforms applied."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        names = {n.lower(): n for n in archive.namelist()}
        model_name = _3mf_model_part(archive, names)
        text = archive.read(model_name).decode("utf-8")
    except (zipfile.BadZipFile, KeyError, UnicodeDecodeError, OSError) as err:
        raise InvalidMeshError(f"3mf: not a readable 3MF package ({err})") from None

    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    components: dict[str, list[tuple[str, np.ndarray]]] = {}
    for attrs, body in _OBJECT.findall(text):
        oid = _attrs(attrs).get("id", "")
        if re.search(r"<(?:[\w.-]+:)?mesh\b", body):
            meshes[oid] = (_3mf_floats(body, "vertex", ("x", "y", "z")), _3mf_ints(body))
        components[oid] = [
            (a.get("objectid", ""), _3mf_transform(a.get("transform")))
            for a in map(_attrs, _tag_attrs(body, "component"))
        ]
    build = text[text.find("<build") :] if "<build" in text else ""
    items = [(a.get("objectid", ""), _3mf_transform(a.get("transform"))) for a in map(_attrs, _tag_attrs(build, "item"))]
    if not items:  # no build section: every mesh object once
        items = [(oid, np.eye(4)) for oid in meshes]

    parts_v: list[np.ndarray] = []
    parts_f: list[np.ndarray] = []
    offset = 0

    def place(oid: str, transform: np.ndarray, depth: int) -> None:
        nonlocal offset
        if depth > 32:
            raise InvalidMeshError("3mf: components nested deeper than 32 levels (a cycle?)")
        if oid in meshes:
            v, f = meshes[oid]
            parts_v.append(v @ transform[:3, :3].T + transform[:3, 3])
            parts_f.append(f + offset)
            offset += len(v)
        for child, child_transform in components.get(oid, []):
            place(child, transform @ child_transform, depth + 1)
        if oid not in meshes and oid not in components:
            raise InvalidMeshError(f"3mf: build references object {oid!r}, which is not defined")

    for oid, transform in items:
        place(oid, transform, 0)
    if not parts_f:
        raise EmptyMeshError("3mf: no mesh objects in the build")
    return np.concatenate(parts_v), np.concatenate(parts_f)


def _3mf_model_part(archive: zipfile.ZipFile, names: dict[str, str]) -> str:
    rels = names.get("_rels/.rels")
    if rels:
        for attrs in _tag_attrs(archive.read(rels).decode("utf-8"), "Relationship"):
            a = _attrs(attrs)
            if a.get("Type") == _3MF_MODEL_TYPE and a.get("Target"):
                target = a["Target"].lstrip("/").lower()
                if target in names:
                    return names[target]
    return names["3d/3dmodel.model"]


def _tag_attrs(text: str, name: str) -> list[str]:
    return [m.group(1) for m in re.finditer(_TAG.format(name=name), text)]


def _attrs(text: str) -> dict[str, str]:
    return {k.split(":")[-1] if k != "xmlns" else k: v for k, v in _ATTR.findall(text)}


def _3mf_floats(body: str, tag: str, keys: tuple[str, str, str]) -> np.ndarray:
    """(n, 3) float64 from ``<vertex x= y= z=>`` elements, fast path for the usual order."""
    n = len(re.findall(rf"<(?:[\w.-]+:)?{tag}\b", body))
    fast = _VERTEX_FAST.findall(body)
    rows = fast if len(fast) == n else [tuple(_attrs(a)[k] for k in keys) for a in _tag_attrs(body, tag)]
    try:
        return np.array(rows, dtype=np.str_).astype(np.float64).reshape(-1, 3)
    except (ValueError, KeyError) as err:
        raise InvalidMeshError(f"3mf: a vertex has no valid x/y/z ({err})") from None


def _3mf_ints(body: str) -> np.ndarray:
    n = len(re.findall(r"<(?:[\w.-]+:)?triangle\b", body))
    fast = _TRIANGLE_FAST.findall(body)
    try:
        rows = (
            fast
            if len(fast) == n
            else [tuple(_attrs(a)[k] for k in ("v1", "v2", "v3")) for a in _tag_attrs(body, "triangle")]
        )
        return np.array(rows, dtype=np.str_).astype(np.int64).reshape(-1, 3)
    except (ValueError, KeyError) as err:
        raise InvalidMeshError(f"3mf: a triangle has no valid v1/v2/v3 ({err})") from None


def _3mf_transform(value: str | None) -> np.ndarray:
    """3MF 'm00 m01 m02 m10 ... m32' (row vectors, p' = p·M) -> 4x4 column-vector matrix."""
    out = np.eye(4)
    if value:
        try:
            m = np.array(value.split(), dtype=np.float64).reshape(4, 3)
        except ValueError:
            raise InvalidMeshError(f"3mf: malformed transform {value!r}") from None
        out[:3, :3] = m[:3].T
        out[:3, 3] = m[3]
    return out


def _write_3mf(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray) -> None:
    content_types = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
        '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
        '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
        "</Types>"
    )
    rels = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
        f'<Relationship Target="/3D/3dmodel.model" Id="rel0" Type="{_3MF_MODEL_TYPE}"/>'
        "</Relationships>"
    )
    vertex_xml = ('<vertex x="{!r}" y="{!r}" z="{!r}"/>' * len(vertices)).format(*vertices.reshape(-1).tolist())
    triangle_xml = ('<triangle v1="{}" v2="{}" v3="{}"/>' * len(faces)).format(*faces.reshape(-1).tolist())
    model = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<model unit="millimeter" xml:lang="en-US" xmlns="{_3MF_NS}">'
        '<resources><object id="1" type="model"><mesh>'
        f"<vertices>{vertex_xml}</vertices><triangles>{triangle_xml}</triangles>"
        '</mesh></object></resources><build><item objectid="1"/></build></model>'
    )
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=5) as archive:
        archive.writestr("[Content_Types].xml", content_types)
        archive.writestr("_rels/.rels", rels)
        archive.writestr("3D/3dmodel.model", model)


def _write_obj(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray) -> None:
    with open(path, "w", encoding="ascii") as fh:
        fh.write("# printprep\n")
        fh.write(("v {!r} {!r} {!r}\n" * len(vertices)).format(*vertices.reshape(-1).tolist()))
        fh.write(("f {} {} {}\n" * len(faces)).format(*(faces.reshape(-1) + 1).tolist()))
