"""No input reaches an internal error: fits with too few points, and random cracked and holed meshes.

Any exception inside a stage is a bug and ends as ``InternalError`` naming the stage (exit
status 3, job code ``internal_error``), never as bad input; these tests hold that no input
gets there."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.meshes import cracked_cube, cube, open_cylinder_cup, uv_sphere
from worker.repair.errors import InternalError, InvalidMeshError, RepairError
from worker.repair.holes.surface_fit import fit_surface
from worker.repair.params import RepairParams
from worker.repair.pipeline import repair_arrays
from worker.repair.report import InputReport
from worker.repair.stages import StageTimer


@pytest.mark.parametrize("n", [4, 5])
def test_fit_surface_fewer_points_than_parameters_is_no_error(n):
    # Levenberg–Marquardt refuses fewer residuals than parameters (cylinder 5, cone 6)
    t = np.linspace(0.0, 1.5, n)
    pts = np.column_stack([np.cos(t), np.sin(t), np.random.default_rng(0).random(n)]) * 10.0
    fit = fit_surface(pts, 1e-3)
    assert fit is None or fit.residual <= 1e-3


def test_repair_arrays_five_vertex_curved_hole_reaches_the_fit():
    # three of the six faces around a sphere vertex deleted: a non-planar loop of 5 points,
    # and with fair_hole_min_vertices=3 it reaches the curved fits (the lm ValueError before)
    v, f = uv_sphere(12, 6, radius=10.0)
    around = np.flatnonzero((f == 20).any(axis=1))
    assert len(around) == 6
    kept = np.delete(f, around[:3], axis=0)
    out = repair_arrays(v, kept, InputReport(format="test"), params=RepairParams(fair_hole_min_vertices=3))
    assert out.report.holes and out.report.verification.manifold3d_ok


def test_stage_timer_wraps_an_exception_as_internal_error_naming_the_stage():
    stages = StageTimer(None)
    with pytest.raises(InternalError, match="'holes'.*ValueError: boom") as info:
        with stages.stage("holes"):
            raise ValueError("boom")
    assert info.value.code == "internal_error" and info.value.exit_code == 3
    assert isinstance(info.value.__cause__, ValueError) and "holes" in stages.timings


def test_stage_timer_passes_input_errors_as_they_are():
    with pytest.raises(InvalidMeshError):
        with StageTimer(None).stage("read"):
            raise InvalidMeshError("not a mesh")


def test_cli_exits_3_on_an_internal_error(tmp_path, monkeypatch, capsys):
    from tests.meshes import cube_missing_face_stl
    from worker import cli

    path = tmp_path / "open.stl"
    path.write_bytes(cube_missing_face_stl())

    def broken(*args, **kwargs):
        raise ValueError("a bug")

    monkeypatch.setattr("worker.repair.holes.fill.fill_holes", broken)  # the pipeline imports it per repair
    assert cli.main(["repair", str(path), "-o", str(tmp_path / "out.stl"), "-q"]) == 3
    assert "internal_error" in capsys.readouterr().err


def _primitive(kind: int) -> tuple[np.ndarray, np.ndarray]:
    if kind == 0:
        return cube(10.0)
    if kind == 1:
        return uv_sphere(12, 6, radius=5.0)
    if kind == 2:
        return open_cylinder_cup(4.0, 8.0, 12)
    return cracked_cube(10.0, counts=(2, 3, 2, 3, 2, 3), gap=0.05)


def _rotation(angles: np.ndarray) -> np.ndarray:
    a, b, c = angles
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return rz @ ry @ rx


def _broken_mesh(kind: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A primitive with random faces deleted, jitter, split vertices, a tiny loose loop and a
    random rigid motion."""
    rng = np.random.default_rng(seed)
    v, f = _primitive(kind)
    v, f = v.copy(), f.copy()
    drop = rng.random(len(f)) < rng.uniform(0.0, 0.3)
    f = f[~drop] if (~drop).any() else f
    v = v + rng.normal(0.0, rng.choice([0.0, 1e-4, 0.02, 0.3]), size=v.shape)
    for _ in range(int(rng.integers(0, 3))):  # split a vertex: some of its faces get a copy
        x = int(f[rng.integers(len(f)), 0])
        at = np.flatnonzero((f == x).any(axis=1))
        some = at[rng.random(len(at)) < 0.5]
        v = np.vstack([v, v[x]])
        f[some] = np.where(f[some] == x, len(v) - 1, f[some])
    k = int(rng.integers(3, 13))  # a tiny loop of k points: an open fan, slightly bent
    phi = np.sort(rng.uniform(0, 2 * np.pi, k))
    rim = np.column_stack([np.cos(phi), np.sin(phi), rng.normal(0, 0.2, k)]) * rng.uniform(1e-3, 1.0)
    rim += rng.uniform(-5, 15, 3)
    centre = rim.mean(axis=0)
    base = len(v)
    v = np.vstack([v, rim, centre[None]])
    j = np.arange(k)
    f = np.vstack([f, np.column_stack([base + j, base + (j + 1) % k, np.full(k, base + k)])])
    motion = _rotation(rng.uniform(0, 2 * np.pi, 3))
    return v @ motion.T + rng.uniform(-100, 100, 3), f.astype(np.int64)


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.integers(0, 3), seed=st.integers(0, 2**31 - 1))
def test_repair_arrays_random_broken_meshes_never_raise_internal_errors(kind, seed):
    v, f = _broken_mesh(kind, seed)
    try:
        out = repair_arrays(v, f, InputReport(format="test"), params=RepairParams())
    except InvalidMeshError:
        return
    except RepairError as exc:  # an InternalError: a bug
        raise AssertionError(f"internal error on kind {kind} seed {seed}: {exc}") from exc
    assert out.report.status in ("repaired", "already_solid", "unverified", "refused")
