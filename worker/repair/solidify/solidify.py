"""Solidify on request: an open sheet thickened, or a soup wrapped, into a closed solid.

    offset and resolution → distance to the input faces on manifold's lattice (band only)
    → [wrap: cavities filled] → level set (manifold3d) → distances both ways → report

thicken: the solid is every point within thickness / 2 of the input surface — half the
thickness on each side, the border closed by a round of that radius. wrap: every point within
wrap_distance of the input surface, and every cavity that closes off. Either way the result's
surface lies at the offset from the input (up to the lattice resolution), never on it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from worker.repair.finish.separate import separate_coincident_vertices
from worker.repair.finish.shells import face_shells
from worker.repair.geometry import signed_volume_and_area
from worker.repair.params import RepairParams
from worker.repair.report import SolidifyReport
from worker.repair.solidify.distance import surface_distance
from worker.repair.solidify.lattice import BAND_SPACINGS, Lattice, offset_field
from worker.repair.solidify.level_set import extract_level_set

# Default thickness and wrap distance, as fractions of the bounding-box diagonal: a shrink-wrap
# peer closes soups at 0.2–0.8 % of it; a sheet gets twice the wrap's offset.
THICKNESS_DIAGONAL = 0.01
WRAP_DIAGONAL = 0.005
# An offset beyond a quarter of the diagonal makes a blob, not the part: not applied.
MAX_OFFSET_DIAGONAL = 0.25
# Default lattice spacing: the offset over this (a slab spans at least four spacings).
SPACINGS_PER_OFFSET = 2.0
# A spacing above the offset can perforate a thickened sheet: not applied.
MAX_SPACING_PER_OFFSET = 1.0
# Lattice points the level set may sample (both grids); manifold calls Python once per point,
# about 1 µs each (bench/README.md, solidify).
MAX_LATTICE_POINTS = 8_000_000
# Input surface samples per lattice spacing (the distance's error bound is a spacing / this).
SAMPLES_PER_SPACING = 2.0


@dataclass(frozen=True)
class SolidifyResult:
    """vertices (n, 3) float64 and faces (m, 3) int64 of the solid (empty when not applied), report."""

    vertices: np.ndarray
    faces: np.ndarray
    report: SolidifyReport


def solidify_surface(vertices: np.ndarray, faces: np.ndarray, *, params: RepairParams, needed: bool) -> SolidifyResult:
    """The solid ``params.solidify`` asks for around the faces (m, 3) int64 over vertices (n, 3)
    float64, when ``needed`` (the repair refused or could not verify); otherwise nothing, and
    the report says so."""
    t0 = time.perf_counter()
    method = params.solidify
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) if len(faces) else 0.0
    given = params.thickness if method == "thicken" else params.wrap_distance
    fraction = THICKNESS_DIAGONAL if method == "thicken" else WRAP_DIAGONAL
    amount = given if given is not None else fraction * diagonal
    offset = amount / 2 if method == "thicken" else amount
    report = SolidifyReport(method=method, source="user" if given is not None else "default", offset=offset,
                            **({"thickness": amount} if method == "thicken" else {"wrap_distance": amount}))
    name = "thickness" if method == "thicken" else "wrap_distance"
    if not needed:
        return _not_applied(report, f"solidify={method} not applied: the repair made a verified solid without it")
    if not len(faces) or diagonal <= 0:
        return _not_applied(report, f"solidify={method} not applied: no surface to offset")
    if offset > MAX_OFFSET_DIAGONAL * diagonal:
        return _not_applied(report, f"solidify={method} not applied: {name} {amount:.4g} mm puts the surface "
                            f"{offset:.4g} mm away, more than {MAX_OFFSET_DIAGONAL:.0%} of the part's "
                            f"{diagonal:.4g} mm diagonal")
    lattice = _lattice(vertices, offset, params.solidify_resolution or offset / SPACINGS_PER_OFFSET)
    spacing = float(lattice.spacing.max())
    report.resolution, report.lattice_points = spacing, lattice.points
    if spacing > MAX_SPACING_PER_OFFSET * offset:
        return _not_applied(report, f"solidify={method} not applied: {name} {amount:.4g} mm needs a lattice "
                            f"spacing of at most {offset:.4g} mm, and {MAX_LATTICE_POINTS} points over this part "
                            f"allow {spacing:.4g} mm; ask for {name} ≥ {_least(method, spacing):.3g} mm")

    distance = surface_distance(vertices, faces, spacing / SAMPLES_PER_SPACING)
    field = offset_field(lattice, distance, offset, fill_enclosed=method == "wrap")
    v, f = extract_level_set(lattice, field)
    report.band_points = field.band
    if len(f) == 0:
        return _not_applied(report, f"solidify={method} gave an empty level set")
    v = separate_coincident_vertices(v, f).vertices  # manifold's pinched points stay two once in float32
    out_in = distance(v)
    back = surface_distance(v, f, spacing / SAMPLES_PER_SPACING)
    in_out = back(np.concatenate([vertices[np.unique(faces)], vertices[faces].mean(axis=1)]))
    volume, _ = signed_volume_and_area(v, f)
    report.applied = True
    report.output_to_input_max, report.output_to_input_mean = float(out_in.max()), float(out_in.mean())
    report.input_to_output_max, report.input_to_output_mean = float(in_out.max()), float(in_out.mean())
    report.volume, report.shells = float(volume), face_shells(f, len(v))[0]
    report.note = (f"the result is a level set {offset:.4g} mm around the input surface ({_what(method, amount)}), "
                   f"lattice spacing {spacing:.3g} mm; it replaces the repair, which "
                   "refused or could not verify the input")
    report.seconds = time.perf_counter() - t0
    return SolidifyResult(v, f, report)


def _lattice(vertices: np.ndarray, offset: float, spacing: float) -> Lattice:
    """The lattice around the surface grown by the offset and a band margin, its spacing
    raised until it holds at most MAX_LATTICE_POINTS points."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    for _ in range(8):
        pad = offset + (BAND_SPACINGS + 1) * spacing
        lattice = Lattice(lo - pad, hi + pad, spacing)
        if lattice.points <= MAX_LATTICE_POINTS:
            return lattice
        spacing *= 1.02 * (lattice.points / MAX_LATTICE_POINTS) ** (1 / 3)
    return lattice


def _least(method: str, spacing: float) -> float:
    """The smallest thickness or wrap distance the lattice budget resolves at this spacing."""
    offset = spacing / MAX_SPACING_PER_OFFSET
    return 2 * offset if method == "thicken" else offset


def _what(method: str, amount: float) -> str:
    if method == "thicken":
        return f"a {amount:.4g} mm thick solid, half on each side, its border rounded"
    return f"a wrap {amount:.4g} mm out, enclosed cavities filled"


def _not_applied(report: SolidifyReport, note: str) -> SolidifyResult:
    report.applied, report.note = False, note
    return SolidifyResult(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), report)
