"""The executor Protocol, the per-task resources, the registry and the job loop."""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

from artmap.errors import ArtmapError

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")


class ParallelError(ArtmapError):
    """A parallel job that cannot run: a backend that cannot start, a cluster out of reach."""

    exit_code = 10


class TaskError(ParallelError):
    """Tasks of a job failed after their retries; the others finished and were written.

    Attributes:
        failures: ``(task label, cause)`` per failed task, in task order.
    """

    def __init__(self, failures: Sequence[tuple[str, str]], total: int) -> None:
        self.failures = tuple(failures)
        first = "; ".join(f"{label}: {cause}" for label, cause in self.failures[:3])
        more = f" (and {len(self.failures) - 3} more)" if len(self.failures) > 3 else ""
        super().__init__(
            f"{len(self.failures)} of {total} tasks failed: {first}{more}; the other tasks' "
            "results are written: rerun the same command to redo only the failed ones"
        )


@dataclass(frozen=True)
class Resources:
    """What one task needs and how often it may be tried again.

    Attributes:
        cpus: CPU cores reserved per task (Ray schedules by it; the local pool runs
            ``cores // cpus`` tasks at a time at most).
        memory_bytes: memory reserved per task [bytes] (Ray: a scheduling reservation, not a
            limit; the local pool ignores it); None: no reservation.
        retries: how many times a failed task is run again (an exception in the task, or its
            worker process dying) before the job reports it failed; 0: never.
        fresh_process: run every task in a process of its own (no state left by an earlier
            task in the same worker can change a result; costs one process start per task).
    """

    cpus: float = 1.0
    memory_bytes: int | None = None
    retries: int = 0
    fresh_process: bool = True

    def __post_init__(self) -> None:
        if not self.cpus > 0:
            raise ValueError(f"cpus per task must be > 0, got {self.cpus}")
        if self.memory_bytes is not None and self.memory_bytes <= 0:
            raise ValueError(f"memory per task must be > 0 bytes, got {self.memory_bytes}")
        if self.retries < 0:
            raise ValueError(f"retries must be >= 0, got {self.retries}")


@dataclass(frozen=True)
class Finished(Generic[R]):
    """One task's end: its index in the job's list and its result, or why it failed.

    Attributes:
        index: the task's position in the list given to :meth:`Executor.run`.
        result: the function's return value; None when it failed.
        error: the failure's cause in one line (after the retries); None on success.
        attempts: how many times the task was run (1: first try).
    """

    index: int
    result: R | None
    error: str | None = None
    attempts: int = 1


class Executor(Protocol):
    """Runs ``fn(item)`` for every item, each as a task; reports them as they finish."""

    #: the registry name (``local``, ``ray``)
    name: str
    #: the resources and retries of every task
    resources: Resources

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Finished[R]]:
        """Yield a :class:`Finished` for every item, in completion order.

        ``fn`` and the items must be picklable (by reference: a module-level function). A
        failure after the retries is yielded (``error`` set), not raised; a backend that
        cannot start raises :class:`ParallelError`.
        """
        ...


#: backend name -> ``"module:class"`` (imported only when chosen); every class takes
#: ``resources=`` and the keyword options of its own docstring
EXECUTORS: dict[str, str] = {
    "local": "artmap.parallel.local:LocalExecutor",
    "ray": "artmap.parallel.ray_backend:RayExecutor",
}


def make_executor(name: str, **options: Any) -> Executor:
    """The executor ``name`` of :data:`EXECUTORS`, built with ``options``.

    Raises:
        ParallelError: an unknown name (the message lists the known ones).
    """
    if name not in EXECUTORS:
        raise ParallelError(f"unknown executor {name!r}; known: {', '.join(EXECUTORS)}")
    module, _, cls = EXECUTORS[name].partition(":")
    built: Executor = getattr(importlib.import_module(module), cls)(**options)
    return built


def task_label(item: Any) -> str:
    """A task's name in messages: its ``label`` attribute, else its ``repr``."""
    label = getattr(item, "label", None)
    return label if isinstance(label, str) else repr(item)


def run_all(
    executor: Executor,
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    done: Callable[[T], R | None] | None = None,
    on_done: Callable[[R, int, int], None] | None = None,
) -> list[R]:
    """Run ``fn`` on every item with ``executor``; the results in item order.

    Args:
        done: the result of an item that finished in an earlier run (read and validated from
            its output), or None to run it; such items are not run again.
        on_done: called with (result, number done, number of items) as each result arrives
            (first the resumed ones, then in completion order).

    Raises:
        TaskError: some items failed after their retries (after all the others finished).
    """
    results: dict[int, R] = {}
    for i, item in enumerate(items):
        old = done(item) if done is not None else None
        if old is not None:
            results[i] = old
            if on_done:
                on_done(old, len(results), len(items))
    todo = [i for i in range(len(items)) if i not in results]
    if results:
        log.info("resuming: %d of %d tasks are done already", len(results), len(items))
    failures: dict[int, str] = {}
    for fin in executor.run(fn, [items[i] for i in todo]):
        index = todo[fin.index]
        if fin.error is not None or fin.result is None:
            failures[index] = fin.error or "no result"
            log.error("task %s failed (%d attempts): %s", task_label(items[index]),
                      fin.attempts, failures[index])  # fmt: skip
            continue
        if fin.attempts > 1:
            log.warning("task %s succeeded on attempt %d", task_label(items[index]), fin.attempts)
        results[index] = fin.result
        if on_done:
            on_done(fin.result, len(results), len(items))
    if failures:
        raise TaskError([(task_label(items[i]), failures[i]) for i in sorted(failures)], len(items))
    return [results[i] for i in range(len(items))]


def one_line(exc: BaseException) -> str:
    """An exception as ``Type: message`` on one line (the first line of the message)."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
