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


@pytest.mark.parametrize(("cpus", "load", "spare"), [(2, 0.3, True), (2, 1.4, True), (2, 1.6, False), (2, 7.0, False),
                                                     (1, 0.0, False), (8, 6.0, True), (8, 7.6, False)])
def test_a_thread_beside_the_pipeline_needs_a_core_to_spare(cpus: int, load: float, spare: bool,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from worker.repair import background

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(cpus)))
    monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
    assert background.core_to_spare() is spare
    monkeypatch.setattr(background, "THREADS", not spare)  # a fixed choice wins over the load
    assert background.core_to_spare() is not spare


def test_without_a_load_average_the_threads_run(monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from worker.repair import background

    def unavailable() -> tuple[float, float, float]:
        raise OSError("no load average")

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(os, "getloadavg", unavailable)
    assert background.core_to_spare()
