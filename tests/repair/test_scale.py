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
