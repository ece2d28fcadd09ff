"""Flags: the places where a tolerance decided topology (the paper's tolerance errors, section
"Numerical accuracy"), as every phase of the intersection engine records them."""

from __future__ import annotations

from dataclasses import dataclass

from .geometry import F64


def pt(x: F64) -> tuple[float, float, float]:
    """A point as a plain triple for reports."""
    return (float(x[0]), float(x[1]), float(x[2]))


@dataclass
class Flag:
    kind: str
    faces: list[int]
    point: tuple[float, float, float]
    note: str = ""
