"""Errors for input that cannot be processed at all, and for our own bugs.

Geometry outcomes (a mesh that will not close, a surface that bounds no volume)
are data in the report, never exceptions. Only unusable input raises; any other
exception inside a stage is a bug of ours and ends as ``InternalError`` naming the
stage (``stages.StageTimer.stage``), never as bad input. Each class carries its
failure code (the job's ``error.code``) and the CLI exit status.

    RepairError                  code="repair_error"     exit 1
    ├── InternalError            code="internal_error"   exit 3  an exception inside a stage (a bug)
    └── InvalidMeshError         code="invalid_mesh"     exit 2  input is not a usable mesh
        ├── EmptyMeshError       code="empty_mesh"       no bytes, or no triangles
        ├── TruncatedMeshError   code="truncated_mesh"   file ends before its data does
        ├── NonFiniteMeshError   code="non_finite"       NaN or inf coordinates
        ├── Invalid3mfError      code="invalid_3mf"      a 3MF package lib3mf (or our bounds) refuses
        └── UnsupportedFormatError code="unsupported_format"  not a mesh format we read
"""

from __future__ import annotations

from typing import ClassVar


class RepairError(Exception):
    code: ClassVar[str] = "repair_error"
    exit_code: ClassVar[int] = 1


class InternalError(RepairError):
    """An exception inside a stage that is not about the input: the message names the stage and
    the original exception (chained as ``__cause__``, its traceback logged where it was caught)."""

    code: ClassVar[str] = "internal_error"
    exit_code: ClassVar[int] = 3

    def __init__(self, stage: str, cause: BaseException) -> None:
        super().__init__(f"internal error in stage {stage!r}: {type(cause).__name__}: {cause}")
        self.stage = stage


class InvalidMeshError(RepairError):
    code: ClassVar[str] = "invalid_mesh"
    exit_code: ClassVar[int] = 2


class EmptyMeshError(InvalidMeshError):
    code: ClassVar[str] = "empty_mesh"


class TruncatedMeshError(InvalidMeshError):
    code: ClassVar[str] = "truncated_mesh"


class NonFiniteMeshError(InvalidMeshError):
    code: ClassVar[str] = "non_finite"


class Invalid3mfError(InvalidMeshError):
    code: ClassVar[str] = "invalid_3mf"


class UnsupportedFormatError(InvalidMeshError):
    code: ClassVar[str] = "unsupported_format"
