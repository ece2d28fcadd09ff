"""OBJ text, read by us: ``v`` lines and ``f`` lines (polygons fanned into triangles, indices 1-based
or negative, the ``v/vt/vn`` forms), grouped by their ``o`` / ``g`` lines; a line ending in a
backslash continues on the next. Materials, texture coordinates and normals describe no geometry
and are skipped, so a file's ``mtllib`` and its images are never needed (a textured OBJ read
through trimesh needs Pillow for them, which is not ours to require). The vertex and face values
are parsed in one numpy call each.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from worker.repair.errors import InvalidMeshError

_INDEX_TAIL = re.compile(rb"/\S*")  # "/vt/vn" after a vertex index
_CONTINUATION = re.compile(rb"\\[ \t]*\r?\n")  # a line ending in a backslash goes on on the next


@dataclass(frozen=True)
class ObjMesh:
    """vertices (n, 3) float64; faces (m, 3) int64 in file order; face_group (m,) int64 into names;
    polygons: the f lines (before fanning)."""

    vertices: np.ndarray
    faces: np.ndarray
    face_group: np.ndarray
    names: tuple[str, ...]
    polygons: int


def read_obj(data: bytes) -> ObjMesh:
    """Parse an OBJ file's geometry; InvalidMeshError on a line that cannot be read."""
    try:
        return _read(data)
    except (ValueError, IndexError) as err:
        raise InvalidMeshError(f"obj: a v or f line cannot be read ({err})") from None


def _read(data: bytes) -> ObjMesh:
    vertex_lines: list[bytes] = []
    face_lines: list[bytes] = []
    face_line_group: list[int] = []
    face_line_vertices: list[int] = []  # vertices read before each f line (for negative indices)
    group_of: dict[str, int] = {"default": 0}  # a name seen again continues its group
    current = 0
    if b"\\" in data:
        data = _CONTINUATION.sub(b" ", data)
    for raw in data.splitlines():
        line = raw.strip()
        key = line[:2]
        if key in (b"v ", b"v\t"):
            vertex_lines.append(line[2:])
        elif key in (b"f ", b"f\t"):
            face_lines.append(line[2:])
            face_line_group.append(current)
            face_line_vertices.append(len(vertex_lines))
        elif key in (b"o ", b"g ", b"o\t", b"g\t"):
            name = line[2:].strip().decode("utf-8", "replace")
            if name:
                current = group_of.setdefault(name, len(group_of))
    vertices = _vertices(vertex_lines)
    faces, rows = _faces(face_lines, np.asarray(face_line_vertices, np.int64))
    group = np.asarray(face_line_group, np.int64)[rows] if len(rows) else np.zeros(0, np.int64)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        bad = int(faces.max() + 1 if faces.max() >= len(vertices) else faces.min() + 1)
        raise InvalidMeshError(f"obj: a face references vertex {bad} of {len(vertices)}")
    return ObjMesh(vertices, faces, group, tuple(group_of), len(face_lines))


def _vertices(lines: list[bytes]) -> np.ndarray:
    """(n, 3) float64 from the text after each ``v`` (x y z, then optional w or colour values)."""
    if not lines:
        return np.zeros((0, 3))
    width = len(lines[0].split())
    values = np.array(b" ".join(lines).split(), dtype=np.float64)
    if len(values) == width * len(lines) and width >= 3:
        return values.reshape(-1, width)[:, :3].copy()
    return np.array([[float(x) for x in line.split()[:3]] for line in lines], dtype=np.float64).reshape(-1, 3)


def _faces(lines: list[bytes], vertices_before: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) 0-based triangles and the f line of each (polygons fanned from their first corner)."""
    if not lines:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    text = b"\n".join(lines)
    if b"/" in text:
        text = _INDEX_TAIL.sub(b"", text)
    per_line = text.split(b"\n")
    counts = np.fromiter((len(line.split()) for line in per_line), np.int64, len(per_line))
    index = np.array(text.split(), dtype=np.int64)
    if (index == 0).any():
        raise InvalidMeshError("obj: a face references vertex 0 (OBJ counts vertices from 1)")
    line_of = np.repeat(np.arange(len(lines)), counts)
    index = np.where(index > 0, index - 1, vertices_before[line_of] + index)  # negative: relative
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    fans = np.maximum(counts - 2, 0)
    rows = np.repeat(np.arange(len(lines)), fans)
    k = np.arange(int(fans.sum())) - np.repeat(np.cumsum(fans) - fans, fans) + 1  # 1 .. count-2 per line
    first = start[rows]
    faces = np.column_stack([index[first], index[first + k], index[first + k + 1]])
    return faces, rows
