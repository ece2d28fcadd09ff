"""Resolve the length parameters for one part: the paper's millimetre defaults, scaled.

Barequet & Sharir tuned s = 0.1 mm, ε = 0.5 mm and the score offset 0.1 mm for parts
of 2–200 mm (§8). A part far outside that range (a 0.05 mm feature file, a 5 m
architectural model) gets its length defaults scaled by how far its largest extent lies
outside the range. They are also out of proportion where the footprints (§5.1), the border
polygons' signatures, would be too coarse for the part's own borders: where the typical border
edge (the length-weighted median: half the border's length lies on edges at least that long)
holds fewer than ``MIN_FOOTPRINTS_PER_EDGE`` steps, s is that edge / ``FOOTPRINTS_PER_EDGE``, the
paper's proportion, and the other length defaults scale with it. So a file in inches or metres
(or a finely tessellated small part) is sampled as its millimetre version is; a part the paper's
defaults fit keeps them exactly. Values the caller
gave are kept as given. Every value is reported with where it came from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from worker.repair.params import RepairParams
from worker.repair.report import ParameterValue
from worker.repair.tolerances import (
    DEFAULT_DISCRETIZATION_MM,
    FOOTPRINTS_PER_EDGE,
    MAX_BORDER_POINTS,
    MIN_FOOTPRINTS_PER_EDGE,
    PAPER_SIZE_RANGE_MM,
)


@dataclass(frozen=True)
class ResolvedLengths:
    discretization: float
    score_offset: float
    scale: float  # factor applied to the millimetre defaults (1 for a part the paper's defaults fit)
    parameters: dict[str, ParameterValue]


def size_scale(extent: float) -> float:
    """1 inside the paper's 2–200 mm range, else extent / nearest range end."""
    lo, hi = PAPER_SIZE_RANGE_MM
    if extent <= 0:
        return 1.0
    return float(extent / np.clip(extent, lo, hi))


def default_scale(extent: float, border_edge: float) -> tuple[float, str | None]:
    """The factor on the millimetre defaults and why (None: the paper's values): by the part's
    size, then no coarser than its borders allow; border_edge is the typical (length-weighted
    median) border edge length (0: none)."""
    scale = size_scale(extent)
    note = None if scale == 1.0 else f"part extent {extent:.4g} outside 2–200 mm: length defaults ×{scale:.4g}"
    if 0 < border_edge < MIN_FOOTPRINTS_PER_EDGE * DEFAULT_DISCRETIZATION_MM * scale:
        scale = border_edge / FOOTPRINTS_PER_EDGE / DEFAULT_DISCRETIZATION_MM
        note = (f"typical border edge {border_edge:.4g} shorter than {MIN_FOOTPRINTS_PER_EDGE:g} footprint steps: "
                f"length defaults ×{scale:.4g} (s = that edge / {FOOTPRINTS_PER_EDGE:g}, the paper's proportion)")
    return scale, note


def resolve_lengths(params: RepairParams, bbox_extent: np.ndarray, border_length: float,
                    border_edge: float = 0.0) -> ResolvedLengths:
    """bbox_extent : (3,) float64 extents of the part; border_length : total border arc length;
    border_edge : typical (length-weighted median) border edge length (0: no border)."""
    extent = float(np.max(bbox_extent)) if len(bbox_extent) else 0.0
    scale, note = default_scale(extent, border_edge)
    source = "default" if note is None else "scaled"
    parameters: dict[str, ParameterValue] = {}

    if params.discretization is not None:
        s = params.discretization
        parameters["discretization"] = ParameterValue(value=s, source="user")
    else:
        s = DEFAULT_DISCRETIZATION_MM * scale
        parameters["discretization"] = ParameterValue(value=s, source=source, note=note)
    if border_length / s > MAX_BORDER_POINTS:
        s_new = border_length / MAX_BORDER_POINTS
        parameters["discretization"] = ParameterValue(
            value=s_new, source="scaled",
            note=f"raised from {s:.4g} to keep the border under {MAX_BORDER_POINTS} points",
        )
        s = s_new

    offset = params.score_offset_mm * scale
    parameters["score_offset_mm"] = ParameterValue(value=offset, source=source, note=note)
    for name in ("max_mismatches", "min_votes", "min_score", "fill_holes", "max_dp_hole_vertices",
                 "fair_hole_min_vertices", "remove_intersections"):
        value = getattr(params, name)
        source = "user" if name in params.model_fields_set else "default"
        parameters[name] = ParameterValue(value=value, source=source)
    parameters["hole_weights"] = ParameterValue(
        value=list(params.hole_weights), source="user" if "hole_weights" in params.model_fields_set else "default"
    )
    return ResolvedLengths(discretization=s, score_offset=offset, scale=scale, parameters=parameters)
