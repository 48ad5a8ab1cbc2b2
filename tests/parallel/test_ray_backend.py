"""The ``ray`` executor on a Ray started by the test (2 CPUs): results, retries, failures."""

from __future__ import annotations

from pathlib import Path

import pytest

from artmap.parallel import Resources, TaskError, make_executor, run_all
from tests._ray import local_ray  # noqa: F401 (the fixture below)

from . import _tasks

pytestmark = pytest.mark.usefixtures("local_ray")  # one Ray for the module


def test_results_in_item_order_each_task_in_its_own_process(tmp_path: Path) -> None:
    items = [(str(tmp_path / f"m{i}"), i, "ok") for i in range(4)]
    out = run_all(make_executor("ray"), _tasks.flaky, items)
    assert [x for x, _ in out] == [0, 10, 20, 30]
    assert len({pid for _, pid in out}) == 4  # max_calls=1: one worker process per task


@pytest.mark.parametrize("how", ["raise", "exit"])
def test_a_task_that_fails_once_is_retried(tmp_path: Path, how: str) -> None:
    """An exception (retry_exceptions) or a worker process that dies (max_retries): run
    again, and the job succeeds."""
    items = [(str(tmp_path / "a"), 1, "ok"), (str(tmp_path / "b"), 2, how)]
    out = run_all(make_executor("ray", resources=Resources(retries=1)), _tasks.flaky, items)
    assert [x for x, _ in out] == [10, 20]
    assert (tmp_path / "b").exists() and not (tmp_path / "a").exists()


def test_without_retries_the_failure_is_reported(tmp_path: Path) -> None:
    items = [(str(tmp_path / "a"), 1, "ok"), (str(tmp_path / "b"), 2, "raise")]
    with pytest.raises(TaskError) as info:
        run_all(make_executor("ray"), _tasks.flaky, items)
    assert info.value.failures == ((repr(items[1]), "RuntimeError: task 2 fails once"),)


def test_memory_and_cpus_reach_ray() -> None:
    ex = make_executor("ray", resources=Resources(cpus=2, memory_bytes=2**30, retries=3))
    assert ex._options() == {"num_cpus": 2, "max_retries": 3, "retry_exceptions": True,
                             "memory": 2**30, "max_calls": 1}  # fmt: skip
    assert run_all(ex, _tasks.square, [5]) == [25]  # fits the 2-CPU cluster
