"""The one table of mesh formats: names, file extensions, media types.

Upload framing, the routes and the worker all read it; the readers and writers themselves
are in ``worker.repair``, keyed by the same names (``worker.repair.params.MeshFormat``).
"""

from __future__ import annotations

from dataclasses import dataclass

from worker.repair.params import InputFormat, MeshFormat


@dataclass(frozen=True)
class Format:
    name: InputFormat
    extension: str  # of the files we write: input.<ext>, result.<ext>
    media_type: str  # Content-Type of a result in this format
    upload_media_types: tuple[str, ...]  # declared types that claim an upload is in this format; () = not accepted


FORMATS: dict[MeshFormat, Format] = {f.name: f for f in (  # type: ignore[misc]  # output names only
    Format("stl", "stl", "model/stl",
           ("model/stl", "model/x.stl-binary", "model/x.stl-ascii", "application/sla", "application/vnd.ms-pki.stl")),
    Format("3mf", "3mf", "model/3mf", ("model/3mf", "application/vnd.ms-package.3dmanufacturing-3dmodel+xml")),
    Format("obj", "obj", "model/obj", ("model/obj",)),
    # PLY has no registered media type; results are served as the customary application/x-ply.
    Format("ply", "ply", "application/x-ply", ("application/x-ply", "model/x-ply")),
)}

# What an upload may be: every output format, and OFF (read by the worker, never written).
INPUT_FORMATS: dict[InputFormat, Format] = {
    **FORMATS,  # type: ignore[dict-item]  # every MeshFormat is an InputFormat
    "off": Format("off", "off", "model/x-off", ("model/x-off", "application/x-off")),
}

# Declared media type of an upload -> the format it claims; application/octet-stream (None) is sniffed.
UPLOAD_MEDIA_TYPES: dict[str, InputFormat | None] = {
    **{media: f.name for f in INPUT_FORMATS.values() for media in f.upload_media_types},
    "application/octet-stream": None,
}
