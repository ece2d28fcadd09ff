"""One Settings object for the API, the worker and the CLI (env prefix ``PRINTPREP_``).

Built lazily by :func:`get_settings` (FastAPI's own pattern); tests pass a ``Settings``
to ``create_app`` or override the dependency instead of mutating the environment.

Every field is also an environment variable: ``PRINTPREP_DATA_DIR``, ``PRINTPREP_DATABASE_URL``,
``PRINTPREP_API_KEYS=key1,key2``, ``PRINTPREP_REPAIR__EPSILON=0.3`` (nested repair defaults) ...
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from worker.repair.params import OutputFormat, RepairParams

MiB = 1024 * 1024
GiB = 1024 * MiB


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="PRINTPREP_", env_nested_delimiter="__", extra="ignore")

    data_dir: Path = Field(Path("data"), description="Blobs (uploads, results, reports), and the embedded "
                           "SQLite job records and queue unless URLs are given.")
    database_url: str | None = Field(None, description="Job records: sqlite:///… or postgresql://…; "
                                     "default sqlite in the data dir.")
    database_schema: str | None = Field(None, description="PostgreSQL schema of the job tables (created if missing).")
    queue_url: str | None = Field(None, description="Queue: redis://… (RedisHuey); default SqliteHuey in the data dir.")
    queue_name: str = Field("printprep", description="Huey name; also the Redis key prefix.")

    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = Field(1, ge=1, description="Jobs one worker process runs at a time.")
    api_processes: int = Field(1, ge=1, description="API processes sharing the listening socket (uvicorn's "
                               "workers): each receives uploads on its own core.")
    log_level: str = "info"

    max_upload_bytes: int = Field(512 * MiB, ge=1)
    upload_write_through: bool = Field(True, description="Write each upload through to disk (fdatasync) before "
                                       "its 202 and keep it out of the API's page cache.")
    max_queue_depth: int = Field(1000, ge=0, description="Queued jobs before POST answers 429.")
    job_timeout_s: float = Field(600.0, gt=0, description="Wall-clock limit of one repair.")
    job_memory_limit_bytes: int = Field(4 * GiB, ge=16 * MiB, description="Address-space limit of one repair.")
    job_nice: int = Field(10, ge=0, le=19, description="Niceness of repair processes (a worker that runs nicer "
                          "already keeps its own), so that the API answers promptly while workers are busy.")
    lease_s: float = Field(30.0, gt=0, description="A running job whose lease is this old is presumed lost.")
    heartbeat_s: float = Field(5.0, gt=0, description="How often a worker renews the lease of its jobs.")
    max_attempts: int = Field(3, ge=1, description="Runs of a job whose worker died before it is failed.")
    retry_after_s: int = Field(2, ge=0, description="Retry-After on queued and running jobs.")
    queue_full_retry_after_s: int = Field(30, ge=0, description="Retry-After on 429.")

    api_keys: Annotated[list[str], NoDecode] = Field(default_factory=list, description="Comma-separated; "
                                                     "when set, every /v1 request needs one.")
    cors_origins: Annotated[list[str], NoDecode] = Field(default_factory=list, description="Comma-separated.")

    callback_timeout_s: float = Field(10.0, gt=0, description="Total deadline of one delivery attempt "
                                      "(connect, send, response), however slowly the receiver answers.")
    callback_attempts: int = Field(5, ge=1)
    callback_backoff_s: float = Field(1.0, ge=0, description="First retry delay; doubles each attempt, jittered "
                                      "±50 %; a longer Retry-After of the receiver wins.")
    callback_max_retry_after_s: float = Field(3600.0, ge=0, description="Cap on a receiver's Retry-After.")
    callback_max_body_bytes: int = Field(64 * 1024, ge=0, description="Bytes of a receiver's response read "
                                         "before the connection is closed.")
    callback_allow: Annotated[list[str], NoDecode] = Field(default_factory=list, description="Comma-separated "
                                                          "CIDRs, addresses or host names callbacks may reach "
                                                          "although the address policy refuses them (loopback, "
                                                          "private, link-local, metadata …).")
    webhook_secret: str | None = Field(None, description="Standard Webhooks signing secret (whsec_…); default: "
                                       "generated on first start and kept in <data>/webhook_secret.")

    insecure_no_auth: bool = Field(False, description="Let serve/api listen on a non-loopback address without "
                                   "API keys (--insecure-no-auth).")
    body_idle_timeout_s: float = Field(30.0, gt=0, description="An upload that sends nothing this long is cut "
                                       "off (408).")
    max_concurrent_uploads: int = Field(64, ge=1, description="Uploads one API process receives at a time; "
                                        "more answer 503 with Retry-After.")
    zip_max_entries: int = Field(10_000, ge=1, description="Entries of a 3MF (zip) upload's central directory.")
    zip_max_directory_bytes: int = Field(4 * MiB, ge=1024, description="Size of a 3MF upload's central directory.")
    max_queued_per_key: int = Field(200, ge=1, description="Queued jobs of one API key before 429.")
    max_stored_bytes_per_key: int = Field(20 * GiB, ge=1, description="Upload bytes one API key keeps stored "
                                          "(until retention removes them) before 429.")
    quota_retry_after_s: int = Field(60, ge=0, description="Retry-After on a quota's 429.")
    retention_s: float = Field(7 * 86400.0, gt=0, description="Finished jobs and their files are deleted this "
                               "long after they finished.")

    default_format: OutputFormat = "stl"
    repair: RepairParams = Field(default_factory=RepairParams, description="Defaults of the repair parameters.")

    previews: bool = Field(True, description="Workers draw preview.png and overlay.glb after a successful repair "
                           "(links.preview, links.overlay).")
    events_poll_s: float = Field(0.25, gt=0, description="How often an events stream (GET /v1/jobs/{id}/events) "
                                 "reads its job's record for changes.")
    events_keepalive_s: float = Field(15.0, gt=0, description="A comment line on an idle events stream this often.")
    ui_dir: Path | None = Field(None, description="Built dashboard served at /ui (default: ui/dist beside the "
                                "app package, made by `make ui`).")

    child_delay_s: float = Field(0.0, ge=0, description="Test and benchmark aid: each repair process sleeps "
                                 "this long before it starts (makes jobs slow deterministically).")

    @field_validator("api_keys", "cors_origins", "callback_allow", mode="before")
    @classmethod
    def _split_commas(cls, value: object) -> object:
        if isinstance(value, str):
            return [part.strip() for part in value.split(",") if part.strip()]
        return value

    @property
    def sqlalchemy_url(self) -> str:
        """The job-store URL in SQLAlchemy's spelling (``postgresql://`` → psycopg 3 driver)."""
        url = self.database_url or f"sqlite:///{(self.data_dir / 'jobs.sqlite3').resolve()}"
        for prefix in ("postgresql://", "postgres://"):
            if url.startswith(prefix):
                return "postgresql+psycopg://" + url[len(prefix):]
        return url


@lru_cache
def get_settings() -> Settings:
    return Settings()
