"""Unseen CAD-export parts: OpenCASCADE solids tessellated face by face, with ground truth.

The corpus's ``cad/`` set is eight real parts whose every B-rep face gmsh meshed on its own,
as CAD exporters do: a shared edge gets different points on its two sides (cracks,
T-junctions), and the ``__holes`` variants lack one or two small faces. Issue 11's goal is
on parts the pipeline has never seen, so this makes more of that kind from random
constructive solids (boxes and cylinders cut by holes, pockets, grooves and spheres, fused
bosses, filleted and chamfered edges), in millimetres:

    python bench/cad_parts.py --seed 1 --count 12 --out /tmp/cad1

writes ``/tmp/cad1/<id>/case.stl`` (binary STL, float32 as an exporter writes it),
``truth.stl`` (the same solid meshed whole, watertight) and ``case.json`` for each part, and
a ``<id>__holes`` variant without one or two small faces (two adjacent ones half the time):
the layout of the corpus's synthetic set, so ``run_corpus.py --set synthetic`` runs it from a
copy of the bench whose ``corpus/synthetic`` points here. Needs gmsh (the bench extra).
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np
import trimesh

CURVATURE_ELEMENTS_PER_2PI = 12
FACE_FACTOR_RANGE = (0.6, 1.6)  # each face's mesh size, × the part's base size
BASE_SIZE_DIAGONALS = 40  # base size h0 = diagonal / this (the corpus's parts: 39)


def build_solid(gmsh, rng: np.random.Generator) -> int:
    """One random solid in gmsh's OCC kernel; returns its volume tag."""
    occ = gmsh.model.occ
    dx, dy, dz = rng.uniform(20, 90, 3)
    if rng.random() < 0.7:
        body = occ.addBox(0, 0, 0, dx, dy, dz)
    else:
        r = min(dx, dy) / 2
        body = occ.addCylinder(r, r, 0, 0, 0, dz, r)
        dx = dy = 2 * r
    tools = [_tool(occ, rng, dx, dy, dz) for _ in range(int(rng.integers(1, 4)))]
    body = occ.cut([(3, body)], [(3, t) for t in tools])[0][0][1]
    if rng.random() < 0.5:
        boss = occ.addCylinder(dx / 2, dy / 2, dz, 0, 0, rng.uniform(0.2, 0.5) * dz,
                               rng.uniform(0.08, 0.2) * min(dx, dy))
        body = occ.fuse([(3, body)], [(3, boss)])[0][0][1]
    occ.synchronize()
    return _round_edges(gmsh, body, rng, min(dx, dy, dz))


def _tool(occ, rng: np.random.Generator, dx: float, dy: float, dz: float) -> int:
    x, y = rng.uniform(0.25, 0.75) * dx, rng.uniform(0.25, 0.75) * dy
    small = min(dx, dy)
    kind = rng.choice(["hole", "pocket", "sphere", "groove"])
    if kind == "hole":
        return occ.addCylinder(x, y, -1, 0, 0, dz + 2, rng.uniform(0.05, 0.15) * small)
    if kind == "pocket":
        w, h = rng.uniform(0.1, 0.3) * dx, rng.uniform(0.1, 0.3) * dy
        return occ.addBox(x - w / 2, y - h / 2, dz * rng.uniform(0.5, 0.8), w, h, dz)
    if kind == "sphere":
        return occ.addSphere(x, y, dz, rng.uniform(0.1, 0.25) * small)
    return occ.addTorus(dx / 2, dy / 2, dz, rng.uniform(0.15, 0.3) * small, rng.uniform(0.04, 0.1) * small)


def _round_edges(gmsh, body: int, rng: np.random.Generator, size: float) -> int:
    """Fillet or chamfer one to three of the part's edges, where OCC manages it."""
    occ = gmsh.model.occ
    surfaces = gmsh.model.getBoundary([(3, body)], oriented=False)
    curves = sorted({abs(t) for _, t in gmsh.model.getBoundary(surfaces, combined=False, oriented=False)})
    if not curves or rng.random() < 0.3:
        return body
    pick = [int(c) for c in rng.choice(curves, size=min(len(curves), int(rng.integers(1, 4))), replace=False)]
    radius = float(rng.uniform(0.03, 0.08) * size)
    chamfer = rng.random() < 0.4
    try:
        if chamfer:
            faces = [int(gmsh.model.getAdjacencies(1, c)[0][0]) for c in pick]
            out = occ.chamfer([body], pick, faces, [radius] * len(pick), removeVolume=False)
        else:
            out = occ.fillet([body], pick, [radius], removeVolume=False)
    except Exception:  # OCC refuses some edge sets: the part keeps its sharp edges
        out = []
    if not out:
        occ.synchronize()
        return body
    occ.remove([(3, body)], recursive=True)
    occ.synchronize()
    return int(out[0][1])


