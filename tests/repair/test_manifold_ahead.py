"""finish.manifold_ahead: manifold3d's verdict computed ahead is used only for the mesh it judged."""

import numpy as np
import pytest

from tests import meshes
from worker.repair import pipeline
from worker.repair.finish import manifold_ahead
from worker.repair.finish.manifold_ahead import ManifoldAhead
from worker.repair.finish.verify import to_float32, verify_welded
from worker.repair.params import RepairParams
from worker.repair.report import InputReport, VerifyReport


def _sphere() -> tuple[np.ndarray, np.ndarray]:
    v, f = meshes.uv_sphere(64, 32)
    return to_float32(v), f


def _without_scope(report: VerifyReport) -> dict:
    return report.model_dump(exclude={"manifold3d_scope"})


def test_the_verdict_on_the_same_mesh_is_manifold3ds() -> None:
    v, f = _sphere()
    ahead = ManifoldAhead(v, f)
    assert ahead.accepts(v.copy(), f.copy())
    assert _without_scope(verify_welded(v, f, ahead=ManifoldAhead(v, f))) == _without_scope(verify_welded(v, f))


def test_a_large_clean_mesh_is_stopped_after_the_manifold_check() -> None:
    v, f = meshes.uv_sphere(400, 200)  # 160k faces: the phases after the check take tens of ms
    v = to_float32(v)
    ahead = ManifoldAhead(v, f)
    report = verify_welded(v, f, ahead=ahead)
    assert report.manifold3d_ok and report.manifold3d_status == "no_error"
    assert report.manifold3d_scope == "manifold_check"
    assert verify_welded(v, f).manifold3d_scope == "ingest"


@pytest.mark.parametrize("defect", ["flipped_face", "hole", "repeated_index", "index_out_of_range"])
def test_manifold3d_decides_in_its_first_phase(defect: str) -> None:
    """What the early stop rests on: an ingest manifold3d rejects never counts its first phase done."""
    import manifold3d as m3d

    v, f = meshes.uv_sphere(400, 200)
    f = f.copy()
    if defect == "flipped_face":
        f[10] = f[10, ::-1]
    elif defect == "hole":
        f = f[1:]
    elif defect == "repeated_index":
        f[10, 2] = f[10, 0]  # manifold3d drops the face: a hole
    else:
        f[10, 2] = len(v)
    context = m3d.ExecutionContext()
    mesh = m3d.Mesh(vert_properties=np.ascontiguousarray(v, dtype=np.float32),
                    tri_verts=np.ascontiguousarray(f, dtype=np.uint32))
    with pytest.raises(m3d.ManifoldError):
        context.from_mesh(mesh)
    assert context.progress() == 0.0
    ahead = ManifoldAhead(v, f)
    assert not ahead.accepts(to_float32(v), f) and ahead.scope == "ingest"


def test_another_mesh_is_judged_again() -> None:
    v, f = _sphere()
    ahead = ManifoldAhead(v, f)
    moved = v.copy()
    moved[0, 0] = np.nextafter(np.float32(moved[0, 0]), np.float32(np.inf), dtype=np.float32)
    assert not ahead.accepts(moved, f)
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]  # one face against its neighbours: manifold3d rejects it
    ahead = ManifoldAhead(v, f)
    report = verify_welded(v, flipped, ahead=ahead)
    assert not report.manifold3d_ok
    assert _without_scope(report) == _without_scope(verify_welded(v, flipped))


def test_a_rejected_mesh_is_never_accepted() -> None:
    v, f = _sphere()
    open_f = f[1:]  # a hole: manifold3d says not manifold
    ahead = ManifoldAhead(v, open_f)
    assert not ahead.accepts(v, open_f)
    report = verify_welded(v, open_f, ahead=ManifoldAhead(v, open_f))
    assert report == verify_welded(v, open_f) and report.manifold3d_scope == "ingest"


def test_cancel_stops_and_joins() -> None:
    v, f = _sphere()
    ahead = ManifoldAhead(v, f)
    ahead.cancel()
    assert not ahead._thread.is_alive() and not ahead._watcher.is_alive()


@pytest.mark.parametrize("case", ["clean", "inside_out", "holed"])
def test_the_pipeline_reports_the_same_with_the_verdict_ahead(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = _sphere()
    if case == "inside_out":  # closed, consistent, but the shell is turned outward only by the shells stage
        f = f[:, ::-1].copy()
    elif case == "holed":
        f = f[3:]

    def run():
        out = pipeline.repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
        return out.report.model_dump(exclude={"timings": True, "table1": True, "intersections": {"timings"},
                                              "verification": {"manifold3d_scope"}}), out.vertices, out.faces

    without = run()
    monkeypatch.setattr(manifold_ahead, "AHEAD_MIN_FACES", 1)
    started: list[ManifoldAhead] = []
    real = manifold_ahead.ManifoldAhead

    def spy(*args):
        started.append(real(*args))
        return started[-1]

    monkeypatch.setattr(manifold_ahead, "ManifoldAhead", spy)
    ahead = run()
    assert ahead[0] == without[0]
    assert np.array_equal(ahead[1], without[1]) and np.array_equal(ahead[2], without[2])
    assert ahead[0]["verification"]["manifold3d_ok"]
    assert len(started) == 1  # after cleanup; where topology found a border, cancelled then
    if case == "holed":  # cancelled when topology found the border, left to end on its own
        assert started[0]._context.cancelled()
        started[0]._join()
    assert not any(job._thread.is_alive() or job._watcher.is_alive() for job in started)  # joined
