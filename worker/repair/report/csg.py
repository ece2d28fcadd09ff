"""The report of a CSG job (``printprep csg``)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from worker.repair.report.intersections import IntersectionReport
from worker.repair.report.repair import RepairStatus
from worker.repair.report.verification import VerifyReport

CsgOperation = Literal["union", "intersection", "difference", "all"]


class CsgInputReport(BaseModel):
    """One operand of a CSG job, as read and as it entered the boolean."""

    name: str
    triangles: int = 0
    repaired_first: bool = Field(False, description="Not a closed solid as given: the repair pipeline ran first.")
    repair_status: RepairStatus | None = Field(None, description="The pipeline's status when it ran first.")
    self_intersections_resolved: bool = Field(False, description="Its own crossing faces were resolved first.")
    verification: VerifyReport = Field(default_factory=VerifyReport, description="The operand as given.")


class CsgResultReport(BaseModel):
    """One result of a CSG job: the engine's figures and the verification of what was written."""

    operation: Literal["union", "intersection", "difference"]
    empty: bool = Field(False, description="The result has no volume (an intersection of disjoint solids).")
    intersections: IntersectionReport = Field(default_factory=IntersectionReport)
    verification: VerifyReport = Field(default_factory=VerifyReport)


class CsgReport(BaseModel):
    """The report of ``printprep csg`` and of a CSG job (Segal & Sequin booleans of two or more solids)."""

    version: int = 1
    kind: Literal["csg"] = "csg"
    status: Literal["done", "unverified"] = Field(
        description="done: every result verified (or empty); unverified: a result failed verification (see it).")
    operation: CsgOperation
    inputs: list[CsgInputReport] = Field(default_factory=list)
    results: dict[str, CsgResultReport] = Field(default_factory=dict, description="Per operation.")
    timings: dict[str, float] = Field(default_factory=dict, description="Seconds per stage.")
    warnings: list[str] = Field(default_factory=list)
