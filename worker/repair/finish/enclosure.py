"""Whether the input encloses the points of a removed piece, for the union check (finish/union.py).

The repaired mesh is closed, so just off it its winding number is an integer: the fast winding
number (intersections/winding.py, a far-field expansion) rounded gives it, and it is evaluated
exactly by solid angles where it lies farther than ROUNDING_SLACK from an integer (a point on a
face to round-off, or an expansion less accurate than it should be). The faces the repair made
(stitches and hole fills, a few hundred) are summed exactly, so every decision against a
threshold is taken on exact values less the integer of the closed mesh.
"""

from __future__ import annotations

import numpy as np

from worker.repair.report import FACE_KINDS

_INPUT_KINDS = (FACE_KINDS.index("original"), FACE_KINDS.index("flipped"))
_HOLE = FACE_KINDS.index("hole")
# |winding number of the input's own faces| that counts as enclosed (1 inside another body).
ENCLOSED = 0.999
# The hole fills' (and the stitches') share of the view from a point inside another part of the
# repaired solid at most, for the input to enclose it: bench/README.md, "Union check: one decision
# per removed piece".
OPENING_SHARE = 0.01
# A rounded fast winding number of the closed mesh farther than this from its integer is evaluated
# exactly (the expansion's error is far below it: bench/README.md, branch lnl2).
ROUNDING_SLACK = 0.1
# The far-field distance (in cluster radii) of that fast winding number: rounded, it needs far less
# accuracy than the engine's classification (1.5 and 2 give the same decisions on chair_soup,
# lnl3d_d5_bed and sovol_sv06_bed; sovol's test 10 -> 7 s of CPU: bench/README.md, branch idler2).
ROUNDED_FAR_FACTOR = 1.5
# Point-face evaluations (solid angles or expansions) of the fast winding number per point, about:
# the estimate of its work (finish/union.py, SHEET_WORK).
FAST_POINT_WORK = 1_500


def enclosure_work(n_points: int, faces: int, made: int) -> int:
    """Estimated point-face evaluations for n_points distinct stepped points: the made faces exactly,
    the closed mesh by the fast winding number (at most its face count per point)."""
    return n_points * (made + min(faces, FAST_POINT_WORK))


def stepped_points(points: np.ndarray, directions: list[np.ndarray], step: float) -> tuple[np.ndarray, np.ndarray]:
    """The points (p, 3) stepped to both sides along each direction (each (p, 3)), each distinct one
    once (corners shared by pieces): (s, 3), and the index (2 * len(directions) * p,) of each in it,
    direction by direction, the + side then the - side."""
    stepped = np.stack([points + sign * step * d for d in directions for sign in (1.0, -1.0)])
    distinct, again = np.unique(stepped.reshape(-1, 3), axis=0, return_inverse=True)
    return distinct, again.ravel()


def closed_winding_numbers(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(p,) winding number of the closed triangles tri (t, 3, 3) at points (p, 3) off their surface:
    the fast one rounded, exact (solid angles) where it is not within ROUNDING_SLACK of an integer."""
    from worker.repair.intersections.geometry import winding_numbers
    from worker.repair.intersections.winding import fast_winding_numbers

    fast = fast_winding_numbers(points, tri, far_factor=ROUNDED_FAR_FACTOR)[:, 0]
    w = np.rint(fast)
    unsure = np.flatnonzero(np.abs(fast - w) > ROUNDING_SLACK)
    w[unsure] = winding_numbers(points[unsure], tri)
    return w


def enclosure_windings(points: np.ndarray, directions: list[np.ndarray], vertices: np.ndarray, faces: np.ndarray,
                       face_kind: np.ndarray, step: float, double_sided: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Winding numbers (directions, p) averaged over the two sides of each point (p, 3) stepped
    ``step`` along each direction: of every face ("all"), the stitches ("stitch"), the hole fills
    ("fill") and the input faces in double_sided (m,) bool ("double": faces whose opposite copy the
    cleanup dropped; of the two sets of input faces the smaller is summed exactly)."""
    from worker.repair.intersections.geometry import winding_numbers

    flat, again = stepped_points(points, directions, step)
    fill = face_kind == _HOLE
    stitch = ~np.isin(face_kind, _INPUT_KINDS) & ~fill
    values = {"all": closed_winding_numbers(flat, vertices[faces]),
              "stitch": winding_numbers(flat, vertices[faces[stitch]]),
              "fill": winding_numbers(flat, vertices[faces[fill]]),
              "double": np.zeros(len(flat))}
    if double_sided is not None and double_sided.any():
        single = np.isin(face_kind, _INPUT_KINDS) & ~double_sided
        if double_sided.sum() <= single.sum():
            values["double"] = winding_numbers(flat, vertices[faces[double_sided]])
        else:  # the input's single-sided faces are the fewer: the rest of the closed mesh is double
            values["double"] = values["all"] - values["stitch"] - values["fill"] - winding_numbers(
                flat, vertices[faces[single]])
    return {name: 0.5 * w[again].reshape(-1, 2, len(points)).sum(axis=1) for name, w in values.items()}


def enclosed(points: np.ndarray, directions: list[np.ndarray], vertices: np.ndarray, faces: np.ndarray,
             face_kind: np.ndarray, step: float, double_sided: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(p,) bool: the input encloses each point (p, 3), just off it on both sides along each of the
    directions (each (p, 3) unit): its own faces, as the repair oriented them (a flipped patch is no
    opening) but for the double-sided ones (double_sided (m,) bool: each with its dropped opposite
    copy encloses nothing, as the scorer's winding number finds), have |winding number| >= ENCLOSED,
    the scorer's test. Or the point lies inside another part of the repaired solid (|winding number
    of every face| >= ENCLOSED) and the hole fills, and likewise the double-sided faces, take up at
    most OPENING_SHARE of the view from it, whichever side it is stepped to: the input is closed
    around it but for openings elsewhere (a drum's hole seen from inside it, which keeps its winding
    number a little under 1), not open next to it (the rim of a tube's open end, where the fill's
    share depends on the side). The stitches are no opening, but no enclosure either: the input's
    winding number leaves them out, as the scorer's does.

    And (p,) bool: the point lies inside the repaired solid (|winding number of every face| >=
    ENCLOSED along every direction)."""
    w = enclosure_windings(points, directions, vertices, faces, face_kind, step, double_sided)
    own = np.abs(w["all"] - w["stitch"] - w["fill"] - w["double"])
    by_input = (own >= ENCLOSED).all(axis=0)
    in_solid = (np.abs(w["all"]) >= ENCLOSED).all(axis=0)
    opening_seen = np.maximum(np.abs(w["fill"]), np.abs(w["double"])).max(axis=0)
    return np.asarray(by_input | (in_solid & (opening_seen <= OPENING_SHARE))), in_solid
