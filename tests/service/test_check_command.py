"""`printprep check`: the worker image's healthcheck opens what a worker runs on."""

from __future__ import annotations

from worker.cli import main


def test_check_passes_on_a_usable_data_dir(tmp_path, capsys, monkeypatch):
    for var in ("PRINTPREP_DATABASE_URL", "PRINTPREP_QUEUE_URL"):
        monkeypatch.delenv(var, raising=False)
    (tmp_path / "data").mkdir()
    assert main(["check", "--data-dir", str(tmp_path / "data")]) == 0
    assert capsys.readouterr().out.split("\n")[:3] == ["database: ok", "queue: ok", "storage: ok"]


def test_check_fails_and_names_the_dependency(tmp_path, capsys, monkeypatch):
    for var in ("PRINTPREP_DATABASE_URL", "PRINTPREP_QUEUE_URL"):
        monkeypatch.delenv(var, raising=False)
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    assert main(["check", "--data-dir", str(blocker / "data")]) == 1
    out = capsys.readouterr().out
    assert "storage: " in out and "storage: ok" not in out
