"""The face kinds (``worker.repair.report.FACE_KINDS``: what made each face of a result) as the
pictures use them: their codes and colours, shared by the preview PNG and the overlay GLB (one
primitive and material per kind, named by it), whose names and colours the dashboard reads."""

from __future__ import annotations

from typing import Final

from worker.repair.report import FACE_KINDS

# The codes of a (m,) int8 face-kind array (``RepairOutcome.face_kind``): indices into FACE_KINDS.
ORIGINAL, STITCH, HOLE, FLIPPED, INTERSECTION = (FACE_KINDS.index(k) for k in (
    "original", "stitch", "hole", "flipped", "intersection"))

# sRGB 0-255. The input surface is a neutral grey so that any saturated pixel is overlay;
# the kinds are far apart in hue (magenta, orange, blue, green, purple) and readable on white and black.
KIND_COLOURS: Final[dict[str, tuple[int, int, int]]] = {
    "original": (178, 178, 178),
    "stitch": (216, 27, 96),
    "hole": (251, 140, 0),
    "flipped": (30, 136, 229),
    "intersection": (67, 160, 71),
    "solidify": (142, 36, 170),
}
