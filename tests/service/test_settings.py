"""Settings come from PRINTPREP_* variables (and CLI options over them)."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.core.settings import Settings
from worker.cli import build_parser
from worker.service_cli import _settings


def test_settings_defaults_match_the_issue():
    s = Settings.model_construct()
    assert (s.max_upload_bytes, s.max_queue_depth, s.job_timeout_s, s.job_memory_limit_bytes) == (
        512 * 2**20, 1000, 600.0, 4 * 2**30)
    assert (s.lease_s, s.heartbeat_s, s.host, s.port) == (30.0, 5.0, "127.0.0.1", 8000)


def test_settings_read_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("PRINTPREP_DATA_DIR", str(tmp_path))
    monkeypatch.setenv("PRINTPREP_API_KEYS", "alpha, beta,,")
    monkeypatch.setenv("PRINTPREP_CORS_ORIGINS", "https://a.example")
    monkeypatch.setenv("PRINTPREP_REPAIR__EPSILON", "0.3")
    monkeypatch.setenv("PRINTPREP_REPAIR__FILL_HOLES", "false")
    monkeypatch.setenv("PRINTPREP_MAX_UPLOAD_BYTES", "1000")
    s = Settings()
    assert s.data_dir == tmp_path and s.api_keys == ["alpha", "beta"] and s.cors_origins == ["https://a.example"]
    assert s.repair.epsilon == 0.3 and s.repair.fill_holes is False and s.max_upload_bytes == 1000
    assert s.sqlalchemy_url == f"sqlite:///{tmp_path.resolve() / 'jobs.sqlite3'}"


@pytest.mark.parametrize("url, expected", [
    ("postgresql://u@h:5432/db", "postgresql+psycopg://u@h:5432/db"),
    ("postgres://u@h/db", "postgresql+psycopg://u@h/db"),
    ("postgresql+psycopg://u@h/db", "postgresql+psycopg://u@h/db"),
    ("sqlite:////var/lib/pp/jobs.db", "sqlite:////var/lib/pp/jobs.db"),
])
def test_database_url_is_spelled_for_sqlalchemy(url, expected):
    assert Settings(database_url=url).sqlalchemy_url == expected


def test_cli_options_override_environment(monkeypatch):
    monkeypatch.setenv("PRINTPREP_PORT", "9000")
    monkeypatch.setenv("PRINTPREP_WORKERS", "3")
    args = build_parser().parse_args(["serve", "--port", "8123", "--data-dir", "/tmp/x"])
    s = _settings(args)
    assert (s.port, s.data_dir, s.workers) == (8123, Path("/tmp/x"), 3)
    assert build_parser().parse_args(["worker", "--workers", "2"]).workers == 2
    assert build_parser().parse_args(["api", "--host", "0.0.0.0"]).host == "0.0.0.0"
