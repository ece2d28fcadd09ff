"""A dropped torus face between two coaxial circles (issue 11 item 3): a groove cut into a plate's
top by a torus centred in its plane, crossed by a second groove, its face dropped. The loops are
the groove's rim on the plane and the circle where it met the other groove; the cone through
them cuts across the groove. Every solid is built here from primitives, ring by ring."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.test_bands import _circle, _square, ring_solid
from tests.repair.test_holes import assert_closed_consistent, border_loops, volume
from tests.repair.test_multiface import assert_rebuilt, genus_and_shells
from worker.repair.holes.fill import fill_holes

TOP = 4.0
GROOVE = (2.5, 1.2)  # the dropped groove's centre circle radius and profile radius, centred at z = TOP
OTHER = (3.3, 0.7)  # the groove that crosses it, its outer wall beyond the dropped one's


def _arc(centre: float, radius: float, phi: np.ndarray) -> list[tuple[float, float]]:
    return [(centre + radius * np.cos(p), TOP + radius * np.sin(p)) for p in phi]


def _meeting() -> tuple[float, float]:
    """Where the two grooves' profile circles cross, below the top."""
    (a, r), (b, s) = GROOVE, OTHER
    rho = (r * r - s * s + b * b - a * a) / (2 * (b - a))
    return rho, TOP - float(np.sqrt(r * r - (rho - a) ** 2))


def grooved_plate(chamfer: bool, n_groove: int, n_other: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 12 × 12 × 4 plate with a through-hole of radius 0.8 and two grooves round it in its top
    (``GROOVE`` and ``OTHER``, their profile circles centred in the top plane), each face meshed
    with its own chord count. With ``chamfer`` the dropped face is instead a 45° chamfer where
    the outer groove meets the top (the groove's outer half kept below it). Returns (v, f, mask
    of the dropped face's faces)."""
    rho_m, z_m = _meeting()
    phi_m = float(np.arctan2(z_m - TOP, rho_m - GROOVE[0]))
    phi_o = float(np.arctan2(z_m - TOP, rho_m - OTHER[0]))
    if chamfer:
        lip = -np.pi / 6  # where the chamfer leaves the outer groove
        outer = [(OTHER[0] + OTHER[1] + 0.2, TOP)] + _arc(*OTHER, np.linspace(lip, phi_o, 4))
        groove = _arc(*GROOVE, np.linspace(phi_m, -np.pi, 7))[1:]
        drop = (0, 1)  # the chamfer: from the top's rim to the lip
    else:
        outer = _arc(*OTHER, np.linspace(0.0, phi_o, 4))
        groove = _arc(*GROOVE, np.linspace(phi_m, -np.pi, 7))[1:]
        drop = (len(outer) - 1, len(outer) - 1 + len(groove))  # the groove: from the meeting to its rim
    profile = outer + groove + [(0.8, TOP), (0.8, 0.0)]
    counts = [n_other] * len(outer) + [n_groove] * len(groove) + [12, 12]
    rings = [(_square(4), 0.0), (_square(4), TOP)]
    rings += [(_circle(r, n), z) for (r, z), n in zip(profile, counts, strict=True)]
    v, f, label = ring_solid(rings)
    return v, f, (label >= 2 + drop[0]) & (label < 2 + drop[1])


def groove_distance(p: np.ndarray) -> np.ndarray:
    """(k,) distance of points (k, 3) to the dropped groove's torus."""
    r, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
    return np.abs(np.hypot(r - GROOVE[0], z - TOP) - GROOVE[1])


@pytest.mark.parametrize("n_groove, n_other", [(24, 32), (32, 20)])
def test_dropped_groove_crossed_by_another_is_rebuilt_on_its_torus(n_groove, n_other):
    v, f, dropped = grooved_plate(False, n_groove, n_other)
    assert_closed_consistent(f) and genus_and_shells(f) == (1, 1)
    kept = f[~dropped]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == sorted([n_groove, n_other])

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    assert [rep.method for rep in r.reports] == ["dp_refined_faces"] * 2
    assert all("band of a torus" in rep.note for rep in r.reports)
    new = r.vertices[len(v):]
    assert len(new) and groove_distance(new).max() < 1e-9
    assert new[:, 2].min() < TOP - 0.99 * GROOVE[1]  # down to the groove's bottom, not across it
    # beyond the chords of the truth's and the patch's tessellations of the torus, no deviation
    chords = [groove_distance(p[t].mean(axis=1)).max() for p, t in ((v, f[dropped]), (r.vertices, r.faces[len(kept):]))]
    sag = float(sum(chords))
    assert_rebuilt(r, v, f, len(kept), sag=sag, genus=1)
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=2e-3)


def test_dropped_chamfer_into_a_groove_stays_a_cone():
    # the plane and the outer groove beside the chamfer's loops, continued across them, meet (the
    # edge the chamfer replaced): a blend of the two, the cone through its circles, not a groove
    v, f, dropped = grooved_plate(True, 24, 32)
    assert_closed_consistent(f) and genus_and_shells(f) == (1, 1)
    kept = f[~dropped]
    loops = border_loops(kept)
    assert len(loops) == 2

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    assert [rep.method for rep in r.reports] == ["dp_refined_cone"] * 2
    assert_closed_consistent(r.faces)
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=2e-3)
