"""The overlay GLB: the repaired mesh as glTF 2.0 binary, one primitive per face kind.

Every primitive shares one vertex buffer (trimesh writes an identical array once) and has its
own index buffer and material, both named by the kind (``kinds.FACE_KINDS``: ``original``,
``stitch``, ``hole``, ``flipped``, ``intersection``), coloured as in the preview (the factor in
linear light, as glTF defines it); a kind no face has is left out. Any glTF viewer shows the additions in colour; the dashboard reads the
node names to colour, count and toggle them.
"""

from __future__ import annotations

import numpy as np
import trimesh
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial

from .kinds import FACE_KINDS, KIND_COLOURS, ORIGINAL


def overlay_glb(vertices: np.ndarray, faces: np.ndarray, face_kind: np.ndarray | None = None) -> bytes:
    """vertices : (n, 3) float; faces : (m, 3) int; face_kind : (m,) codes of ``FACE_KINDS``
    (None: all original) → the bytes of a .glb file."""
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    kind = np.zeros(len(f), np.int64) if face_kind is None else np.asarray(face_kind, np.int64)
    if kind.shape != (len(f),):
        raise ValueError(f"face_kind has shape {kind.shape}, expected ({len(f)},)")
    scene = trimesh.Scene()
    for code, name in enumerate(FACE_KINDS):
        mine = f[kind == code]
        if len(mine) == 0 and code != ORIGINAL:
            continue
        material = PBRMaterial(name=name, baseColorFactor=(*_linear(KIND_COLOURS[name]), 255), metallicFactor=0.0,
                               roughnessFactor=0.8, doubleSided=code != ORIGINAL)
        part = trimesh.Trimesh(v, mine, process=False, validate=False, visual=TextureVisuals(material=material))
        scene.add_geometry(part, geom_name=name, node_name=name)
    data = scene.export(file_type="glb", include_normals=False)
    return bytes(data)


def _linear(srgb: tuple[int, int, int]) -> tuple[int, ...]:
    """sRGB 0-255 → linear 0-255: glTF's baseColorFactor is linear (trimesh stores it as 8 bits)."""
    c = np.asarray(srgb, np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return tuple(int(round(x)) for x in linear * 255)
