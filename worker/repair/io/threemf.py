"""3MF packages through lib3mf, the 3MF Consortium's reference reader and writer.

Reading covers the core spec and the production extension (meshes in other model parts,
``3D/Objects/*.model``, as Bambu Studio and OrcaSlicer write them): every build item becomes one
:class:`ThreeMFPart`, its components flattened (their transforms applied, at most
``MAX_COMPONENT_DEPTH`` levels) in the object's own frame, the item's transform kept beside it,
and everything scaled from the model's unit to millimetres. Names and metadata are kept.

The package is refused (``Invalid3mfError``) before lib3mf parses it when its model parts are
out of bounds (``MAX_MODEL_BYTES`` uncompressed, ``MAX_ELEMENTS`` start tags, counted with one
``bytes.count`` per part), and when lib3mf refuses it (its message is kept).

Writing is threemf_write.py's.
"""

from __future__ import annotations

import ctypes
import functools
import zipfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from worker.repair.errors import EmptyMeshError, Invalid3mfError

MAX_COMPONENT_DEPTH = 16  # build item -> component -> …: deeper is a malformed (or hostile) file
MAX_MODEL_BYTES = 2 * 1024**3  # uncompressed model XML, all parts together
MAX_ELEMENTS = 200_000_000  # start tags ('<'), all parts together
MAX_INSTANCES = 100_000  # meshes placed by the build, components expanded

# lib3mf's eModelUnit -> (name as the 3MF spec spells it, millimetres per unit)
UNITS: dict[int, tuple[str, float]] = {0: ("micron", 0.001), 1: ("millimeter", 1.0), 2: ("centimeter", 10.0),
                                       3: ("inch", 25.4), 4: ("foot", 304.8), 5: ("meter", 1000.0)}


@dataclass(frozen=True)
class ThreeMFPart:
    """One build item: vertices (n, 3) float64 in mm in the object's frame (components applied),
    faces (m, 3) int64, and transform (4, 4) the item's placement (column vectors, mm)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    transform: np.ndarray
    object_type: str = "model"
    part_number: str = ""

    def placed(self) -> tuple[np.ndarray, np.ndarray]:
        """The part in build coordinates (faces reversed if the transform mirrors)."""
        v = self.vertices @ self.transform[:3, :3].T + self.transform[:3, 3]
        f = self.faces[:, ::-1] if np.linalg.det(self.transform[:3, :3]) < 0 else self.faces
        return v, f


@dataclass(frozen=True)
class ThreeMFModel:
    parts: tuple[ThreeMFPart, ...]
    unit: str  # the file's unit, as the spec spells it
    scale_to_mm: float
    metadata: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def merged(self) -> tuple[np.ndarray, np.ndarray]:
        """Every part placed, as one indexed mesh."""
        vs, fs, offset = [], [], 0
        for part in self.parts:
            v, f = part.placed()
            vs.append(v)
            fs.append(f + offset)
            offset += len(v)
        return np.concatenate(vs), np.concatenate(fs)


@functools.cache
def lib3mf_wrapper() -> Any:
    """lib3mf's wrapper, made once per process (14 ms each)."""
    import lib3mf

    return lib3mf.get_wrapper()


_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>')
_RELS = ('<?xml version="1.0" encoding="UTF-8"?>\n<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/'
         'relationships"><Relationship Target="/{target}" Id="rel0" '
         'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')


def _with_package_parts(data: bytes) -> tuple[bytes, str | None]:
    """A package without its OPC parts ([Content_Types].xml, _rels/.rels) gets standard ones
    naming its model part (lib3mf refuses it otherwise); the warning says so."""
    import io

    archive = zipfile.ZipFile(io.BytesIO(data))
    names = {n.lower(): n for n in archive.namelist()}
    if "_rels/.rels" in names and "[content_types].xml" in names:
        return data, None
    model = names.get("3d/3dmodel.model") or next(n for k, n in names.items() if k.endswith(".model"))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as rebuilt:
        for info in archive.infolist():
            rebuilt.writestr(info, archive.read(info))
        if "[content_types].xml" not in names:
            rebuilt.writestr("[Content_Types].xml", _CONTENT_TYPES)
        if "_rels/.rels" not in names:
            rebuilt.writestr("_rels/.rels", _RELS.format(target=model))
    return out.getvalue(), "3mf: the package lacks its [Content_Types].xml or _rels/.rels; standard ones were assumed"


