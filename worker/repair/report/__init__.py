"""The repair report: one pydantic model, written by the worker, served and documented by the app.

Imports only pydantic and the stdlib so that ``app`` can import it cheaply.
Stages each fill one fragment; ``pipeline.repair_arrays`` assembles them. One module per section
of the report; every name is imported from here (``worker.repair.report``).
"""

from __future__ import annotations

from worker.repair.report.csg import CsgInputReport, CsgOperation, CsgReport, CsgResultReport
from worker.repair.report.gap_filling import (
    EpsilonEstimate,
    FlippedComponent,
    HoleReport,
    MatchReport,
    SelectionReport,
    Table1,
)
from worker.repair.report.input import CleanupReport, InputReport, RemovedItem, TopologyReport
from worker.repair.report.intersections import IntersectionReport
from worker.repair.report.repair import ObjectReport, ParameterValue, RepairReport, RepairStatus
from worker.repair.report.shared import FACE_KINDS, FaceKind, Vec3
from worker.repair.report.solidify import SolidifyMethod, SolidifyReport
from worker.repair.report.verification import ManifoldScope, ManifoldStatus, VerifyReport

__all__ = [
    "CleanupReport",
    "CsgInputReport",
    "CsgOperation",
    "CsgReport",
    "CsgResultReport",
    "EpsilonEstimate",
    "FACE_KINDS",
    "FaceKind",
    "FlippedComponent",
    "HoleReport",
    "InputReport",
    "IntersectionReport",
    "ManifoldScope",
    "ManifoldStatus",
    "MatchReport",
    "ObjectReport",
    "ParameterValue",
    "RemovedItem",
    "RepairReport",
    "RepairStatus",
    "SelectionReport",
    "SolidifyMethod",
    "SolidifyReport",
    "Table1",
    "TopologyReport",
    "Vec3",
    "VerifyReport",
]
