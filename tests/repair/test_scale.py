import numpy as np
import pytest

from worker.repair.match.scale import resolve_lengths, size_scale
from worker.repair.params import RepairParams
from worker.repair.tolerances import MAX_BORDER_POINTS


@pytest.mark.parametrize(("extent", "scale"), [(1.0, 0.5), (2.0, 1.0), (100.0, 1.0), (200.0, 1.0), (2000.0, 10.0)])
def test_size_scale_is_one_inside_paper_range(extent, scale):
    assert size_scale(extent) == pytest.approx(scale)


def test_resolve_lengths_defaults_inside_range_are_paper_values():
    r = resolve_lengths(RepairParams(), np.array([50.0, 20.0, 10.0]), border_length=100.0)
    assert r.discretization == pytest.approx(0.1)
    assert r.parameters["discretization"].source == "default"
    assert r.parameters["min_votes"].value == 10


def test_resolve_lengths_scales_huge_part_and_says_so():
    r = resolve_lengths(RepairParams(), np.array([5000.0, 10.0, 10.0]), border_length=100.0)
    assert r.discretization == pytest.approx(2.5)
    assert r.parameters["discretization"].source == "scaled"
    assert "outside 2–200 mm" in (r.parameters["discretization"].note or "")


def test_resolve_lengths_keeps_user_value():
    r = resolve_lengths(RepairParams(discretization=0.3), np.array([5000.0, 1, 1]), border_length=1.0)
    assert r.discretization == 0.3
    assert r.parameters["discretization"].source == "user"


def test_resolve_lengths_caps_border_points():
    r = resolve_lengths(RepairParams(), np.array([100.0, 1, 1]), border_length=1e6)
    assert 1e6 / r.discretization <= MAX_BORDER_POINTS + 1
    assert r.parameters["discretization"].source == "scaled"


def test_resolve_lengths_no_coarser_than_the_borders():
    # a 176 mm part written in inches: 6.9 units, inside 2–200, its border edges 0.02 units long
    r = resolve_lengths(RepairParams(), np.array([6.9, 4.0, 1.0]), border_length=20.0, border_edge=0.02)
    assert r.discretization == pytest.approx(0.002)  # ten footprints per typical border edge
    assert r.score_offset == pytest.approx(0.002)  # the offset scales with s (the paper's 0.1 mm = s)
    assert r.scale == pytest.approx(0.02)
    for name in ("discretization", "score_offset_mm"):
        assert r.parameters[name].source == "scaled"
        assert "typical border edge" in (r.parameters[name].note or "")


@pytest.mark.parametrize("unit", [1 / 25.4, 1e-3])
def test_resolve_lengths_scale_with_the_part_where_the_borders_bind(unit):
    mm = resolve_lengths(RepairParams(), np.array([27.0, 20.0, 5.0]), border_length=500.0, border_edge=0.15)
    other = resolve_lengths(RepairParams(), np.array([27.0, 20.0, 5.0]) * unit, border_length=500.0 * unit,
                            border_edge=0.15 * unit)
    assert other.discretization == pytest.approx(mm.discretization * unit, rel=1e-12)
    assert other.score_offset == pytest.approx(mm.score_offset * unit, rel=1e-12)


def test_resolve_lengths_binds_below_two_footprints_per_edge():
    r = resolve_lengths(RepairParams(), np.array([50.0, 20.0, 10.0]), border_length=100.0, border_edge=0.19)
    assert r.discretization == pytest.approx(0.019)


@pytest.mark.parametrize("edge", [0.2, 0.5, 5.0, 0.0])
def test_resolve_lengths_keeps_paper_values_where_the_borders_are_coarse(edge):
    # typical border edge at least 2 s (or no border): the paper's millimetre defaults, untouched
    r = resolve_lengths(RepairParams(), np.array([50.0, 20.0, 10.0]), border_length=100.0, border_edge=edge)
    assert r.discretization == 0.1 and r.score_offset == 0.1 and r.scale == 1.0
    assert r.parameters["discretization"].source == "default"
