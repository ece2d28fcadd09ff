"""CSG speed: our Segal & Sequin engine against manifold3d's booleans, in the same run.

    python bench/csg_speed.py [--n 158] [--repeat 3] [--profile] [--no-corpus]

1. Union of two 100,000-triangle latitude-longitude spheres (n=158: 99,856 triangles each).
2. Union of two offset, slightly rotated copies of corpus solids (their ground truths), skipped
   when ../shared/corpus is absent.

For each: best-of-``repeat`` wall time of ``boolean_meshes(..., "union")`` and of manifold3d's
``a + b`` (with ``to_mesh``), the ratio (goal: within 10x at 100k triangles), our per-phase
breakdown (broad, narrow, cut, classify, output), our main-thread CPU time (steadier than wall time on a
loaded machine: manifold3d's threads are not in it) with the load average, the pair counts (considered, rejected by boxes,
tested, intersecting; goal: boxes reject > 99%), and the volume difference to manifold3d's result.
``--profile`` prints cProfile's top functions of one run of ours.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import sys
import time
from pathlib import Path

import manifold3d
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from worker.repair.intersections import boolean_meshes  # noqa: E402

CORPUS = ROOT.parent / "shared" / "corpus"
CORPUS_PARTS = ("cad/as1_bracket/truth.stl", "synthetic/syn_s0_021_sphere_perforated/truth.stl")
RATIO_GOAL = 10.0
REJECT_GOAL = 0.99

Mesh = tuple[np.ndarray, np.ndarray]


def uv_sphere(radius: float, centre: tuple[float, float, float], n: int) -> Mesh:
    lat = np.linspace(0, np.pi, n + 1)[1:-1]
    lon = np.linspace(0, 2 * np.pi, 2 * n, endpoint=False)
    ring = np.stack([np.outer(np.sin(lat), np.cos(lon)), np.outer(np.sin(lat), np.sin(lon)),
                     np.outer(np.cos(lat), np.ones_like(lon))], axis=2).reshape(-1, 3)
    v = np.vstack([[0, 0, 1], ring, [0, 0, -1]]) * radius + np.asarray(centre, float)
    m = 2 * n
    j = np.arange(m)
    jn = (j + 1) % m
    cap = np.column_stack([np.zeros(m, np.int64), 1 + j, 1 + jn])
    i = np.arange(n - 2)[:, None]
    a, b = 1 + i * m + j, 1 + i * m + jn
    c, d = a + m, b + m
    body = np.stack([np.stack([a, c, d], -1), np.stack([a, d, b], -1)], axis=2).reshape(-1, 3)
    last, base = len(v) - 1, 1 + (n - 2) * m
    bottom = np.column_stack([np.full(m, last), base + jn, base + j])
    return v, np.vstack([cap, body, bottom]).astype(np.int64)


def load(path: Path) -> Mesh:
    import trimesh

    m = trimesh.load(str(path), process=False, force="mesh")
    u, inv = np.unique(np.asarray(m.vertices, np.float64), axis=0, return_inverse=True)
    return u, inv.reshape(-1)[np.asarray(m.faces, np.int64)]


def moved_copy(mesh: Mesh, shift_frac: float, degrees: float) -> Mesh:
    v, f = mesh
    lo, hi = v.min(axis=0), v.max(axis=0)
    c = 0.5 * (lo + hi)
    t = np.radians(degrees)
    rot = np.array([[np.cos(t), -np.sin(t), 0.0], [np.sin(t), np.cos(t), 0.0], [0.0, 0.0, 1.0]])
    return (v - c) @ rot.T + c + shift_frac * (hi - lo), f


def to_manifold(mesh: Mesh) -> manifold3d.Manifold:
    v, f = mesh
    if hasattr(manifold3d, "Mesh64"):
        return manifold3d.Manifold(manifold3d.Mesh64(vert_properties=np.ascontiguousarray(v, np.float64),
                                                     tri_verts=np.ascontiguousarray(f, np.uint64)))
    return manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.ascontiguousarray(v, np.float32),
                                               tri_verts=np.ascontiguousarray(f, np.uint32)))


def volume(v: np.ndarray, f: np.ndarray) -> float:
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def measure(name: str, a: Mesh, b: Mesh, repeat: int, profile: bool) -> dict[str, float]:
    ma, mb = to_manifold(a), to_manifold(b)
    boolean_meshes([a, b], "union")  # warm imports and caches
    ours, theirs, ours_cpu = np.inf, np.inf, np.inf
    result = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.thread_time()
        result = boolean_meshes([a, b], "union")
        ours, ours_cpu = min(ours, time.perf_counter() - t0), min(ours_cpu, time.thread_time() - c0)
        t0 = time.perf_counter()
        ref = ma + mb
        ref.to_mesh()
        theirs = min(theirs, time.perf_counter() - t0)
    assert result is not None
    rep = result.report
    ratio = ours / theirs
    rejected = rep.pairs_rejected_by_boxes / max(rep.pairs_considered, 1)
    vol_rel = abs(volume(result.vertices, result.faces) - ref.volume()) / max(abs(ref.volume()), 1e-300)
    tri = len(a[1]) + len(b[1])
    print(f"\n== {name}: {len(a[1]):,} + {len(b[1]):,} triangles")
    print(f"ours {ours:.3f}s  manifold3d {theirs:.3f}s  ratio {ratio:.1f}x "
          f"({'PASS' if ratio <= RATIO_GOAL else 'FAIL'} goal {RATIO_GOAL:.0f}x)  "
          f"ours main-thread CPU {ours_cpu:.3f}s (load {os.getloadavg()[0]:.1f})")
    phases = ("broad", "narrow", "cut", "classify", "output")
    print("breakdown  " + "  ".join(f"{k} {rep.timings.get(k, 0.0):.3f}s" for k in phases))
    print(f"pairs considered {rep.pairs_considered:,}  rejected by boxes {rep.pairs_rejected_by_boxes:,} "
          f"({rejected:.5%}, {'PASS' if rejected > REJECT_GOAL else 'FAIL'} goal > {REJECT_GOAL:.0%})  "
          f"tested {rep.pairs_tested:,}  intersecting {rep.pairs_intersecting:,}")
    print(f"faces cut {rep.faces_cut:,}  cuts {rep.cuts:,}  patches {rep.patches:,}  status {rep.status} "
          f"closed {rep.closed}  volume vs manifold3d {vol_rel:.2e}  ({tri / ours / 1e3:.0f}k tri/s)")
    if profile:
        pr = cProfile.Profile()
        pr.enable()
        boolean_meshes([a, b], "union")
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(15)
        print(s.getvalue())
    return {"ours": ours, "theirs": theirs, "ratio": ratio, "rejected": rejected}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=158, help="sphere resolution (158: 99,856 triangles)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--no-corpus", action="store_true")
    args = ap.parse_args()
    out = [measure("two spheres", uv_sphere(1.0, (0, 0, 0), args.n), uv_sphere(1.0, (0.7, 0.3, 0.2), args.n),
                   args.repeat, args.profile)]
    if not args.no_corpus:
        for rel in CORPUS_PARTS:
            path = CORPUS / rel
            if not path.exists():
                print(f"\n== {rel}: skipped ({CORPUS} absent)")
                continue
            part = load(path)
            out.append(measure(f"corpus {rel} with an offset copy", part, moved_copy(part, 0.13, 7.0),
                               args.repeat, args.profile))
    return 0 if out[0]["ratio"] <= RATIO_GOAL and out[0]["rejected"] > REJECT_GOAL else 1


if __name__ == "__main__":
    sys.exit(main())
