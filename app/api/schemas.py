"""Request and response models of the /v1 API.

The job itself (``JobView``, also the callback's body) is ``app.core.views``; the repair
report is ``worker.repair.report.RepairReport``, defined once there.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, AnyHttpUrl, BaseModel, ConfigDict, Field, model_validator

from app.core.jobs import JobStatus, RepairMode
from app.core.views import JobView
from worker.repair.params import MAX_SOLIDIFY_MM, OutputFormat, RepairParams, Solidify, solidify_conflict

# Options a client may set per job, beside mode, formats and callback.
PARAM_FIELDS = ("epsilon", "discretization", "fill_holes", "remove_intersections", "max_mismatches", "min_votes",
                "min_score", "solidify", "thickness", "wrap_distance", "solidify_resolution")


def _no_userinfo(url: AnyHttpUrl) -> AnyHttpUrl:
    if url.username is not None or url.password is not None:
        raise ValueError("a callback URL must not carry credentials (user:password@)")
    return url


CallbackUrl = Annotated[AnyHttpUrl, AfterValidator(_no_userinfo)]
"""A callback URL as a client may give it: http(s), no ``user:password@``."""


class JobOptions(BaseModel):
    """What a client asks for: query parameters, or multipart fields beside ``file``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mode: RepairMode = "repair"
    formats: tuple[OutputFormat, ...] = Field(default=(), description="Output formats; the first is the default.")
    callback_url: CallbackUrl | None = Field(None, description="http(s) URL without credentials; it must not "
                                            "point at the service's own network (checked on every attempt)")
    epsilon: float | None = Field(None, gt=0)
    discretization: float | None = Field(None, gt=0)
    fill_holes: bool | None = None
    remove_intersections: bool | None = None
    max_mismatches: int | None = Field(None, ge=0)
    min_votes: int | None = Field(None, ge=1)
    min_score: float | None = Field(None, ge=0)
    solidify: Solidify | None = None
    thickness: float | None = Field(None, gt=0, le=MAX_SOLIDIFY_MM)
    wrap_distance: float | None = Field(None, gt=0, le=MAX_SOLIDIFY_MM)
    solidify_resolution: float | None = Field(None, gt=0, le=MAX_SOLIDIFY_MM)

    @model_validator(mode="after")
    def _solidify_options_agree(self) -> JobOptions:
        given = (self.thickness, self.wrap_distance, self.solidify_resolution)
        problem = solidify_conflict(self.solidify, *given) if any(x is not None for x in given) else None
        if problem:
            raise ValueError(f"{problem} (pass solidify with it)")
        return self

    def params(self, defaults: RepairParams) -> RepairParams:
        """The effective repair parameters: the server's defaults, overridden by what the client set."""
        given = {name: getattr(self, name) for name in PARAM_FIELDS if getattr(self, name) is not None}
        if self.solidify is not None:  # the server's default options of another method do not apply
            stale = {"thickness": self.solidify != "thicken", "wrap_distance": self.solidify != "wrap",
                     "solidify_resolution": self.solidify == "none"}
            given.update({name: None for name, drop in stale.items() if drop and name not in given})
        return defaults.model_copy(update=given) if given else defaults


class JobList(BaseModel):
    items: list[JobView]
    next_cursor: str | None = Field(description="Pass as ?cursor= for the next (older) page; null at the end.")
    totals: dict[JobStatus, int] = Field(description="The caller's jobs per status (every status), within the "
                                         "time filter but whatever the status filter: a dashboard's header.")


class Health(BaseModel):
    status: Literal["ok", "unavailable"]
    checks: dict[str, str] = Field(default_factory=dict)
