"""worker/render/overlay.py: the overlay GLB — one primitive per kind present, shared vertices."""

from __future__ import annotations

import json
import struct

import numpy as np
import trimesh

from tests.meshes import cube
from worker.render.kinds import FACE_KINDS, HOLE, STITCH
from worker.render.overlay import overlay_glb


def _gltf(data: bytes) -> dict:
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert (magic, version, length) == (b"glTF", 2, len(data))
    size, kind = struct.unpack("<I4s", data[12:20])
    assert kind == b"JSON"
    return json.loads(data[20:20 + size])


def test_overlay_glb_has_a_primitive_per_kind_present():
    v, f = cube()
    k = np.zeros(len(f), np.int8)
    k[[0, 1, 2]] = HOLE
    k[7] = STITCH
    gltf = _gltf(overlay_glb(v, f, k))
    names = [n["name"] for n in gltf["nodes"]]
    assert names == ["original", "stitch", "hole"]
    counts = {}
    for node in gltf["nodes"]:
        (prim,) = gltf["meshes"][node["mesh"]]["primitives"]
        counts[node["name"]] = gltf["accessors"][prim["indices"]]["count"] // 3
        assert gltf["materials"][prim["material"]]["name"] == node["name"]
    assert counts == {"original": 8, "stitch": 1, "hole": 3}
    positions = {gltf["meshes"][n["mesh"]]["primitives"][0]["attributes"]["POSITION"] for n in gltf["nodes"]}
    assert len(positions) == 1  # one vertex buffer for all


def test_overlay_glb_reads_back_as_the_same_faces():
    v, f = cube()
    k = np.zeros(len(f), np.int8)
    k[5] = STITCH
    scene = trimesh.load(trimesh.util.wrap_as_stream(overlay_glb(v, f, k)), file_type="glb", process=False)
    total = sum(len(g.faces) for g in scene.geometry.values())
    assert total == len(f)
    assert set(scene.geometry) == {"original", "stitch"}
    assert all(name in FACE_KINDS for name in scene.geometry)


def test_overlay_glb_without_additions_is_the_mesh_alone():
    v, f = cube()
    gltf = _gltf(overlay_glb(v, f))
    assert [n["name"] for n in gltf["nodes"]] == ["original"]
