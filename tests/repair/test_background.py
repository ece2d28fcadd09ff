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
