"""Errors for input that cannot be processed at all.

Geometry outcomes (a mesh that will not close, a surface that bounds no volume)
are data in the report, never exceptions. Only unusable input raises. Each class
carries its failure code (the job's ``error.code``) and the CLI exit status.

    RepairError                  code="repair_error"
    └── InvalidMeshError         code="invalid_mesh"     input is not a usable mesh
        ├── EmptyMeshError       code="empty_mesh"       no bytes, or no triangles
        ├── TruncatedMeshError   code="truncated_mesh"   file ends before its data does
        ├── NonFiniteMeshError   code="non_finite"       NaN or inf coordinates
        └── UnsupportedFormatError code="unsupported_format"  not a mesh format we read
"""

from __future__ import annotations

from typing import ClassVar


class RepairError(Exception):
    code: ClassVar[str] = "repair_error"
    exit_code: ClassVar[int] = 1


class InvalidMeshError(RepairError):
    code: ClassVar[str] = "invalid_mesh"
    exit_code: ClassVar[int] = 2


class EmptyMeshError(InvalidMeshError):
    code: ClassVar[str] = "empty_mesh"


class TruncatedMeshError(InvalidMeshError):
    code: ClassVar[str] = "truncated_mesh"


class NonFiniteMeshError(InvalidMeshError):
    code: ClassVar[str] = "non_finite"


class UnsupportedFormatError(InvalidMeshError):
    code: ClassVar[str] = "unsupported_format"
