"""Corpus regressions: one test id per case, where ../shared/corpus exists (CI has it).

A handful of cases, one per kind of defect; the whole corpus is the benchmark's
(``python ../shared/bench/run_corpus.py``), not the test suite's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tests.repair.surface import point_surface_distance
from worker.repair.finish.verify import verify_solid
from worker.repair.io.formats import read_mesh
from worker.repair.pipeline import repair_file

CORPUS = Path(__file__).resolve().parents[2].parent / "shared" / "corpus"

pytestmark = pytest.mark.skipif(not CORPUS.is_dir(), reason="../shared/corpus not present")

# (case, faithful tolerance as a fraction of the input's diagonal)
SOLID_CASES = [
    ("synthetic/syn_s0_000_box", 0.001),
    ("synthetic/syn_s0_003_plate_holes", 0.001),
    ("synthetic/syn_s0_007_box_tjunction", 0.001),
    ("synthetic/syn_s0_013_sphere_perforated", 0.001),
    ("synthetic/syn_s0_021_sphere_perforated", 0.001),  # near-duplicate vertices, loose faces
    ("cad/wedge", 0.001),
    ("real/admesh_block_fillholes", 0.01),
    ("real/admesh_block_normals", 0.01),
    ("real/shared_edge_cubes", 0.01),
]


def _input_path(case: str) -> Path:
    d = CORPUS / case
    return d / "case.stl" if d.is_dir() else d.with_suffix(".stl")


def _surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    r1, r2 = rng.random((2, count))
    s = np.sqrt(r1)
    return (1 - s)[:, None] * a[pick] + (s * (1 - r2))[:, None] * b[pick] + (s * r2)[:, None] * c[pick]


@pytest.mark.corpus
@pytest.mark.parametrize(("case", "tolerance"), SOLID_CASES, ids=[c for c, _ in SOLID_CASES])
def test_repair_corpus_case_is_faithful_solid(case, tolerance, tmp_path):
    source = _input_path(case)
    out = tmp_path / "out.stl"
    report = repair_file(source, {"stl": out})
    assert report.ok, report.reason
    result = read_mesh(out)
    check = verify_solid(result.vertices, result.faces)
    assert check.manifold3d_ok and check.watertight and check.winding_consistent and check.outward, check.reasons
    inp = read_mesh(source)
    diag = inp.report.bbox_diagonal
    # every input vertex is still on the output surface (the repair keeps the input surface;
    # a zipped crack moves border vertices along it, onto the other side's)
    dist = point_surface_distance(inp.vertices, result.vertices, result.faces)
    assert dist.max() <= tolerance * diag
    truth = source.parent / "truth.stl"
    if truth.exists():
        t = read_mesh(truth)
        truth_check = verify_solid(t.vertices, t.faces)
        assert check.genus == truth_check.genus
        assert check.volume == pytest.approx(truth_check.volume, rel=0.02)
        # output surface samples lie near the truth's (a cheap one-sided Hausdorff bound)
        samples = _surface_samples(result.vertices, result.faces, 5000)
        truth_samples = _surface_samples(t.vertices, t.faces, 200_000, seed=1)
        assert cKDTree(truth_samples).query(samples)[0].max() <= 0.01 * diag


@pytest.mark.corpus
def test_repair_corpus_soup_is_refused(tmp_path):
    out = tmp_path / "out.stl"
    report = repair_file(CORPUS / "real" / "soup.stl", {"stl": out})
    assert report.status == "refused"
    assert report.reason
    assert not out.exists()
