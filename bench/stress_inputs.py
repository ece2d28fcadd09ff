"""Broken inputs the pipeline was never tuned to (issue 11: "no internal error on any unseen file").

    /tmp/benchvenv/bin/python bench/stress_inputs.py --out /tmp/robust1/stress [--seed 11] [--combos 24]

Clean solids (trimesh primitives, manifold3d unions of two of them, the corpus's cad / synthetic
``truth.stl`` when ../shared/corpus is there) get the defects real files have, one at a time and
two or three at once, and are written in every format the repair reads. Each case is a directory
``NAME/`` holding ``case.<ext>``, ``truth.stl`` (the solid a faithful repair gives back) and
``case.json`` (base, defects, format). Deterministic for a seed. Run them with ``stress_run.py``.
``--units`` writes instead five of the synthetic corpus's cracked exports as if written in inches
and in metres (the same part, every coordinate scaled).
"""

from __future__ import annotations

import argparse
import json
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import manifold3d
import numpy as np
import trimesh

Mesh = tuple[np.ndarray, np.ndarray]  # vertices (n, 3) float64, faces (m, 3) int64
CORPUS = Path(__file__).resolve().parents[2] / "shared" / "corpus"


def _tm(m: trimesh.Trimesh) -> Mesh:
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _manifold(mesh: Mesh) -> manifold3d.Manifold:
    v, f = mesh
    return manifold3d.Manifold(manifold3d.Mesh(vert_properties=v.astype(np.float32), tri_verts=f.astype(np.uint32)))


def _from_manifold(m: manifold3d.Manifold) -> Mesh:
    out = m.to_mesh()
    return np.asarray(out.vert_properties[:, :3], dtype=np.float64), np.asarray(out.tri_verts, dtype=np.int64)


def union(a: Mesh, b: Mesh) -> Mesh:
    return _from_manifold(_manifold(a) + _manifold(b))


def bases() -> dict[str, Mesh]:
    """The clean solids, each closed and outward."""
    c = trimesh.creation
    box = c.box(extents=(30.0, 20.0, 12.0))
    out = {
        "box": _tm(box),
        "box_fine": _tm(box.subdivide().subdivide().subdivide()),
        "icosphere": _tm(c.icosphere(subdivisions=3, radius=10.0)),
        "capsule": _tm(c.capsule(height=20.0, radius=5.0, count=[24, 24])),
        "cylinder": _tm(c.cylinder(radius=8.0, height=20.0, sections=48)),
        "torus": _tm(c.torus(major_radius=15.0, minor_radius=5.0, major_sections=48, minor_sections=24)),
        "annulus": _tm(c.annulus(r_min=5.0, r_max=10.0, height=8.0, sections=48)),
    }
    cyl = c.cylinder(radius=6.0, height=30.0, sections=40)
    out["box_cyl_union"] = union(out["box"], _tm(cyl.apply_translation((10.0, 0.0, 0.0))))
    sph = c.icosphere(subdivisions=3, radius=9.0).apply_translation((8.0, 6.0, 5.0))
    out["box_sphere_union"] = union(out["box"], _tm(sph))
    for sub, names in (("cad", ("as1_bracket", "chair_seat", "cq_cylinder", "exhaust_c", "wedge")),
                       ("synthetic", ("syn_s0_002_filleted_box", "syn_s0_003_plate_holes", "syn_s0_004_drums",
                                      "syn_s0_006_hollow_box"))):
        for name in names:
            path = CORPUS / sub / name / "truth.stl"
            if path.is_file():
                m = trimesh.load(path, process=False, force="mesh")
                m.merge_vertices()
                out[f"{sub}_{name.replace('syn_s0_', '')}"] = _tm(m)
    return out


# ---- defects: (mesh, rng) -> (broken, truth) -------------------------------------------------


def _diag(v: np.ndarray) -> float:
    return float(np.linalg.norm(v.max(0) - v.min(0)))


def _face_adjacency(f: np.ndarray) -> list[list[int]]:
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(f)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    e, o = edges[order], owner[order]
    same = np.all(e[1:] == e[:-1], axis=1)
    nbrs: list[list[int]] = [[] for _ in range(len(f))]
    for i in np.flatnonzero(same):
        nbrs[o[i]].append(int(o[i + 1]))
        nbrs[o[i + 1]].append(int(o[i]))
    return nbrs


