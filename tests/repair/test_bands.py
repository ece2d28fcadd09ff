"""Two loops left by a dropped curved CAD face that bounds a band (issue 11 item 3): a chamfer's
cone beside a hole's wall, a cylinder wall beside a plane; closed as one band on the surface
the loops give, not as two discs. Every solid is built here from primitives, face by face."""

from __future__ import annotations

import numpy as np
import pytest

from tests.repair.crossings import crossing_pairs
from tests.repair.test_holes import assert_closed_consistent, border_loops, revolved_solid, volume
from tests.repair.test_multiface import _band, assert_rebuilt, genus_and_shells
from worker.repair.holes.fill import fill_holes


def _circle(radius: float, n: int) -> np.ndarray:
    phi = 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(phi), np.sin(phi)])


def _square(m: int) -> np.ndarray:
    """The square [-6, 6]², anticlockwise from (6, 0), each side in m steps."""
    t = np.linspace(-6.0, 6.0, m + 1)[:-1]
    square = np.concatenate([np.column_stack([-t, np.full(m, 6.0)]), np.column_stack([np.full(m, -6.0), -t]),
                             np.column_stack([t, np.full(m, -6.0)]), np.column_stack([np.full(m, 6.0), t])])
    return np.roll(square, -(3 * m + m // 2), axis=0)


def ring_solid(rings: list[tuple[np.ndarray, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closed solid swept by joining consecutive rings (xy (k, 2), z) of its profile, the
    last back to the first, each pair by ``_band``. Returns (v, f, label (f,): the band each
    face belongs to, band i between rings i and i + 1)."""
    v = np.concatenate([np.column_stack([xy, np.full(len(xy), z)]) for xy, z in rings])
    start = np.cumsum([0] + [len(xy) for xy, _ in rings])
    n = len(rings)
    faces = [_band(start[k], len(rings[k][0]), start[(k + 1) % n], len(rings[(k + 1) % n][0]), v) for k in range(n)]
    label = np.concatenate([np.full(len(b), k) for k, b in enumerate(faces)])
    f = np.concatenate(faces)
    return v, (f if volume(v, f) > 0 else f[:, ::-1]), label


def chamfered_plate(n_wall: int, n_rim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 12 × 12 × 4 plate with a through-hole of radius 2 whose bottom rim is chamfered 45° to
    radius 3.5 (a cone from z = 0 to 1.5), each face meshed with its own chord counts, the hole's
    wall in three rows. Returns (v, f, mask of the cone's faces)."""
    wall = _circle(2.0, n_wall)
    rings = [(_square(4), 0.0), (_square(4), 4.0), (wall, 4.0), (wall, 3.0), (wall, 2.0), (wall, 1.5),
             (_circle(3.5, n_rim), 0.0)]
    v, f, label = ring_solid(rings)
    return v, f, label == 5


def chamfered_plate_distance(p: np.ndarray) -> np.ndarray:
    """(k,) distance of points (k, 3) near the hole to the true chamfered hole's surface (its
    wall r = 2 above z = 1.5, its cone r = 2 + (1.5 - z) below)."""
    r, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
    cone = np.abs(r - (3.5 - z)) / np.sqrt(2.0)
    return np.where(z >= 1.5, np.abs(r - 2.0), cone)


@pytest.mark.parametrize("n_wall, n_rim", [(16, 24), (24, 20)])
def test_dropped_chamfer_beside_a_hole_wall_is_closed_as_a_cone_band(n_wall, n_rim):
    # the chamfer's cone dropped: its rims are a circle on the plate's bottom and one at the foot
    # of the hole's wall, which runs on beyond it (a curved surface around the rim, but away
    # from the band); a disc on each would close the through-hole (genus 1 → 0)
    v, f, cone = chamfered_plate(n_wall, n_rim)
    assert_closed_consistent(f) and genus_and_shells(f) == (1, 1)
    kept = f[~cone]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == sorted([n_wall, n_rim])

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    assert [rep.method for rep in r.reports] == ["dp_refined_cone"] * 2
    sag = 3.5 * (1 - np.cos(np.pi / min(n_wall, n_rim)))
    assert_rebuilt(r, v, f, len(kept), sag=sag, genus=1)
    new = r.vertices[len(v):]
    assert len(new) and chamfered_plate_distance(new).max() < 1e-9
    true_volume = 12.0 * 12.0 * 4.0 - np.pi * 4.0 * 4.0 - np.pi * 1.5 / 3 * (3.5**2 + 3.5 * 2 + 2**2 - 3 * 4.0)
    assert volume(r.vertices, r.faces) == pytest.approx(true_volume, rel=2e-2)


def _dented_capped_cylinder(dent: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A capped cylinder (radius 6, height 12, 24 around, face by face: the lateral face in three
    rows) with one vertex of its bottom rim drawn in towards the axis by ``dent`` of the radius,
    as a small face dropped with the wall leaves its corner on the loop (the sliver a boss
    overhangs a block's side by). Returns (v, f, mask of the lateral faces)."""
    v, f = revolved_solid(np.full(4, 6.0), np.linspace(0.0, 12.0, 4), 24)
    v[0, :2] *= 1.0 - dent
    return v, f, ~(f >= len(v) - 2).any(axis=1)


def test_dropped_wall_with_a_stray_rim_vertex_is_still_a_band():
    # one bottom rim vertex 0.18 off the cylinder: no cylinder passes within the fit tolerance of
    # both loops, but one passes through all their other vertices, and that one stays near it
    v, f, lateral = _dented_capped_cylinder(0.03)
    kept = f[~lateral]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == [24, 24]

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    first, second = r.reports
    assert first.method == second.method == "dp_refined_cylinder"
    assert "1 loop vertices left off it" in first.note
    assert_closed_consistent(r.faces)
    assert genus_and_shells(r.faces) == (0, 1) and len(crossing_pairs(r.vertices, r.faces)) == 0
    new = r.vertices[len(v):]
    assert len(new) and np.abs(np.hypot(new[:, 0], new[:, 1]) - 6.0).max() < 1e-9
    added = r.faces[len(kept):]
    off = np.abs(np.hypot(*r.vertices[added].mean(axis=1)[:, :2].T) - 6.0)
    by_dent = (added == 0).any(axis=1)  # the faces at the stray vertex lean towards it
    assert off[~by_dent].max() < 6.0 * (1 - np.cos(np.pi / 12)) and off[by_dent].max() < 0.18
    assert volume(r.vertices, r.faces) == pytest.approx(np.pi * 36.0 * 12.0, rel=1e-2)


def test_dropped_wall_with_a_rim_vertex_far_off_it_gets_no_band():
    # a vertex a fifth of the radius in: not a band's rim within what a dropped sliver leaves
    v, f, lateral = _dented_capped_cylinder(0.2)
    kept = f[~lateral]

    r = fill_holes(v, kept, border_loops(kept), fair_min_vertices=12)

    assert not any(rep.method.startswith("dp_refined_c") for rep in r.reports)


def filleted_hole_plate(wall_foot: float, n_hole: int, n_fillet: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A 12 × 12 × 4 plate with a hole whose wall runs from radius 2 at z = 2.5 down to
    ``wall_foot`` at z = 0 (a cylinder, or a cone narrowing downwards), rounded into the top by
    the arc tangent to the wall at its top and to the plane (a fillet), each face with its own
    chord counts. Returns (v, f, mask of the top plane's and the fillet's faces, the radius
    where the fillet meets the top)."""
    rise = np.arctan2(2.5, 2.0 - wall_foot)  # the wall's direction at its top, above the outward radial
    radius = 1.5 / (1 - np.cos(rise))
    phi = np.linspace(0.0, rise, 7)  # the arc from the top plane (φ = 0) down to the wall (φ = rise)
    arc_r, arc_z = 2.0 + radius * (np.sin(rise) - np.sin(phi)), 2.5 + radius * (np.cos(phi) - np.cos(rise))
    rings = [(_square(4), 0.0), (_square(4), 4.0)]
    rings += [(_circle(r, n_fillet), z) for r, z in zip(arc_r[:-1], arc_z[:-1], strict=True)]
    rings += [(_circle(r, n_hole), z) for r, z in zip(np.linspace(2.0, wall_foot, 4), np.linspace(2.5, 0.0, 4), strict=True)]
    v, f, label = ring_solid(rings)
    return v, f, (label >= 1) & (label <= 7), float(arc_r[0])


@pytest.mark.parametrize("wall_foot", [2.0, 1.5])
def test_dropped_plane_and_fillet_into_a_hole_are_rebuilt_round(wall_foot):
    # the top plane and the fillet rounding it into the hole dropped: the plate's outer top edge
    # and the wall's top circle, 1.5 below the plane, are left; discs over both would close the
    # hole (genus 1 → 0). The wall's direction at its rim and the plane give the fillet's arc
    v, f, dropped, meets = filleted_hole_plate(wall_foot, 16, 20)
    assert_closed_consistent(f) and genus_and_shells(f) == (1, 1)
    kept = f[~dropped]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == [16, 16]

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    outer, inner = sorted(r.reports, key=lambda rep: -rep.triangles_added)
    assert outer.method == inner.method == "dp_refined_faces"
    assert "blend down to an inner circle" in outer.note and inner.triangles_added == 0
    assert_rebuilt(r, v, f, len(kept), sag=meets * (1 - np.cos(np.pi / 16)), genus=1)
    new = r.vertices[len(v):]
    top = new[np.abs(new[:, 2] - 4.0) < 1e-9]
    assert np.hypot(top[:, 0], top[:, 1]).min() == pytest.approx(meets, rel=1e-6)  # the fillet's edge
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=5e-3)


def rounded_disc(n_wall: int, n_hole: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A disc of radius 5 and height 4 with a through-hole of radius 1.5, its top outer edge
    rounded by a fillet of radius 1 (a quarter torus from the wall at z = 3 to the top at radius
    4), each face with its own chord counts. Returns (v, f, mask of the top's and the fillet's faces)."""
    phi = np.linspace(0.0, np.pi / 2, 6)
    arc = [(4.0 + np.cos(p), 3.0 + np.sin(p)) for p in phi]  # from the wall's top to the plane
    rings = [(_circle(5.0, n_wall), z) for z in (0.0, 1.5)]
    rings += [(_circle(r, 28), z) for r, z in arc] + [(_circle(1.5, n_hole), z) for z in (4.0, 2.5, 1.0, 0.0)]
    rings[2] = (_circle(5.0, n_wall), 3.0)  # the fillet's first row is the wall's top circle
    v, f, label = ring_solid(rings)
    return v, f, (label >= 2) & (label <= 7)


def rounded_disc_distance(p: np.ndarray) -> np.ndarray:
    """(k,) distance of points (k, 3) on the dropped faces to the true fillet and top."""
    r, z = np.hypot(p[:, 0], p[:, 1]), p[:, 2]
    fillet = np.abs(np.hypot(r - 4.0, z - 3.0) - 1.0)
    return np.where(r <= 4.0, np.abs(z - 4.0), fillet)


def test_dropped_top_and_its_rounded_outer_edge_are_rebuilt_round():
    # the top (around the hole) and the fillet rounding its outer edge dropped: the hole's rim on
    # the top's plane is left inside the wall's top circle, 1 below it; a flat disc on the wall's
    # circle would cut the part's top off at z = 3. The wall's direction at its rim and the plane
    # give the fillet's arc, turning in from the circle
    v, f, dropped = rounded_disc(24, 16)
    assert_closed_consistent(f) and genus_and_shells(f) == (1, 1)
    kept = f[~dropped]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == [16, 24]

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    assert [rep.method for rep in r.reports] == ["dp_refined_faces"] * 2
    assert all("blend out and down to an outer circle" in rep.note for rep in r.reports)
    new = r.vertices[len(v):]
    assert len(new) and rounded_disc_distance(new).max() < 1e-9
    assert new[:, 2].max() == pytest.approx(4.0, abs=1e-12)
    # beyond the chords of the truth's and the patch's tessellations of the fillet, no deviation
    chords = [rounded_disc_distance(p[t].mean(axis=1)).max() for p, t in ((v, f[dropped]), (r.vertices, r.faces[len(kept):]))]
    assert_rebuilt(r, v, f, len(kept), sag=float(sum(chords)), genus=1)
    assert volume(r.vertices, r.faces) == pytest.approx(volume(v, f), rel=1e-2)  # the blend: 2 rows down the arc, the truth 5


def test_dropped_plane_with_another_loop_inside_gets_no_blend():
    # a second hole's rim on the dropped top: some other face was dropped there too, and the
    # planar fill of the top with its inner loops takes them, not a blend
    v, f, dropped, _ = filleted_hole_plate(2.0, 16, 20)
    kept = f[~dropped]
    loops = border_loops(kept)
    extra = len(v) + np.arange(12)
    phi = 2 * np.pi * np.arange(12) / 12
    v = np.concatenate([v, np.column_stack([4.5 + 0.5 * np.cos(phi), 4.5 - 0.5 * np.sin(phi), np.full(12, 4.0)])])

    from worker.repair.holes.blend import blend_candidates

    assert blend_candidates(v, [*loops, extra], np.zeros(3, bool), 6) == []
    assert len(blend_candidates(v, loops, np.zeros(2, bool), 6)) == 1


def test_small_opposite_holes_in_a_big_sphere_are_capped_not_tunnelled():
    # two holes of radius 0.6 at the poles of a sphere of radius 15, their first ring of faces
    # 1° on: the sphere around each rim rises 0.013 towards the other one, little beside the
    # band's 30 but far past the rim's fit tolerance — it runs on into the band, no rim of one
    theta = np.radians(np.concatenate([[2.3, 3.3], np.linspace(8.0, 172.0, 24), [176.7, 177.7]]))
    v, f = revolved_solid(15.0 * np.sin(theta), -15.0 * np.cos(theta), 96)
    kept = f[~(f >= len(v) - 2).any(axis=1)]
    loops = border_loops(kept)
    assert sorted(len(lp) for lp in loops) == [96, 96]

    r = fill_holes(v, kept, loops, fair_min_vertices=12)

    assert not any(rep.method in ("dp_refined_cylinder", "dp_refined_cone") for rep in r.reports)
    assert_closed_consistent(r.faces)
    assert genus_and_shells(r.faces) == (0, 1)


def test_band_fit_leaves_out_stray_vertices_only_when_the_rest_is_a_circle():
    from worker.repair.holes.band_fit import band_surface
    from worker.repair.holes.loops import fit_tolerance

    phi = 2 * np.pi * np.arange(40) / 40
    rim = [np.column_stack([6.0 * np.cos(phi), 6.0 * np.sin(phi), np.full(40, z)]) for z in (0.0, 10.0)]
    tol = fit_tolerance(np.concatenate(rim))
    stray = [rim[0].copy(), rim[1]]
    stray[0][7, :2] *= 0.97
    fit, distance = band_surface(*stray, tol)
    assert fit.kind == "cylinder" and fit.radius == pytest.approx(6.0) and (distance > tol).sum() == 1
    # a loop that is a circle only loosely (a few vertices a few tolerances off, as a crack's
    # stitching leaves them; the small holes of a sphere): nothing clearly off it to leave out
    loose = [rim[0].copy(), rim[1]]
    loose[0][[3, 4, 20, 31], :2] *= 1.0 + 5.0 * tol / 6.0
    assert band_surface(*loose, tol) is None
