"""The ``local`` executor and the job loop (resume, retries, failures): no Ray needed."""

from __future__ import annotations

from pathlib import Path

import pytest

from artmap.parallel import (
    EXECUTORS,
    ParallelError,
    Resources,
    TaskError,
    make_executor,
    run_all,
)
from artmap.parallel.local import LocalExecutor

from . import _tasks


def test_the_registry_names_both_backends() -> None:
    assert set(EXECUTORS) == {"local", "ray"}
    with pytest.raises(ParallelError, match="unknown executor 'slurm'; known: local, ray"):
        make_executor("slurm")


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_back_in_item_order(workers: int) -> None:
    seen: list[tuple[int, int, int]] = []
    ex = make_executor("local", workers=workers)
    out = run_all(ex, _tasks.square, [3, 1, 2], on_done=lambda r, i, n: seen.append((r, i, n)))
    assert out == [9, 1, 4]
    assert sorted(r for r, _, _ in seen) == [1, 4, 9]
    assert [i for _, i, _ in seen] == [1, 2, 3] and {n for _, _, n in seen} == {3}


def test_done_items_are_not_run_again() -> None:
    ran: list[int] = []

    def done(x: int) -> int | None:
        return -1 if x == 2 else None  # item 2 finished in an earlier run

    def fn(x: int) -> int:
        ran.append(x)
        return x * x

    out = run_all(LocalExecutor(workers=1), fn, [1, 2, 3], done=done)
    assert out == [1, -1, 9] and ran == [1, 3]


@pytest.mark.parametrize(("workers", "how"), [(1, "raise"), (2, "raise"), (2, "exit")])
def test_a_task_that_fails_once_is_retried(tmp_path: Path, workers: int, how: str) -> None:
    """An exception (in this process or a worker) or a dead worker process (the pool
    breaks): retried once, the job succeeds, the other task runs once."""
    items = [(str(tmp_path / "a"), 1, "ok"), (str(tmp_path / "b"), 2, how)]
    ex = LocalExecutor(workers=workers, resources=Resources(retries=1))
    out = run_all(ex, _tasks.flaky, items)
    assert [x for x, _ in out] == [10, 20]
    assert (tmp_path / "b").exists() and not (tmp_path / "a").exists()


def test_without_retries_a_failure_is_reported_after_the_others(tmp_path: Path) -> None:
    items = [(str(tmp_path / "a"), 1, "raise"), (str(tmp_path / "b"), 2, "ok")]
    got: list[int] = []
    with pytest.raises(TaskError) as info:
        run_all(LocalExecutor(workers=2), _tasks.flaky, items,
                on_done=lambda r, i, n: got.append(r[0]))  # fmt: skip
    assert got == [20]  # the other task finished and was reported
    assert info.value.failures == ((repr(items[0]), "RuntimeError: task 1 fails once"),)
    assert "1 of 2 tasks failed" in str(info.value) and "rerun the same command" in str(info.value)


def test_retries_run_out(tmp_path: Path) -> None:
    with pytest.raises(TaskError, match="2 of 2 tasks failed: 1: ValueError: bad item 1; 2: "):
        run_all(LocalExecutor(workers=1, resources=Resources(retries=2)), _tasks.always_fails,
                [1, 2])  # fmt: skip


def test_the_pool_size_follows_cpus_per_task(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    assert LocalExecutor(workers=8).processes(20) == 8
    assert LocalExecutor(workers=8, resources=Resources(cpus=3)).processes(20) == 2
    assert LocalExecutor(workers=8).processes(3) == 3
    assert LocalExecutor(workers=1).processes(20) == 1


def test_bad_resources_are_refused() -> None:
    with pytest.raises(ValueError, match="cpus per task must be > 0"):
        Resources(cpus=0)
    with pytest.raises(ValueError, match="retries must be >= 0"):
        Resources(retries=-1)
