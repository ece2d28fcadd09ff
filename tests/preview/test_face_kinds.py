"""RepairOutcome.face_kind (worker/repair/pipeline.py): what made each face of the result, in
agreement with the report's counts — the provenance the preview and the overlay colour by."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.meshes import cracked_cube_stl, cube, cube_missing_face_stl, cube_stl, stl_bytes
from worker.repair.pipeline import repair_path
from worker.repair.report import FACE_KINDS


def _repair(tmp_path: Path, data: bytes):
    path = tmp_path / "in.stl"
    path.write_bytes(data)
    return repair_path(path, {"stl": tmp_path / "out.stl"})


def _counts(kinds: np.ndarray) -> dict[str, int]:
    return {name: int(n) for name, n in zip(FACE_KINDS, np.bincount(kinds, minlength=len(FACE_KINDS)), strict=True)}


@pytest.mark.parametrize("data", [cracked_cube_stl(), cube_missing_face_stl(), cube_stl()], ids=["cracked", "missing", "solid"])
def test_face_kind_counts_match_the_report(tmp_path: Path, data: bytes):
    run = _repair(tmp_path, data)
    out, report = run.outcome, run.outcome.report
    assert report.ok
    assert out.face_kind.shape == (len(out.faces),) and out.face_kind.dtype == np.int8
    counts = _counts(out.face_kind)
    assert counts["stitch"] == sum(m.triangles_added for m in report.matches)
    assert counts["hole"] == sum(h.triangles_added for h in report.holes)
    assert counts["flipped"] == report.topology.faces_flipped_for_consistency + report.selection.faces_flipped
    assert counts["intersection"] == 0


def test_face_kind_marks_faces_reversed_against_the_input(tmp_path: Path):
    v, f = cube()
    f = f.copy()
    f[3] = f[3][::-1]  # one face against its neighbours
    run = _repair(tmp_path, stl_bytes(v, f))
    kinds = run.outcome.face_kind
    assert _counts(kinds) == {"original": 11, "stitch": 0, "hole": 0, "flipped": 1, "intersection": 0, "solidify": 0}
    flipped = run.outcome.faces[kinds == FACE_KINDS.index("flipped")]
    corners = run.outcome.vertices[flipped[0]]
    np.testing.assert_allclose(np.sort(corners, axis=0), np.sort(v[f[3]], axis=0))


def test_face_kind_marks_a_shell_turned_outward(tmp_path: Path):
    v, f = cube()
    run = _repair(tmp_path, stl_bytes(v, f[:, ::-1]))  # inside out
    assert _counts(run.outcome.face_kind)["flipped"] == 12


def test_matches_say_where_they_were_stitched(tmp_path: Path):
    run = _repair(tmp_path, cracked_cube_stl())
    out = run.outcome
    stitch = out.vertices[out.faces[out.face_kind == FACE_KINDS.index("stitch")]].reshape(-1, 3)
    stitched = [m for m in out.report.matches if m.triangles_added]
    assert stitched
    for m in out.report.matches:
        if not m.triangles_added:
            assert m.centroid is None and m.bbox_min is None
            continue
        lo, hi, c = np.array(m.bbox_min), np.array(m.bbox_max), np.array(m.centroid)
        assert np.all(lo <= c) and np.all(c <= hi)
        assert np.all(hi - lo < 20.5)  # one crack of the 20 mm cube, not the whole part
    inside = np.zeros(len(stitch), bool)
    for m in stitched:  # every stitch triangle's corner lies in its match's box (float32 rounding aside)
        inside |= np.all((stitch >= np.array(m.bbox_min) - 1e-4) & (stitch <= np.array(m.bbox_max) + 1e-4), axis=1)
    assert inside.all()