def _triangles_over(node_tags: np.ndarray, gmsh, tag: int) -> np.ndarray:
    """Surface tag's triangles (t, 3) as positions in node_tags (gmsh numbers nodes by tags)."""
    _, _, elem_nodes = gmsh.model.mesh.getElements(2, tag)
    order = np.argsort(node_tags)
    return order[np.searchsorted(node_tags[order], elem_nodes[0])].astype(np.int64).reshape(-1, 3)


def _surface_triangles(gmsh, tag: int) -> tuple[np.ndarray, np.ndarray]:
    """One surface's mesh: its node coordinates and triangles over them."""
    node_tags, coords, _ = gmsh.model.mesh.getNodes(2, tag, includeBoundary=True)
    return coords.reshape(-1, 3), _triangles_over(node_tags, gmsh, tag)


def mesh_whole(gmsh, h0: float) -> trimesh.Trimesh:
    """The truth: every surface meshed together, so shared edges have one set of points."""
    gmsh.option.setNumber("Mesh.MeshSizeMax", h0)
    gmsh.model.mesh.generate(2)
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    tris = [_triangles_over(node_tags, gmsh, tag) for _, tag in gmsh.model.getEntities(2)]
    mesh = trimesh.Trimesh(coords.reshape(-1, 3), np.vstack(tris), process=True)
    trimesh.repair.fix_normals(mesh)
    gmsh.model.mesh.clear()
    return mesh


def mesh_face_by_face(gmsh, body: int, h0: float, rng: np.random.Generator) -> list[dict]:
    """Each B-rep face copied out of the solid and meshed at its own size (its edges with it)."""
    faces = [t for _, t in gmsh.model.getBoundary([(3, body)], oriented=False)]
    kinds = {t: gmsh.model.getType(2, t) for t in faces}
    curves = {t: {abs(c) for _, c in gmsh.model.getBoundary([(2, t)], oriented=False)} for t in faces}
    copies = {t: gmsh.model.occ.copy([(2, t)])[0][1] for t in faces}
    gmsh.model.occ.remove([(3, body)], recursive=True)
    gmsh.model.occ.synchronize()
    out = []
    for t in faces:
        factor = float(rng.uniform(*FACE_FACTOR_RANGE))
        points = gmsh.model.getBoundary([(2, copies[t])], recursive=True)
        gmsh.model.mesh.setSize(points, h0 * factor)
        out.append({"tag": t, "type": kinds[t], "factor": factor, "curves": curves[t]})
    gmsh.option.setNumber("Mesh.MeshSizeMax", 2 * h0)
    gmsh.model.mesh.generate(2)
    for face in out:
        face["vertices"], face["triangles"] = _surface_triangles(gmsh, copies[face["tag"]])
    return out


def _orient_like(face: dict, truth: trimesh.Trimesh) -> bool:
    """Flip a face's triangles to the truth's outward side; True where flipped."""
    tri = trimesh.Trimesh(face["vertices"], face["triangles"], process=False)
    _, _, nearest = trimesh.proximity.closest_point(truth, tri.triangles_center)
    flipped = float(np.einsum("ij,ij->", tri.face_normals * tri.area_faces[:, None],
                              truth.face_normals[nearest])) < 0
    if flipped:
        face["triangles"] = face["triangles"][:, ::-1]
    return flipped


def _dropped(faces: list[dict], rng: np.random.Generator) -> list[int]:
    """One of the three faces of fewest triangles, or it and the smallest of its neighbours
    half the time (two adjacent faces dropped: issue 11 item 3), as the corpus's __holes do;
    only where what is left borders at least two faces, not all on one plane, and each dropped face
    borders a kept one: a dimple, a boss whose faces all went, a torus groove or a dimple dropped
    with the plane around it leaves loops on one plane, and nothing says the feature was there."""
    sizes = np.array([len(f["triangles"]) for f in faces])
    order = [int(i) for i in np.argsort(sizes, kind="stable")]

    def recoverable(group: set[int]) -> bool:
        rims = set().union(*(faces[i]["curves"] for i in group))
        around = [faces[k] for k in order if k not in group and faces[k]["curves"] & rims]
        seen = all(any(f["curves"] & faces[i]["curves"] for f in around) for i in group)
        return seen and len(around) >= 2 and not _one_plane(around)

    firsts = [i for i in order if recoverable({i})][:3]
    if not firsts:
        return []
    first = int(rng.choice(firsts))
    seconds = [i for i in order if i != first and faces[i]["curves"] & faces[first]["curves"]
               and recoverable({first, i})]
    if seconds and rng.random() < 0.5:
        return [first, seconds[0]]
    return [first]


