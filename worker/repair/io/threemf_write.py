"""3MF writing through lib3mf: one object per part with its name and build transform, in millimetres,
with the model metadata given (Application, Title, …) and an optional ``Metadata/thumbnail.png``.
lib3mf stores coordinates as float32, the precision verification judged the result in.
"""

from __future__ import annotations

import ctypes
import locale
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from worker.repair.io.threemf import c_bytes, lib3mf_wrapper


@dataclass(frozen=True)
class OutputPart:
    """What the writer makes one object of: a name, vertices (n, 3) mm in the object's frame,
    faces (m, 3) int64, its build transform (4, 4)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))


def write_3mf(path: str | os.PathLike[str], vertices: np.ndarray, faces: np.ndarray) -> None:
    """One unnamed object in millimetres."""
    write_3mf_parts(path, [OutputPart("mesh", vertices, faces)])


def write_3mf_parts(path: str | os.PathLike[str], parts: Sequence[OutputPart], *,
                    metadata: Mapping[str, str] | None = None, thumbnail_png: bytes | None = None) -> None:
    """One object per part (name, build transform), unit millimeter, model metadata (keys "Title" or
    "{namespace}name"), a package thumbnail (Metadata/thumbnail.png)."""
    import lib3mf

    wrapper = lib3mf_wrapper()
    model = wrapper.CreateModel()
    model.SetUnit(lib3mf.ModelUnit.MilliMeter)
    for part in parts:
        mesh = model.AddMeshObject()
        mesh.SetName(part.name)
        v = np.ascontiguousarray(part.vertices, dtype=np.float32).reshape(-1, 3)
        f = np.ascontiguousarray(part.faces, dtype=np.uint32).reshape(-1, 3)
        vbuf = (lib3mf.Position * len(v)).from_buffer_copy(v.tobytes())
        fbuf = (lib3mf.Triangle * len(f)).from_buffer_copy(f.tobytes())
        wrapper.checkError(mesh, wrapper.lib.lib3mf_meshobject_setgeometry(
            mesh._handle, ctypes.c_uint64(len(v)), vbuf, ctypes.c_uint64(len(f)), fbuf))
        model.AddBuildItem(mesh, _lib3mf_transform(np.asarray(part.transform, dtype=np.float64)))
    group = model.GetMetaDataGroup()
    for key, value in (metadata or {}).items():  # "Title", or "{namespace}name" (Clark notation)
        namespace, _, name = key[1:].partition("}") if key.startswith("{") else ("", "", key)
        group.AddMetaData(namespace, name, str(value), "xs:string", True)
    if thumbnail_png:
        thumb = model.CreatePackageThumbnailAttachment()
        wrapper.checkError(thumb, wrapper.lib.lib3mf_attachment_readfrombuffer(
            thumb._handle, ctypes.c_uint64(len(thumbnail_png)), c_bytes(thumbnail_png)))
    writer = model.QueryWriter("3mf")
    writer.SetDecimalPrecision(9)  # nine digits: float32 reads back within an ulp
    with _locale_kept():
        writer.WriteToFile(os.fspath(path))


@contextmanager
def _locale_kept() -> Iterator[None]:
    """lib3mf's writer switches the process to the C locale and leaves it there (Python's
    open() would then default to ASCII): put back what was set."""
    saved = locale.setlocale(locale.LC_ALL)
    try:
        yield
    finally:
        locale.setlocale(locale.LC_ALL, saved)


def _lib3mf_transform(matrix: np.ndarray) -> Any:
    import lib3mf

    t = lib3mf.Transform()
    for r in range(3):
        for c in range(3):
            t.Fields[r][c] = float(matrix[c, r])
    for c in range(3):
        t.Fields[3][c] = float(matrix[c, 3])
    return t
