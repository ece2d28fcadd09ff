"""3MF packages, read and written with the standard library (trimesh needs lxml for it, which
the project does not depend on). The writer prints the shortest repr of each float64, so
reading a written file back gives the same coordinates bit for bit.
"""

from __future__ import annotations

import io
import os
import re
import zipfile

import numpy as np

from worker.repair.errors import EmptyMeshError, InvalidMeshError

_3MF_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
_3MF_MODEL_TYPE = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"
_TAG = r"<(?:[\w.-]+:)?{name}\b([^>]*?)(/?)>"
_ATTR = re.compile(r'([\w:.-]+)\s*=\s*"([^"]*)"')
_OBJECT = re.compile(r"<(?:[\w.-]+:)?object\b([^>]*)>(.*?)</(?:[\w.-]+:)?object\s*>", re.S)
_VERTEX_FAST = re.compile(r'<(?:[\w.-]+:)?vertex\s+x="([^"]*)"\s+y="([^"]*)"\s+z="([^"]*)"')
_TRIANGLE_FAST = re.compile(r'<(?:[\w.-]+:)?triangle\s+v1="([^"]*)"\s+v2="([^"]*)"\s+v3="([^"]*)"')


def read_3mf(data: bytes) -> tuple[np.ndarray, np.ndarray]:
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

    def place(oid: str, transform: np.ndarray, depth: int) -> None:
        if depth > 32:
            raise InvalidMeshError("3mf: components nested deeper than 32 levels (a cycle?)")
        if oid in meshes:
            v, f = meshes[oid]
            parts_f.append(f + sum(len(p) for p in parts_v))
            parts_v.append(v @ transform[:3, :3].T + transform[:3, 3])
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


def write_3mf(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray) -> None:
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
