"""What made each face of a result: the overlay's vocabulary, shared by the preview PNG, the
overlay GLB (one primitive and material per kind, named by it) and the dashboard."""

from __future__ import annotations

from typing import Final

# Index = the code in a (m,) int8 face-kind array; 0 is a face of the input, kept as it was.
FACE_KINDS: Final = ("original", "stitch", "hole", "flipped", "intersection")
ORIGINAL, STITCH, HOLE, FLIPPED, INTERSECTION = range(len(FACE_KINDS))

# sRGB 0-255. The input surface is a neutral grey so that any saturated pixel is overlay;
# the kinds are far apart in hue (magenta, orange, blue, green) and readable on white and black.
KIND_COLOURS: Final[dict[str, tuple[int, int, int]]] = {
    "original": (178, 178, 178),
    "stitch": (216, 27, 96),
    "hole": (251, 140, 0),
    "flipped": (30, 136, 229),
    "intersection": (67, 160, 71),
}