def check_package_bounds(data: bytes) -> None:
    """Refuse a package whose model parts are too large or hold too many elements, before any XML parse."""
    import io
    import zlib

    # zlib.error: a corrupt deflate stream; NotImplementedError: an unsupported compression method;
    # RuntimeError: an encrypted entry (found by bench/fuzz_readers.py)
    unreadable = (zipfile.BadZipFile, OSError, EOFError, ValueError, zlib.error, NotImplementedError, RuntimeError)

    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        models = [i for i in archive.infolist() if i.filename.lower().endswith(".model")]
    except unreadable as err:
        raise Invalid3mfError(f"3mf: not a readable zip package ({err})") from None
    if not models:
        raise Invalid3mfError("3mf: no 3D model part (3D/3dmodel.model) in the package")
    total = sum(i.file_size for i in models)
    if total > MAX_MODEL_BYTES:
        raise Invalid3mfError(f"3mf: model parts of {total} bytes uncompressed (limit {MAX_MODEL_BYTES})")
    tags = 0
    for info in models:
        try:
            with archive.open(info) as fh:
                while chunk := fh.read(1 << 22):
                    tags += chunk.count(b"<")
        except unreadable as err:
            raise Invalid3mfError(f"3mf: model part {info.filename} cannot be decompressed ({err})") from None
        if tags > MAX_ELEMENTS:
            raise Invalid3mfError(f"3mf: more than {MAX_ELEMENTS} XML elements in the model parts")


def read_3mf_model(data: bytes) -> ThreeMFModel:
    """The build of a 3MF package, one part per build item, in millimetres.

    Raises Invalid3mfError (malformed package, refused by lib3mf, components nested deeper than
    MAX_COMPONENT_DEPTH) or EmptyMeshError (no triangles in the build).
    """
    check_package_bounds(data)
    try:
        data, tolerated = _with_package_parts(data)
    except Exception as err:  # another part (a thumbnail) that does not decompress
        raise Invalid3mfError(f"3mf: not a readable zip package ({type(err).__name__}: {err})") from None
    wrapper = lib3mf_wrapper()
    model = wrapper.CreateModel()
    reader = model.QueryReader("3mf")
    reader.SetStrictModeActive(False)
    try:
        buf = c_bytes(data)
        wrapper.checkError(reader, wrapper.lib.lib3mf_reader_readfrombuffer(reader._handle, ctypes.c_uint64(len(data)), buf))
    except Exception as err:  # lib3mf raises ELib3MFException with its own message
        raise Invalid3mfError(f"3mf: lib3mf refuses the package: {_message(err)}") from None
    warnings = list(dict.fromkeys(f"lib3mf: {reader.GetWarning(i)[1]}" for i in range(min(reader.GetWarningCount(), 50))))
    if tolerated:
        warnings.insert(0, tolerated)
    unit, scale = UNITS.get(int(model.GetUnit()), ("millimeter", 1.0))
    parts: list[ThreeMFPart] = []
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    budget = [MAX_INSTANCES]
    items = model.GetBuildItems()
    while items.MoveNext():
        item = items.GetCurrent()
        obj = item.GetObjectResource()
        transform = _transform(item.GetObjectTransform()) if item.HasObjectTransform() else np.eye(4)
        transform[:3, 3] *= scale
        v, f = _flatten(model, obj, np.eye(4), 0, cache, budget)
        if not len(f):
            continue
        v = v * scale
        if _flattening(transform):  # repaired as placed: the object the build holds is flat, not the one defined
            v, transform = v @ transform[:3, :3].T + transform[:3, 3], np.eye(4)
        parts.append(ThreeMFPart(name=obj.GetName() or f"object {obj.GetResourceID()}", vertices=v,
                                 faces=f, transform=transform, object_type=_object_type(obj),
                                 part_number=item.GetPartNumber() or ""))
    if not parts:
        raise EmptyMeshError("3mf: no triangles in the build")
    return ThreeMFModel(tuple(parts), unit, scale, _metadata(model.GetMetaDataGroup()), tuple(warnings))