def _one_plane(faces: list[dict]) -> bool:
    """True where every face is planar and all lie on one plane: a torus groove's dropped face
    leaves two circles between an inner disk and the face around it, which a flat annulus fills
    as well as anything (nothing in the mesh says the groove was there)."""
    if any(f["type"] != "Plane" for f in faces):
        return False
    points = np.vstack([f["vertices"] for f in faces])
    centred = points - points.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    return float(np.abs(centred @ normal).max()) <= 1e-6 * float(np.ptp(points, axis=0).max())


MAX_CASE_DEVIATION = 0.005  # of the diagonal: farther, the faces' own meshes are not the truth's surface


def _deviation(faces: list[dict], truth: trimesh.Trimesh) -> float:
    """How far the face-by-face mesh lies from the truth and back (vertices both ways), × the diagonal:
    a face meshed at 1.6× the base size can cut its curvature coarser than the truth does."""
    case = trimesh.util.concatenate([trimesh.Trimesh(f["vertices"], f["triangles"], process=False) for f in faces])
    there = trimesh.proximity.closest_point(truth, case.vertices)[1].max()
    back = trimesh.proximity.closest_point(case, truth.vertices)[1].max()
    return float(max(there, back) / np.linalg.norm(truth.extents))


def _write_case(out_dir: str, name: str, faces: list[dict], keep: list[int], truth: trimesh.Trimesh,
                meta: dict) -> None:
    os.makedirs(os.path.join(out_dir, name), exist_ok=True)
    pieces = [trimesh.Trimesh(faces[i]["vertices"], faces[i]["triangles"], process=False) for i in keep]
    case = trimesh.util.concatenate(pieces)
    case.export(os.path.join(out_dir, name, "case.stl"))
    truth.export(os.path.join(out_dir, name, "truth.stl"))
    with open(os.path.join(out_dir, name, "case.json"), "w") as fh:
        json.dump({**meta, "id": name}, fh, indent=1)


def _valid_truth(truth: trimesh.Trimesh, occ_volume: float) -> bool:
    """Watertight, accepted by manifold3d (as score.py checks the truth), OCC's volume within 2%."""
    import manifold3d

    if not truth.is_watertight or abs(truth.volume - occ_volume) > 0.02 * occ_volume:
        return False
    mesh = manifold3d.Mesh(np.asarray(truth.vertices, np.float32), np.asarray(truth.faces, np.uint32))
    return manifold3d.Manifold(mesh).status() == manifold3d.Error.NoError


def make_part(gmsh, seed: int, index: int, out_dir: str) -> list[str]:
    rng = np.random.default_rng([seed, index])
    gmsh.clear()
    body = build_solid(gmsh, rng)
    lo, hi = np.array(gmsh.model.getBoundingBox(3, body)).reshape(2, 3)
    h0 = float(np.linalg.norm(hi - lo)) / BASE_SIZE_DIAGONALS
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", CURVATURE_ELEMENTS_PER_2PI)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    occ_volume = gmsh.model.occ.getMass(3, body)
    truth = mesh_whole(gmsh, h0)
    if not _valid_truth(truth, occ_volume):
        return []  # gmsh did not mesh this solid cleanly: no ground truth, no case
    faces = mesh_face_by_face(gmsh, body, h0, rng)
    flips = [_orient_like(f, truth) for f in faces]
    deviation = _deviation(faces, truth)
    if deviation > MAX_CASE_DEVIATION:
        return []  # the case would fail against its truth before any repair
    name = f"cad{seed}_{index:03d}"
    meta = {"generator": "bench/cad_parts.py", "seed": seed, "index": index, "base_size_h0": h0,
            "curvature_elements_per_2pi": CURVATURE_ELEMENTS_PER_2PI, "face_factor_range": FACE_FACTOR_RANGE,
            "faces": [{"type": f["type"], "factor": f["factor"], "flipped_to_match_truth": fl}
                      for f, fl in zip(faces, flips, strict=True)],
            "truth": {"volume": float(truth.volume), "faces": len(truth.faces), "occ_volume": occ_volume},
            "case_vs_truth_max_rel": deviation}
    _write_case(out_dir, name, faces, list(range(len(faces))), truth,
                {**meta, "defects": {"cracks": True}, "dropped_faces": []})
    drop = _dropped(faces, rng)
    if not drop:
        return [name]
    keep = [i for i in range(len(faces)) if i not in drop]
    _write_case(out_dir, name + "__holes", faces, keep, truth,
                {**meta, "defects": {"cracks": True, "holes": True},
                 "dropped_faces": [{"index": i, "type": faces[i]["type"]} for i in drop]})
    return [name, name + "__holes"]


def main() -> int:
    import gmsh

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=12, help="parts (each written whole and with holes)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    made = []
    try:
        for i in range(args.count):
            try:
                made += make_part(gmsh, args.seed, i, args.out)
            except Exception as exc:  # gmsh cannot mesh some periodic or degenerate surfaces
                print(f"part {i}: skipped ({exc})")
    finally:
        gmsh.finalize()
    print(f"{len(made)} cases in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
