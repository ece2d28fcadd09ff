"""A file as the objects it holds: 3MF build items (``threemf.py``), OBJ ``o``/``g`` groups, or
the one mesh of any other file. Each part is a soup (``ReadResult``) in its own frame, with the
transform that places it; ``read_mesh_parts`` also returns the whole file placed as one soup.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np

from worker.repair.io.formats import _indexed_result, _sniff, read_mesh, threemf_result
from worker.repair.io.obj import read_obj
from worker.repair.io.stl import ReadResult, read_binary_stl_file
from worker.repair.io.threemf import ThreeMFModel, read_3mf_model
from worker.repair.topology.components import connected_labels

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
    binary_stl = read_binary_stl_file(path)
    if binary_stl is not None:
        return FileParts(binary_stl, (MeshPart(_stem(path), binary_stl),), None, _stem(path))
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
    """The faces of an OBJ split by its ``o`` / ``g`` lines (groups without faces dropped), each
    on the vertices it uses (``obj.read_obj``). Groups whose faces use one vertex (index) are one
    surface cut into groups, one per material or per CAD face, not separate objects: they stay one
    part, named by its first group. Groups that only meet at equal coordinates written twice stay
    apart (separately written objects that touch, as Blender writes them)."""
    obj = read_obj(data)
    body = _touching_groups(obj.faces, obj.face_group, len(obj.names))
    parts = []
    for k in np.unique(body[obj.face_group]).tolist():
        members = np.flatnonzero(body == k)
        f = obj.faces[np.isin(obj.face_group, members)]
        used, local = np.unique(f, return_inverse=True)
        parts.append(MeshPart(obj.names[int(members[0])],
                              _indexed_result(obj.vertices[used], local.reshape(-1, 3), "obj", len(data), None)))
    return tuple(parts)


def _touching_groups(faces: np.ndarray, face_group: np.ndarray, n_groups: int) -> np.ndarray:
    """(n_groups,) label of each group's body: groups joined when their faces use one vertex,
    directly or through other groups. Bodies are numbered in the order of their first group."""
    # groups are nodes 0 .. n_groups - 1 and vertices the nodes after them, so numbering the components
    # by their smallest node numbers the bodies by their first group
    corner_group = np.repeat(face_group, 3)
    n_nodes = n_groups + (int(faces.max()) + 1 if faces.size else 0)
    return connected_labels(corner_group, n_groups + faces.reshape(-1), n_nodes)[1][:n_groups]
