"""The refusal rule: an input whose surface mostly bounds nothing is refused, not "repaired"."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.finish.shells import ShellOrientation, flat_for_area
from worker.repair.tolerances import MAX_ADDED_AREA_RATIO, MIN_SOLID_INPUT_FRACTION


@dataclass(frozen=True)
class Refusal:
    """reason : why the input is refused, or None; warning : flat shells kept beside a solid, or None."""

    reason: str | None
    warning: str | None


def refuse_shells_without_volume(
    faces: np.ndarray, shells: ShellOrientation, *, n_input_faces: int, on_surface: np.ndarray
) -> Refusal:
    """Refuse an input whose surface mostly bounds nothing: flat shells (a sheet closed by its
    own outline, a loose triangle and its back face) and shells that are mostly added
    triangles (unrelated pieces glued into a blob).

    faces : (m, 3) int64, oriented by ``orient_shells_outward`` (``shells``); faces from
        ``n_input_faces`` on were added by stitching or filling; those in ``on_surface`` (m,)
        bool lie on a surface fitted through their loop (a CAD face the exporter dropped) and
        count as given, not added.

    An open surface that bounds a region once filled (a bowl, a scan with an open bottom)
    keeps its volume and is repaired. Flat shells beside a real solid are kept — no input
    surface is deleted — and named in the warning.
    """
    if shells.n_shells == 0:
        return Refusal("the input has no faces left after cleanup", None)
    added = np.arange(len(faces)) >= n_input_faces
    if len(on_surface):
        added &= ~on_surface
    area = shells.face_area
    added_area = np.bincount(shells.shell[added], weights=area[added], minlength=shells.n_shells)
    input_area = shells.shell_area - added_area
    invented = added_area > MAX_ADDED_AREA_RATIO * input_area
    flat = flat_shells(shells)
    hollow = flat | invented
    if input_area[~hollow].sum() < MIN_SOLID_INPUT_FRACTION * input_area.sum():
        what = "bounds no volume" if np.all(flat) else "is mostly a loose soup or an open sheet"
        return Refusal(
            f"the input {what}: {int(np.count_nonzero(hollow))} of {shells.n_shells} shell(s), holding "
            f"{input_area[hollow].sum() / max(input_area.sum(), 1e-300):.0%} of its surface, enclose no "
            "solid once closed (flat sheets or unrelated triangles); refusing to invent one",
            None,
        )
    if np.any(flat):
        return Refusal(None, (
            f"{int(np.count_nonzero(flat))} of {shells.n_shells} shells enclose no volume (stray flat pieces, "
            f"{int(np.count_nonzero(flat[shells.shell]))} faces): kept, closed by their own back faces, so no "
            "input surface is lost; a slicer prints nothing for them"
        ))
    return Refusal(None, None)


def flat_shells(shells: ShellOrientation) -> np.ndarray:
    """(s,) bool: shells that enclose no volume for their area (a sheet closed by its own back faces)."""
    return flat_for_area(shells.shell_volume, shells.shell_area)
