"""Upload framing checks: is this plausibly a mesh file of a format we read?

The API checks framing only — never geometry (that is the worker's, which fails the job
with ``invalid_mesh`` when a well-framed file holds no usable mesh):

- binary STL: 80-byte header, uint32 triangle count n, size == 84 + 50·n, n > 0;
- ASCII STL: starts with ``solid`` and has a ``facet``;
- 3MF: a zip archive with a ``.model`` part (normally ``3D/3dmodel.model``);
- OBJ: text with at least one ``v`` and one ``f`` line;
- PLY: ``ply`` magic, a header with ``element face N`` (N > 0) and ``end_header`` in its first 64 KiB;
- OFF: ``OFF`` magic (comments allowed before it), then vertex and face counts with faces > 0.
"""

from __future__ import annotations

import re
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path

from worker.repair.params import InputFormat

from .errors import EmptyUpload, NotAMesh

_OBJ_SCAN_BYTES = 64 * 1024 * 1024
_ASCII_STL_SCAN_BYTES = 1024 * 1024
_OBJ_LINE = re.compile(rb"^[ \t]*(v|f)[ \t]", re.MULTILINE)
_HEADER_SCAN_BYTES = 64 * 1024
_PLY_MAGIC = re.compile(rb"\Aply\r?\n")
_PLY_FACES = re.compile(rb"^element[ \t]+face[ \t]+(\d+)", re.MULTILINE)
_OFF_MAGIC = re.compile(rb"\A\s*(?:#[^\n]*\n\s*)*(?:ST)?C?N?4?OFF\b")
_OFF_COUNTS = re.compile(rb"\A\s*(?:#[^\n]*\n\s*)*(?:ST)?C?N?4?OFF[ \t]*(?:#[^\n]*)?\s*(?:#[^\n]*\n\s*)*"
                         rb"(\d+)\s+(\d+)")


def _read_head(path: Path, head: bytes) -> bytes:
    if len(head) >= _HEADER_SCAN_BYTES:
        return head[:_HEADER_SCAN_BYTES]
    with open(path, "rb") as fh:
        return fh.read(_HEADER_SCAN_BYTES)


def _binary_stl_count(head: bytes) -> int | None:
    return struct.unpack_from("<I", head, 80)[0] if len(head) >= 84 else None


def is_framed_binary_stl(size: int, head: bytes) -> bool:
    """The size equation holds with n > 0: a binary STL, known without reading the file."""
    count = _binary_stl_count(head)
    return count is not None and count > 0 and size == 84 + 50 * count


def _looks_ascii_stl(path: Path, head: bytes) -> bool:
    if not head.lstrip()[:5].lower() == b"solid":
        return False
    with open(path, "rb") as fh:
        return b"facet" in fh.read(_ASCII_STL_SCAN_BYTES)


@dataclass(frozen=True)
class ZipLimits:
    """Bounds on a 3MF upload's zip framing, checked from its end-of-central-directory record
    before the directory is parsed (a million empty entries would cost the API ~500 MiB)."""

    max_entries: int = 10_000
    max_directory_bytes: int = 4 * 1024 * 1024


_EOCD = struct.Struct("<4sHHHHIIH")  # signature, disk, cd disk, entries here, entries, cd size, cd offset, comment


def _zip_directory_over(path: Path, limits: ZipLimits) -> str | None:
    """Why the zip's central directory is over ``limits`` (None: within them, or no EOCD to judge)."""
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - (_EOCD.size + 65535)))
        tail = fh.read()
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or len(tail) - at < _EOCD.size:
        return None  # zipfile says what is broken
    _, _, _, here, entries, cd_size, _, _ = _EOCD.unpack_from(tail, at)
    if max(here, entries) > limits.max_entries or (0xFFFF in (here, entries) and limits.max_entries < 0xFFFF):
        return f"a zip archive of more than {limits.max_entries} entries"
    if cd_size > limits.max_directory_bytes:
        return f"a zip archive whose central directory is over {limits.max_directory_bytes} bytes"
    return None


def _is_3mf(path: Path, head: bytes, limits: ZipLimits = ZipLimits()) -> tuple[bool, str]:
    if not head.startswith(b"PK\x03\x04"):
        return False, "not a zip archive"
    if (over := _zip_directory_over(path, limits)) is not None:
        return False, over
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except zipfile.BadZipFile as exc:
        return False, f"a broken zip archive ({exc})"
    if not any(n.lower().endswith(".model") for n in names):
        return False, "a zip archive without a 3D model part (3D/3dmodel.model)"
    return True, ""


