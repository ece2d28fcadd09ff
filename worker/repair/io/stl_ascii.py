"""Read ASCII STL: ``solid``, facets of ``outer loop`` / ``vertex x y z`` / ``endloop``.

The fast path matches whole triangles with one regex; a file with loops of other than three
vertices, or a malformed one, takes the careful path that counts the keywords.
"""

from __future__ import annotations

import itertools
import re

import numpy as np

from worker.repair.errors import EmptyMeshError, InvalidMeshError, TruncatedMeshError
from worker.repair.io.soup import ReadResult, soup_result

_NUM = rb"\s+(\S+)\s+(\S+)\s+(\S+)"
# Matched against the lower-cased text (keywords are case-insensitive in practice).
_ASCII_VERTEX = re.compile(rb"\bvertex" + _NUM)
_ASCII_TRIANGLE = re.compile(
    rb"outer\s+loop\s+vertex" + _NUM + rb"\s+vertex" + _NUM + rb"\s+vertex" + _NUM + rb"\s+endloop"
)
_ASCII_KEYWORD = re.compile(rb"\b(vertex|endloop)\b")


def looks_ascii(data: bytes) -> bool:
    """Whether ``data`` starts as an ASCII STL (``solid``, no control bytes in its first 4 KiB)."""
    head = data[:1024].lstrip()
    if not head[:5].lower() == b"solid":
        return False
    # Binary files with a "solid" header have control bytes soon after it.
    return not re.search(rb"[\x00-\x08\x0e-\x1f]", data[:4096])


def read_ascii_stl(data: bytes) -> ReadResult:
    """The triangle soup of an ASCII STL's bytes; facets of more than three vertices become fans."""
    text = data.lower()
    n_loops = text.count(b"endloop")
    warnings: list[str] = []
    triangles = _ASCII_TRIANGLE.findall(text) if n_loops and text.count(b"vertex") == 3 * n_loops else []
    if triangles and len(triangles) == n_loops:
        vertices = _parse_floats(triangles).reshape(-1, 3)
    else:
        vertices, warnings = _read_ascii_polygons(text)
    return soup_result(vertices, "stl-ascii", len(data), None, warnings)


def _read_ascii_polygons(data: bytes) -> tuple[np.ndarray, list[str]]:
    """The careful path, on lower-cased text: loops of other than 3 vertices, or a malformed file."""
    coords = _parse_floats(_ASCII_VERTEX.findall(data))
    if len(coords) == 0:
        raise EmptyMeshError("ASCII STL with no vertices")
    keywords = np.array(_ASCII_KEYWORD.findall(data), dtype=np.bytes_)
    is_vertex = keywords == b"vertex"
    if int(is_vertex.sum()) != len(coords):
        raise InvalidMeshError("ASCII STL: a 'vertex' keyword is not followed by three numbers")
    ends = np.flatnonzero(~is_vertex)
    if len(ends) == 0:
        raise TruncatedMeshError("ASCII STL ends before its first 'endloop'")
    cum = np.cumsum(is_vertex)
    per_facet = np.diff(np.concatenate([[0], cum[ends]]))
    trailing = len(coords) - int(cum[ends[-1]])
    if trailing:
        raise TruncatedMeshError(f"ASCII STL ends inside a facet ({trailing} vertices after the last 'endloop')")
    if (per_facet < 3).any():
        raise InvalidMeshError(f"ASCII STL: {int((per_facet < 3).sum())} facets have fewer than 3 vertices")
    warnings = []
    if (per_facet > 3).any():
        warnings.append(
            f"{int((per_facet > 3).sum())} facets with more than 3 vertices were triangulated as fans "
            f"({int((per_facet - 2).sum())} triangles from {len(per_facet)} facets)"
        )
    return _fan_polygons(coords, per_facet), warnings


def _parse_floats(groups: list[tuple[bytes, ...]]) -> np.ndarray:
    """Regex groups of number tokens -> (len, k) float64 (Python's float parser is the
    fastest one numpy can reach here)."""
    width = len(groups[0]) if groups else 3
    try:
        flat = np.fromiter(map(float, itertools.chain.from_iterable(groups)), np.float64, len(groups) * width)
        return flat.reshape(-1, width)
    except ValueError as err:
        raise InvalidMeshError(f"ASCII STL: a vertex coordinate is not a number ({err})") from None


def _fan_polygons(coords: np.ndarray, per_facet: np.ndarray) -> np.ndarray:
    """Fan-triangulate facets of k >= 3 vertices: (sum k, 3) -> (3 * sum(k - 2), 3)."""
    start = np.concatenate([[0], np.cumsum(per_facet)[:-1]])
    n_tri = per_facet - 2
    facet = np.repeat(np.arange(len(per_facet)), n_tri)
    j = np.arange(len(facet)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    s = start[facet]
    corners = np.stack([s, s + j + 1, s + j + 2], axis=1)
    return coords[corners.reshape(-1)]