def read_3mf(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """The build of a 3MF package as one indexed mesh in millimetres, every transform applied."""
    return read_3mf_model(data).merged()


def _flatten(model: Any, obj: Any, transform: np.ndarray, depth: int, cache: dict[int, tuple[np.ndarray, np.ndarray]],
             budget: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """An object's triangles in the frame ``transform`` maps it to (components expanded)."""
    if depth > MAX_COMPONENT_DEPTH:
        raise Invalid3mfError(f"3mf: components nested deeper than {MAX_COMPONENT_DEPTH} levels")
    budget[0] -= 1
    if budget[0] < 0:
        raise Invalid3mfError(f"3mf: the build places more than {MAX_INSTANCES} meshes")
    if obj.IsMeshObject():
        key = obj.GetUniqueResourceID()
        if key not in cache:
            mesh = model.GetMeshObjectByID(key)
            cache[key] = (_vertices(mesh), _triangles(mesh))
        v, f = cache[key]
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise Invalid3mfError(f"3mf: object {obj.GetResourceID()} has a triangle without its vertices")
        v = v @ transform[:3, :3].T + transform[:3, 3]
        return v, (f[:, ::-1] if np.linalg.det(transform[:3, :3]) < 0 else f)
    if not obj.IsComponentsObject():
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    comps = model.GetComponentsObjectByID(obj.GetUniqueResourceID())
    vs, fs, offset = [], [], 0
    for i in range(comps.GetComponentCount()):
        comp = comps.GetComponent(i)
        child = comp.GetObjectResource()
        local = _transform(comp.GetTransform()) if comp.HasTransform() else np.eye(4)
        v, f = _flatten(model, child, transform @ local, depth + 1, cache, budget)
        vs.append(v)
        fs.append(f + offset)
        offset += len(v)
    if not vs:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return np.concatenate(vs), np.concatenate(fs)


def _vertices(mesh: Any) -> np.ndarray:
    import lib3mf

    return _buffer(mesh, lib3mf.Position, mesh.GetVertexCount(), "lib3mf_meshobject_getvertices",
                   np.float32).astype(np.float64)


def _triangles(mesh: Any) -> np.ndarray:
    import lib3mf

    return _buffer(mesh, lib3mf.Triangle, mesh.GetTriangleCount(), "lib3mf_meshobject_gettriangleindices",
                   np.uint32).astype(np.int64)


def _buffer(mesh: Any, record: Any, n: int, getter: str, dtype: type) -> np.ndarray:
    """(n, 3) of ``dtype``: one bulk copy through lib3mf's C getter instead of n Python calls."""
    buf = (record * n)()
    needed = ctypes.c_uint64(0)
    mesh._wrapper.checkError(mesh, getattr(mesh._wrapper.lib, getter)(mesh._handle, ctypes.c_uint64(n), needed, buf))
    return np.frombuffer(buf, dtype=dtype).reshape(-1, 3)


def _flattening(transform: np.ndarray) -> bool:
    """A placement that collapses its object onto a plane, line or point (a zero scale): its
    determinant is nothing beside its size (a rotation and scaling s has |det| = s³, about a
    fifth of its Frobenius norm cubed). Repairing such an object in its own frame would report
    a solid where the build holds none."""
    m = transform[:3, :3]
    return not np.isfinite(m).all() or abs(float(np.linalg.det(m))) <= 1e-9 * float(np.linalg.norm(m)) ** 3


def _transform(t: Any) -> np.ndarray:
    """lib3mf's 4x3 row-vector transform (p' = p·M) -> 4x4 column-vector matrix."""
    m = np.array([[t.Fields[r][c] for c in range(3)] for r in range(4)], dtype=np.float64)
    out = np.eye(4)
    out[:3, :3] = m[:3].T
    out[:3, 3] = m[3]
    return out


def _object_type(obj: Any) -> str:
    try:
        return str(obj.GetType().name).lower()
    except Exception:  # noqa: BLE001
        return "model"


def _metadata(group: Any) -> dict[str, str]:
    out: dict[str, str] = {}
    for i in range(min(group.GetMetaDataCount(), 256)):
        entry = group.GetMetaData(i)
        name = entry.GetName()
        namespace = entry.GetNameSpace()
        out[f"{{{namespace}}}{name}" if namespace else name] = entry.GetValue()[:4096]  # Clark notation
    return out


def c_bytes(data: bytes) -> Any:
    """The bytes as a ctypes uint8 array, as lib3mf's buffer calls take them."""
    return (ctypes.c_uint8 * len(data)).from_buffer_copy(data)


def _message(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0][:300]