def _ply_faces(head: bytes) -> int | None:
    """Faces a PLY header declares (None: not a PLY header, or no face element before end_header)."""
    if not _PLY_MAGIC.match(head):
        return None
    end = head.find(b"end_header")
    found = _PLY_FACES.search(head, 0, end) if end > 0 else None
    return int(found.group(1)) if found else None


def _off_faces(head: bytes) -> int | None:
    found = _OFF_COUNTS.match(head)
    return int(found.group(2)) if found else None


def _obj_has_vertices_and_faces(path: Path) -> bool:
    seen: set[bytes] = set()
    with open(path, "rb") as fh:
        tail = b""
        read = 0
        while read < _OBJ_SCAN_BYTES:
            chunk = fh.read(1024 * 1024)
            if not chunk:
                break
            read += len(chunk)
            block = tail + chunk
            cut = block.rfind(b"\n") + 1
            seen.update(m.group(1) for m in _OBJ_LINE.finditer(block[:cut] if cut else block))
            if seen == {b"v", b"f"}:
                return True
            tail = block[cut:] if cut else b""
        seen.update(m.group(1) for m in _OBJ_LINE.finditer(tail))
    return seen == {b"v", b"f"}


def check_framing(path: Path, size: int, head: bytes, declared: InputFormat | None,
                  zip_limits: ZipLimits = ZipLimits()) -> InputFormat:
    """The format the upload at ``path`` is framed as; raise 422 errors saying what is wrong.

    ``head`` holds the first bytes of the file; ``declared`` is the format its media type
    claims (None: sniff). A file framed as another supported format than declared is
    accepted as what it is.
    """
    if size == 0:
        raise EmptyUpload("the upload is empty")
    count = _binary_stl_count(head)
    if count is not None and size == 84 + 50 * count:
        if count == 0:
            raise NotAMesh("binary STL with 0 triangles", code="empty_mesh")
        return "stl"
    if _looks_ascii_stl(path, head):
        return "stl"
    ok_3mf, why_3mf = _is_3mf(path, head, zip_limits)
    if ok_3mf:
        return "3mf"
    if head.startswith(b"PK\x03\x04"):
        raise NotAMesh(f"3MF upload is {why_3mf}", code="invalid_3mf")
    if _PLY_MAGIC.match(head):
        faces = _ply_faces(_read_head(path, head))
        if not faces:
            raise NotAMesh("PLY upload without 'element face N' (N > 0) and 'end_header' in its header"
                           if faces is None else "PLY with 0 faces", code="invalid_ply" if faces is None else "empty_mesh")
        return "ply"
    if _OFF_MAGIC.match(head):
        faces = _off_faces(_read_head(path, head))
        if not faces:
            raise NotAMesh("OFF upload without its vertex and face counts" if faces is None else "OFF with 0 faces",
                           code="invalid_off" if faces is None else "empty_mesh")
        return "off"
    if b"\x00" not in head and _obj_has_vertices_and_faces(path):
        return "obj"

    if declared == "stl":
        if head.lstrip()[:5].lower() == b"solid":
            raise NotAMesh("ASCII STL without any facet", code="invalid_stl")
        expected = "less than 84 bytes" if count is None else f"84 + 50·{count} = {84 + 50 * count} bytes"
        raise NotAMesh(f"not an STL: as binary STL it would be {expected}, it is {size} bytes; "
                       "and it does not start with 'solid'", code="invalid_stl")
    if declared == "3mf":
        raise NotAMesh(f"3MF upload is {why_3mf}", code="invalid_3mf")
    if declared == "obj":
        raise NotAMesh("OBJ upload has no 'v' and 'f' lines", code="invalid_obj")
    if declared == "ply":
        raise NotAMesh("PLY upload does not start with 'ply'", code="invalid_ply")
    if declared == "off":
        raise NotAMesh("OFF upload does not start with 'OFF'", code="invalid_off")
    raise NotAMesh("not a mesh file: neither binary STL (size equation), ASCII STL (solid/facet), "
                   "3MF (zip with a model part), OBJ (v/f lines), PLY (ply header) nor OFF (OFF header)")
