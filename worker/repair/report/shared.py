"""The value types every section of the report uses: points, and what made each face of the result."""

from __future__ import annotations

from typing import Final, Literal, get_args

Vec3 = tuple[float, float, float]

FaceKind = Literal["original", "stitch", "hole", "flipped", "intersection", "solidify"]
"""What made a face of the result: kept from the input as it was, added by stitching a match, added
by filling a hole, an input face reversed (consistency, a flipped component or shell), cut along
an intersection, or made by ``solidify`` (the level set around an open sheet or a soup). ``RepairOutcome.face_kind`` holds one code per face: the index in ``FACE_KINDS``."""

FACE_KINDS: Final[tuple[FaceKind, ...]] = get_args(FaceKind)
