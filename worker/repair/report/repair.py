"""The report of a repair: the sections, assembled, per object and for the whole file."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from worker.repair.report.gap_filling import EpsilonEstimate, HoleReport, MatchReport, SelectionReport, Table1
from worker.repair.report.input import CleanupReport, InputReport, RemovedItem, TopologyReport
from worker.repair.report.intersections import IntersectionReport
from worker.repair.report.shared import Vec3
from worker.repair.report.solidify import SolidifyReport
from worker.repair.report.verification import VerifyReport


class ParameterValue(BaseModel):
    value: float | int | bool | str | list[float] | None
    source: Literal["default", "user", "estimated", "scaled"]
    note: str | None = None


RepairStatus = Literal["repaired", "already_solid", "refused", "unverified", "analyzed"]


class ObjectReport(BaseModel):
    """One object of a multi-object file (a 3MF build item, an OBJ group), repaired on its own."""

    index: int
    name: str
    status: RepairStatus | Literal["failed"] = Field(description="The object's repair status; failed: it could "
                                                     "not be read or repaired (error says why).")
    reason: str | None = None
    error: str | None = Field(None, description="code: message, when status is failed.")
    in_output: bool = Field(description="Whether the object is in the result (failed and refused ones are not).")
    triangles_read: int = 0
    vertices_read: int = 0
    bbox_min: Vec3 = (0.0, 0.0, 0.0)
    bbox_max: Vec3 = (0.0, 0.0, 0.0)
    transform: list[float] | None = Field(None, description="Build transform, 4x4 row-major (mm), when the file "
                                          "places the object with one.")
    matches: int = Field(0, description="Accepted matches.")
    matches_considered: int = 0
    holes: int = 0
    faces_flipped: int = 0
    verification: VerifyReport | None = None


class RepairReport(BaseModel):
    version: int = 1
    status: RepairStatus = Field(
        description="repaired / already_solid: output verified; refused: input bounds no volume; "
        "unverified: output written but verification failed; analyzed: detection only."
    )
    reason: str | None = Field(None, description="Why, when the status is refused or unverified.")
    input: InputReport
    cleanup: CleanupReport = Field(default_factory=CleanupReport)
    topology: TopologyReport = Field(default_factory=TopologyReport)
    parameters: dict[str, ParameterValue] = Field(default_factory=dict)
    epsilon: EpsilonEstimate | None = None
    matches: list[MatchReport] = Field(default_factory=list)
    selection: SelectionReport = Field(default_factory=SelectionReport)
    holes: list[HoleReport] = Field(default_factory=list)
    removed: list[RemovedItem] = Field(default_factory=list)
    intersections: IntersectionReport = Field(default_factory=IntersectionReport)
    solidify: SolidifyReport = Field(default_factory=SolidifyReport, description="solidify=thicken|wrap: "
                                     "whether the result is a level set around the input, and how far it lies.")
    input_verification: VerifyReport | None = Field(None, description="manifold3d status of the input.")
    verification: VerifyReport = Field(default_factory=VerifyReport)
    table1: Table1 = Field(default_factory=Table1)
    timings: dict[str, float] = Field(default_factory=dict, description="Seconds per stage.")
    warnings: list[str] = Field(default_factory=list, description="Things a user should know about the result.")
    objects: list[ObjectReport] = Field(default_factory=list, description="Per object, for files with several "
                                        "(3MF plates, OBJ groups): each repaired on its own; matches, holes and "
                                        "removed above gather them all, verification is of the whole result.")

    @property
    def ok(self) -> bool:
        return self.status in ("repaired", "already_solid")
