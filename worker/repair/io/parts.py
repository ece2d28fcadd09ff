"""A file as the objects it holds: 3MF build items (``threemf.py``), OBJ ``o``/``g`` groups, or
the one mesh of any other file. Each part is a soup (``ReadResult``) in its own frame, with the
transform that places it; ``read_mesh_parts`` also returns the whole file placed as one soup.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np

from worker.repair.errors import InvalidMeshError
from worker.repair.io.formats import _indexed_result, _sniff, read_mesh, threemf_result
from worker.repair.io.stl import ReadResult
from worker.repair.io.threemf import ThreeMFModel, read_3mf_model

_OBJ_GROUP = re.compile(rb"(?m)^[ \t]*[og][ \t]")


@dataclass(frozen=True)
class MeshPart:
    """One object: its name, the soup in its own frame (mm) and the (4, 4) transform placing it."""

    name: str
    read: ReadResult
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass(frozen=True)
class FileParts:
    whole: ReadResult  # every part placed, one soup
    parts: tuple[MeshPart, ...]
    model: ThreeMFModel | None = None  # a 3MF's unit and metadata
    name: str = "mesh"  # the file's name without its extension


def read_mesh_parts(path: str | os.PathLike[str]) -> FileParts:
    """Read a mesh file as its objects (see module doc). Raises the InvalidMeshError family."""
    with open(path, "rb") as fh:
        data = fh.read()
    fmt = _sniff(data, os.fspath(path))
    if fmt == "3mf":
        model = read_3mf_model(data)
        whole = threemf_result(model, len(data))
        parts = tuple(MeshPart(p.name, _indexed_result(p.vertices, p.faces, "3mf", len(data), None), p.transform)
                      for p in model.parts)
        return FileParts(whole, parts, model, _stem(path))
    whole = read_mesh(data, filename_hint=os.fspath(path))
    if fmt == "obj" and len(_OBJ_GROUP.findall(data)) >= 2:
        groups = obj_groups(data)
        if len(groups) >= 2:
            whole.report.objects = len(groups)
            return FileParts(whole, groups, None, _stem(path))
    return FileParts(whole, (MeshPart(_stem(path), whole),), None, _stem(path))


def _stem(path: str | os.PathLike[str]) -> str:
    return os.path.splitext(os.path.basename(os.fspath(path)))[0] or "mesh"


def obj_groups(data: bytes) -> tuple[MeshPart, ...]:
    """The faces of an OBJ split by its ``o`` / ``g`` lines (groups without faces dropped);
    polygons fanned into triangles, indices 1-based or negative (relative), ``v/vt/vn`` forms."""
    try:
        return _obj_groups(data)
    except (ValueError, IndexError) as err:
        raise InvalidMeshError(f"obj: a v or f line cannot be read ({err})") from None


def _obj_groups(data: bytes) -> tuple[MeshPart, ...]:
    vertices: list[tuple[float, float, float]] = []
    groups: dict[str, list[tuple[int, int, int]]] = {}
    current = "default"
    for raw in data.splitlines():
        line = raw.strip()
        if line[:2] == b"v " or line[:2] == b"v\t":
            xyz = line.split()[1:4]
            vertices.append((float(xyz[0]), float(xyz[1]), float(xyz[2])))
        elif line[:2] in (b"o ", b"g ", b"o\t", b"g\t"):
            current = line[2:].strip().decode("utf-8", "replace") or current
        elif line[:2] in (b"f ", b"f\t"):
            idx = []
            for token in line.split()[1:]:
                i = int(token.split(b"/")[0])
                idx.append(i - 1 if i > 0 else len(vertices) + i)
            tris = groups.setdefault(current, [])
            tris.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    parts = []
    for name, tris in groups.items():
        if not tris:
            continue
        f = np.asarray(tris, dtype=np.int64)
        if f.min() < 0 or f.max() >= len(v):
            raise InvalidMeshError(f"obj: group {name!r} references vertex {int(f.max()) + 1} of {len(v)}")
        used, local = np.unique(f, return_inverse=True)
        parts.append(MeshPart(name, _indexed_result(v[used], local.reshape(-1, 3), "obj", len(data), None)))
    return tuple(parts)
