"""The clean path's work done in threads (finish.manifold_ahead.SolidAhead, the topology's helpers) gives
the very arrays, bytes and report the serial code gives."""

import dataclasses

import numpy as np
import pytest

from tests import meshes
from worker.repair import background, detect, pipeline
from worker.repair.finish import manifold_ahead
from worker.repair.finish.manifold_ahead import SolidAhead
from worker.repair.geometry import six_volumes_and_areas
from worker.repair.io import stl
from worker.repair.io.stl import write_stl
from worker.repair.params import RepairParams
from worker.repair.topology import adjacency, analysis, cleanup
from worker.repair.topology.adjacency import edge_face_adjacency
from worker.repair.topology.analysis import analyze_topology


def _random_mesh(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A sphere with faces flipped, removed, repeated across shells and a pinch: every topology branch."""
    rng = np.random.default_rng(seed)
    v, f = meshes.uv_sphere(40, 20)
    f = f.copy()
    flip = rng.choice(len(f), 30, replace=False)
    f[flip] = f[flip][:, ::-1]
    f = np.delete(f, rng.choice(len(f), 5, replace=False), axis=0)
    v2 = v + np.array([20.0, 0.0, 0.0])
    f2 = f + len(v)
    f2[f2 == len(v) + int(f[0, 0])] = int(f[0, 0])  # the second copy pinched onto the first at one vertex
    return np.vstack([v, v2]), np.vstack([f, f2, rng.integers(0, len(v), (10, 3))])


def _serial(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(background, "THREADS", False)
    monkeypatch.setattr(adjacency, "PARALLEL_MIN_HALFEDGES", 1 << 62)
    monkeypatch.setattr(analysis, "PARALLEL_MIN_FACES", 1 << 62)
    monkeypatch.setattr(cleanup, "PARALLEL_MIN_FACES", 1 << 62)


def _threaded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(background, "THREADS", True)  # whatever the machine's load
    monkeypatch.setattr(adjacency, "PARALLEL_MIN_HALFEDGES", 0)
    monkeypatch.setattr(analysis, "PARALLEL_MIN_FACES", 0)
    monkeypatch.setattr(cleanup, "PARALLEL_MIN_FACES", 0)


def _arrays(obj: object) -> list:
    """Every field of a dataclass tree, arrays as bytes with their dtype and shape."""
    if dataclasses.is_dataclass(obj):
        return [_arrays(getattr(obj, fld.name)) for fld in dataclasses.fields(obj)]
    if isinstance(obj, np.ndarray):
        return [obj.dtype.str, obj.shape, obj.tobytes()]
    if isinstance(obj, list | tuple):
        return [_arrays(x) for x in obj]
    return [obj]


@pytest.mark.parametrize("seed", range(6))
def test_edge_sort_and_topology_threaded_are_the_serial_arrays(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = _random_mesh(seed)
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    _serial(monkeypatch)
    adj, topo = edge_face_adjacency(f), analyze_topology(v, f)
    _threaded(monkeypatch)
    assert _arrays(edge_face_adjacency(f)) == _arrays(adj)
    assert _arrays(analyze_topology(v, f)) == _arrays(topo)


@pytest.mark.parametrize("seed", range(4))
def test_the_edge_sort_started_in_cleanup_is_the_topologys(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = _random_mesh(seed)
    if seed % 2:  # nothing for cleanup to remove: the sort started beside the duplicate test is handed on
        f = f[:-10]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    _serial(monkeypatch)
    clean = cleanup.clean_soup(v, f)
    topo = analyze_topology(clean.vertices, clean.faces)
    _threaded(monkeypatch)
    ahead = cleanup.clean_soup(v, f, sort_edges=True)
    assert (ahead.adjacency is not None) == (len(ahead.faces) == len(f))
    assert _arrays(dataclasses.replace(ahead, adjacency=None)) == _arrays(clean)
    assert _arrays(analyze_topology(ahead.vertices, ahead.faces, ahead.adjacency)) == _arrays(topo)


def test_solid_ahead_gives_the_terms_of_its_mesh_only() -> None:
    v, f = meshes.uv_sphere(300, 150)  # 90k faces: several blocks in each quarter
    ahead = SolidAhead(v, f)
    six, area = six_volumes_and_areas(v, f)
    terms = ahead.terms(v.copy(), f.copy())
    assert terms is not None and np.array_equal(terms[0], six) and np.array_equal(terms[1], area)
    nudged = v.copy()
    nudged[7, 1] = np.nextafter(nudged[7, 1], np.inf)
    flipped = f.copy()
    flipped[3] = flipped[3, ::-1]
    assert ahead.terms(nudged, f) is None and ahead.terms(v, flipped) is None and ahead.terms(v, f[1:]) is None


def test_a_cancelled_solid_ahead_hands_out_nothing_made_half() -> None:
    v, f = meshes.uv_sphere(300, 150)
    ahead = SolidAhead(v, f)
    ahead.cancel()
    terms = ahead.terms(v, f)
    assert terms is None or np.array_equal(terms[0], six_volumes_and_areas(v, f)[0])


def test_records_filled_on_two_threads_are_the_serial_bytes(monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = meshes.uv_sphere(300, 150)
    f = np.vstack([f, [[0, 0, 1]]])  # a degenerate face: a zero normal
    monkeypatch.setattr(stl, "PARALLEL_MIN_FACES", 1 << 62)
    serial = stl.stl_records(v, f).tobytes()
    monkeypatch.setattr(stl, "PARALLEL_MIN_FACES", 0)
    monkeypatch.setattr(background, "THREADS", True)
    assert stl.stl_records(v, f).tobytes() == serial
    assert stl.stl_records(v, f[:5]).tobytes() == serial[: 5 * stl.RECORD_BYTES]


@pytest.mark.parametrize("case", ["clean", "inside_out", "holed", "two_shells"])
def test_the_pipeline_writes_and_reports_the_same_with_work_ahead(case: str, tmp_path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    v, f = meshes.uv_sphere(64, 32)
    if case == "inside_out":
        f = f[:, ::-1].copy()
    elif case == "holed":
        f = f[3:]
    elif case == "two_shells":
        v, f = np.vstack([v, v + 30.0]), np.vstack([f, f + len(v)])
    src = tmp_path / "in.stl"
    write_stl(src, v, f)
    monkeypatch.setattr(manifold_ahead, "AHEAD_MIN_FACES", 1)  # both aheads run on this small mesh

    def run(name: str) -> tuple[dict, bytes]:
        out = tmp_path / f"{name}.stl"
        report = pipeline.repair_file(src, {"stl": out}, params=RepairParams())
        # manifold3d's scope on a mesh this small is a race of its watcher (test_manifold_ahead.py leaves it out too)
        return report.model_dump(exclude={"timings": True, "table1": True, "intersections": {"timings"},
                                          "verification": {"manifold3d_scope"}}), out.read_bytes()

    _threaded(monkeypatch)
    monkeypatch.setattr(stl, "PARALLEL_MIN_FACES", 0)
    started: list[SolidAhead | None] = []
    real = detect.start_solid_ahead

    def spy(vertices: np.ndarray, faces: np.ndarray) -> SolidAhead | None:
        started.append(real(vertices, faces))
        return started[-1]

    monkeypatch.setattr(detect, "start_solid_ahead", spy)
    ahead = run("ahead")
    assert len(started) == 1
    _serial(monkeypatch)
    monkeypatch.setattr(stl, "PARALLEL_MIN_FACES", 1 << 62)
    monkeypatch.setattr(detect, "start_solid_ahead", lambda *a: None)
    serial = run("serial")
    assert ahead == serial
    assert ahead[0]["verification"]["manifold3d_ok"]
    assert ahead[0]["topology"]["clean_solid"] == (case == "clean")