def _patch(f: np.ndarray, seed_face: int, size: int) -> np.ndarray:
    """Up to ``size`` faces edge-connected to ``seed_face`` (breadth first)."""
    nbrs = _face_adjacency(f)
    seen, queue = [seed_face], [seed_face]
    got = {seed_face}
    while queue and len(seen) < size:
        for n in nbrs[queue.pop(0)]:
            if n not in got and len(seen) < size:
                got.add(n)
                seen.append(n)
                queue.append(n)
    return np.array(seen, dtype=np.int64)


def _sharp_face(v: np.ndarray, f: np.ndarray, rng: np.random.Generator) -> int:
    """A face on an edge whose dihedral angle is over 60° (any face when there is none)."""
    m = trimesh.Trimesh(v, f, process=False)
    sharp = m.face_adjacency[m.face_adjacency_angles > np.radians(60)]
    return int(sharp[rng.integers(len(sharp)), 0]) if len(sharp) else int(rng.integers(len(f)))


def holes_small(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    v, f = mesh
    drop = rng.choice(len(f), size=min(len(f) // 4, int(rng.integers(1, 4))), replace=False)
    return v, np.delete(f, drop, axis=0)


def hole_patch(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    v, f = mesh
    drop = _patch(f, int(rng.integers(len(f))), min(len(f) // 4, int(rng.integers(4, 31))))
    return v, np.delete(f, drop, axis=0)


def hole_sharp(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    v, f = mesh
    drop = _patch(f, _sharp_face(v, f, rng), min(len(f) // 4, int(rng.integers(2, 16))))
    return v, np.delete(f, drop, axis=0)


def flip_faces(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    v, f = mesh
    f = f.copy()
    pick = rng.random(len(f)) < 0.05
    f[pick] = f[pick][:, ::-1]
    return v, f


def flip_patch(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    v, f = mesh
    f = f.copy()
    pick = _patch(f, int(rng.integers(len(f))), max(1, len(f) // 5))
    f[pick] = f[pick][:, ::-1]
    return v, f


def dup_faces(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    v, f = mesh
    pick = rng.choice(len(f), size=max(1, len(f) // 20), replace=False)
    extra = f[pick]
    if rng.random() < 0.5:  # some duplicates the other way round
        extra = extra[:, ::-1]
    return v, np.concatenate([f, extra])


def degenerate(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    """Zero-area faces: repeated corners and collinear triples (an edge's midpoint)."""
    v, f = mesh
    pick = rng.choice(len(f), size=max(1, len(f) // 30), replace=False)
    rep = f[pick].copy()
    rep[:, 2] = rep[:, 1]
    lines = f[rng.choice(len(f), size=max(1, len(f) // 30), replace=False)]
    mids = (v[lines[:, 0]] + v[lines[:, 1]]) / 2
    idx = len(v) + np.arange(len(mids))
    col = np.stack([lines[:, 0], idx, lines[:, 1]], axis=1)
    return np.concatenate([v, mids]), np.concatenate([f, rep, col])


def tjunction(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    """An edge split on one side only: the face is cut in two at its edge's midpoint, the
    neighbour across that edge is not."""
    v, f = mesh
    pick = rng.choice(len(f), size=max(1, len(f) // 10), replace=False)
    keep = np.setdiff1d(np.arange(len(f)), pick)
    a, b, c = f[pick].T
    mids = (v[a] + v[b]) / 2
    m = len(v) + np.arange(len(pick))
    halves = np.concatenate([np.stack([a, m, c], 1), np.stack([m, b, c], 1)])
    return np.concatenate([v, mids]), np.concatenate([f[keep], halves])


def _jitter(scale: float) -> Callable[[Mesh, np.random.Generator], Mesh]:
    def jitter(mesh: Mesh, rng: np.random.Generator) -> Mesh:
        v, f = mesh
        return v + rng.uniform(-1, 1, v.shape) * scale * _diag(v), f

    return jitter


def _soup_jitter(scale: float) -> Callable[[Mesh, np.random.Generator], Mesh]:
    """Every face owns its corners (an STL), each copy moved on its own: cracks everywhere."""

    def soup(mesh: Mesh, rng: np.random.Generator) -> Mesh:
        v, f = mesh
        w = v[f].reshape(-1, 3)
        return w + rng.uniform(-1, 1, w.shape) * scale * _diag(v), np.arange(len(w)).reshape(-1, 3)

    return soup


def weld64(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    """Corners as separate vertices that agree in float32 but not float64 (an OBJ written by a
    double-precision exporter that computed each face's corners on its own)."""
    v, f = mesh
    w = v[f].reshape(-1, 3)
    w = w * (1 + rng.uniform(-1, 1, w.shape) * 1e-12)
    return w, np.arange(len(w)).reshape(-1, 3)


def debris(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    """A few tiny loose triangles near the surface."""
    v, f = mesh
    d = _diag(v)
    at = v[rng.choice(len(v), size=5)] + rng.normal(size=(5, 3)) * 0.01 * d
    tri = at[:, None, :] + rng.normal(size=(5, 3, 3)) * 1e-3 * d
    return np.concatenate([v, tri.reshape(-1, 3)]), np.concatenate([f, len(v) + np.arange(15).reshape(5, 3)])


def fin(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    """A third face on an existing edge, sticking out (a non-manifold edge)."""
    v, f = mesh
    face = f[int(rng.integers(len(f)))]
    a, b = v[face[0]], v[face[1]]
    n = np.cross(v[face[1]] - v[face[0]], v[face[2]] - v[face[0]])
    n /= np.linalg.norm(n) or 1.0
    tip = (a + b) / 2 + n * 0.2 * np.linalg.norm(b - a)
    return np.concatenate([v, tip[None]]), np.concatenate([f, [[face[1], face[0], len(v)]]])


def inside_out(mesh: Mesh, rng: np.random.Generator) -> Mesh:
    v, f = mesh
    return v, f[:, ::-1].copy()


def _shift(mesh: Mesh, rng: np.random.Generator) -> np.ndarray:
    v, _ = mesh
    ext = v.max(0) - v.min(0)
    return ext * rng.uniform(0.15, 0.35, 3)


# ---- defects that change the solid: (mesh, rng) -> (broken, truth) ----------------------------


def dup_shell(mesh: Mesh, rng: np.random.Generator) -> tuple[Mesh, Mesh]:
    """A second copy, offset so the two overlap: the union is the truth."""
    v, f = mesh
    other = (v + _shift(mesh, rng), f)
    return (np.concatenate([v, other[0]]), np.concatenate([f, f + len(v)])), union(mesh, other)


def dup_shell_exact(mesh: Mesh, rng: np.random.Generator) -> tuple[Mesh, Mesh]:
    """The same shell twice (an exporter writing a body twice)."""
    v, f = mesh
    return (np.concatenate([v, v]), np.concatenate([f, f + len(v)])), mesh


def _shrunk_inside(mesh: Mesh) -> Mesh:
    """The mesh shrunk about its box centre until it lies strictly inside the mesh (a gap of at
    least 1% of the diagonal), so the two never touch."""
    v, f = mesh
    c = (v.max(0) + v.min(0)) / 2
    outer = _manifold(mesh)
    for k in (0.4, 0.3, 0.2, 0.1):
        inner = (c + (v - c) * k, f)
        m = _manifold(inner)
        if abs((outer ^ m).volume() - m.volume()) < 1e-9 * m.volume() and outer.min_gap(m, _diag(v)) > 0.01 * _diag(v):
            return inner
    return inner


def cavity(mesh: Mesh, rng: np.random.Generator) -> tuple[Mesh, Mesh]:
    """A shrunk, inward copy inside: a hollow solid."""
    v, f = mesh
    inner = _shrunk_inside(mesh)
    both = (np.concatenate([v, inner[0]]), np.concatenate([f, inner[1][:, ::-1] + len(v)]))
    return both, both


def nested_outward(mesh: Mesh, rng: np.random.Generator) -> tuple[Mesh, Mesh]:
    """A shrunk copy inside, facing out as well: a body inside a body, the union is the outer one."""
    v, f = mesh
    inner = _shrunk_inside(mesh)
    return (np.concatenate([v, inner[0]]), np.concatenate([f, inner[1] + len(v)])), mesh


def _transform(scale: float, offset: float) -> Callable[[Mesh], Mesh]:
    def tf(mesh: Mesh) -> Mesh:
        return mesh[0] * scale + offset, mesh[1]

    return tf


SIMPLE: dict[str, Callable[[Mesh, np.random.Generator], Mesh]] = {
    "holes_small": holes_small, "hole_patch": hole_patch, "hole_sharp": hole_sharp,
    "flip_faces": flip_faces, "flip_patch": flip_patch, "dup_faces": dup_faces, "degenerate": degenerate,
    "tjunction": tjunction, "jitter_1e-6": _jitter(1e-6), "jitter_1e-4": _jitter(1e-4), "jitter_1e-3": _jitter(1e-3),
    "soup_1e-6": _soup_jitter(1e-6), "soup_1e-4": _soup_jitter(1e-4), "weld64": weld64, "debris": debris,
    "fin": fin, "inside_out": inside_out,
}
STRUCTURAL: dict[str, Callable[[Mesh, np.random.Generator], tuple[Mesh, Mesh]]] = {
    "dup_shell": dup_shell, "dup_shell_exact": dup_shell_exact, "cavity": cavity, "nested_outward": nested_outward,
}
TRANSFORMS: dict[str, Callable[[Mesh], Mesh]] = {
    "scale_1e-3": _transform(1e-3, 0.0), "scale_1e4": _transform(1e4, 0.0), "offset_1e5": _transform(1.0, 1e5),
}
ALL = list(SIMPLE) + list(STRUCTURAL) + list(TRANSFORMS)
FORMATS = ("stl", "stl_ascii", "obj", "obj_vn_vt", "ply", "ply_ascii", "off", "3mf")


def apply(mesh: Mesh, names: list[str], rng: np.random.Generator) -> tuple[Mesh, Mesh]:
    """The defects: the one that changes the solid first (on the clean mesh), then the surface
    defects on the result, then a change of scale or place (on broken and truth alike)."""
    broken, truth = mesh, mesh
    for name in (n for n in names if n in STRUCTURAL):
        broken, truth = STRUCTURAL[name](broken, rng)
    for name in (n for n in names if n in SIMPLE):
        broken = SIMPLE[name](broken, rng)
    for name in (n for n in names if n in TRANSFORMS):
        broken, truth = TRANSFORMS[name](broken), TRANSFORMS[name](truth)
    return broken, truth


def _write_3mf(v: np.ndarray, f: np.ndarray, path: Path) -> None:
    """The smallest 3MF package: one object, one build item (no networkx for trimesh's writer)."""
    ns = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
    verts = "".join(f'<vertex x="{x:.9g}" y="{y:.9g}" z="{z:.9g}"/>' for x, y, z in v)
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in f)
    model = (f'<?xml version="1.0" encoding="UTF-8"?><model unit="millimeter" xmlns="{ns}"><resources>'
             f'<object id="1" type="model"><mesh><vertices>{verts}</vertices><triangles>{tris}</triangles>'
             '</mesh></object></resources><build><item objectid="1"/></build></model>')
    types = ('<?xml version="1.0" encoding="UTF-8"?><Types xmlns="http://schemas.openxmlformats.org/package/2006/'
             'content-types"><Default Extension="rels" ContentType="application/vnd.openxmlformats-package.'
             'relationships+xml"/><Default Extension="model" ContentType="application/vnd.ms-package.'
             '3dmanufacturing-3dmodel+xml"/></Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.openxmlformats.org/package/'
            '2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.'
            'com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("[Content_Types].xml", types)
        z.writestr("_rels/.rels", rels)
        z.writestr("3D/3dmodel.model", model)


def write(mesh: Mesh, path_stem: Path, fmt: str) -> Path:
    v, f = mesh
    m = trimesh.Trimesh(v, f, process=False)
    if fmt == "stl":
        p = path_stem.with_suffix(".stl")
        m.export(p, file_type="stl")
    elif fmt == "stl_ascii":
        p = path_stem.with_suffix(".stl")
        m.export(p, file_type="stl_ascii")
    elif fmt == "obj":
        p = path_stem.with_suffix(".obj")
        p.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in v)
                     + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f))
    elif fmt == "obj_vn_vt":
        p = path_stem.with_suffix(".obj")
        n = trimesh.Trimesh(v, f, process=False).vertex_normals if len(f) else np.zeros_like(v)
        p.write_text("# exported with normals and texture coordinates\no part\n"
                     + "".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in v)
                     + "".join(f"vt {x % 1:.6f} {y % 1:.6f}\n" for x, y, _ in v)
                     + "".join(f"vn {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in n)
                     + "usemtl default\ns 1\n"
                     + "".join(f"f {a + 1}/{a + 1}/{a + 1} {b + 1}/{b + 1}/{b + 1} {c + 1}/{c + 1}/{c + 1}\n"
                               for a, b, c in f))
    elif fmt == "obj_groups":  # one group per side (dominant normal axis and sign), as per-face CAD exports
        p = path_stem.with_suffix(".obj")
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        axis = np.argmax(np.abs(n), axis=1)
        side = axis * 2 + (n[np.arange(len(f)), axis] > 0)
        p.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in v)
                     + "".join(f"g side{k}\nusemtl m{k}\n" + "".join(f"f {a + 1} {b + 1} {c + 1}\n"
                                                                      for a, b, c in f[side == k])
                               for k in np.unique(side).tolist()))
    elif fmt in ("ply", "ply_ascii"):
        p = path_stem.with_suffix(".ply")
        p.write_bytes(trimesh.exchange.ply.export_ply(m, encoding="binary" if fmt == "ply" else "ascii"))
    elif fmt == "off":
        p = path_stem.with_suffix(".off")
        p.write_text(f"OFF\n{len(v)} {len(f)} 0\n" + "".join(f"{x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in v)
                     + "".join(f"3 {a} {b} {c}\n" for a, b, c in f))
    elif fmt == "3mf":
        p = path_stem.with_suffix(".3mf")
        _write_3mf(v, f, p)
    else:
        raise ValueError(fmt)
    return p


def cases(seed: int, combos: int) -> list[tuple[str, str, list[str], str]]:
    """(name, base, defects, format) for every case: each defect once on a few bases (STL), each
    format on two defects, then ``combos`` random combinations of two or three."""
    rng = np.random.default_rng(seed)
    names = sorted(bases())
    prim = [n for n in names if not n.startswith(("cad_", "synthetic_"))]
    out = []
    for d in ALL:
        for b in rng.choice(names, size=3, replace=False):
            out.append((f"{d}__{b}", str(b), [d], "stl"))
    for fmt in FORMATS:
        for d in ("hole_patch", "soup_1e-6", "flip_patch"):
            b = str(rng.choice(prim))
            out.append((f"fmt_{fmt}__{d}__{b}", b, [d], fmt))
    for i in range(combos):
        k = int(rng.integers(2, 4))
        ds = [str(x) for x in rng.choice(list(SIMPLE), size=k - 1, replace=False)]
        ds.append(str(rng.choice(list(SIMPLE) + list(STRUCTURAL) + list(TRANSFORMS))))
        ds = list(dict.fromkeys(ds))
        b = str(rng.choice(names))
        fmt = str(rng.choice(FORMATS)) if rng.random() < 0.3 else "stl"
        out.append((f"combo{i:02d}_{'+'.join(ds)}__{b}__{fmt}", b, ds, fmt))
    for d in ("hole_patch", "soup_1e-6", "flip_patch"):  # added after the rest: earlier cases keep their seeds
        b = str(rng.choice(prim))
        out.append((f"fmt_obj_groups__{d}__{b}", b, [d], "obj_groups"))
    return out


SCALED = ("syn_s0_000_box", "syn_s0_001_cylinder", "syn_s0_003_plate_holes", "syn_s0_005_sphere_perforated",
          "syn_s0_007_box_tjunction")
UNITS = {"in": 1 / 25.4, "m": 1e-3}  # the same part written in inches, in metres


def scaled_corpus(out: Path) -> int:
    """The synthetic corpus's cracked CAD exports (case.stl, truth.stl) as written in other units:
    the same file, every coordinate times 1/25.4 or 1e-3 (float32 as STL stores it)."""
    n = 0
    for name in SCALED:
        src = CORPUS / "synthetic" / name
        if not (src / "case.stl").is_file():
            continue
        for unit, k in UNITS.items():
            d = out / f"units_{unit}__{name}"
            d.mkdir(parents=True, exist_ok=True)
            for what in ("case", "truth"):
                m = trimesh.load(src / f"{what}.stl", process=False, force="mesh")
                trimesh.Trimesh(np.asarray(m.vertices) * k, m.faces, process=False).export(d / f"{what}.stl")
            (d / "case.json").write_text(json.dumps({"base": name, "defects": [f"units_{unit}"], "format": "stl",
                                                     "input": "case.stl", "faces": int(len(m.faces))}, indent=1))
            n += 1
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("/tmp/robust1/stress"))
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--combos", type=int, default=24)
    ap.add_argument("--units", action="store_true", help="only the corpus's cracked exports in inches and metres")
    args = ap.parse_args()
    if args.units:
        print(f"{scaled_corpus(args.out)} cases in {args.out}", file=sys.stderr)
        return 0
    solids = bases()
    for i, (name, base, defects, fmt) in enumerate(cases(args.seed, args.combos)):
        rng = np.random.default_rng([args.seed, i])
        broken, truth = apply(solids[base], defects, rng)
        d = args.out / name
        d.mkdir(parents=True, exist_ok=True)
        for old in d.glob("case.*"):
            old.unlink()
        path = write(broken, d / "case", fmt)
        trimesh.Trimesh(*truth, process=False).export(d / "truth.stl")
        # what score.py compares against when it cannot read the input itself (3MF without networkx)
        (d / "input_ref.ply").write_bytes(trimesh.exchange.ply.export_ply(trimesh.Trimesh(*broken, process=False)))
        (d / "case.json").write_text(json.dumps({"base": base, "defects": defects, "format": fmt,
                                                 "input": path.name, "faces": int(len(broken[1]))}, indent=1))
    print(f"{i + 1} cases in {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
