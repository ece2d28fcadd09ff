"""worker.repair.background: a call in a thread hands back its value, or its exception, to the caller."""

import pytest

from worker.repair.background import Background


def test_result_is_the_calls_value() -> None:
    assert Background(lambda: sum(range(1000))).result() == 499500


def test_an_exception_is_raised_in_the_caller() -> None:
    def fail() -> int:
        raise ValueError("no")

    job = Background(fail)
    with pytest.raises(ValueError, match="no"):
        job.result()


def test_without_room_for_a_thread_it_runs_in_the_caller(monkeypatch: pytest.MonkeyPatch) -> None:
    import threading

    def refuse(self) -> None:
        raise RuntimeError("can't start new thread")

    monkeypatch.setattr(threading.Thread, "start", refuse)
    assert Background(lambda: 7).result() == 7

    from tests import meshes
    from worker.repair.finish import manifold_ahead
    from worker.repair.finish.verify import to_float32

    v, f = meshes.uv_sphere(64, 32)
    monkeypatch.setattr(manifold_ahead, "AHEAD_MIN_FACES", 1)
    assert manifold_ahead.start_ahead(to_float32(v), f) is None
