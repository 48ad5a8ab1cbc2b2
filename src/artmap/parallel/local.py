"""The ``local`` executor: worker processes on this machine (the default backend)."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import TypeVar

from artmap.parallel.base import Finished, Resources, one_line

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")


class LocalExecutor:
    """Tasks in up to ``workers`` processes of this machine; one worker: in this process.

    Args:
        workers: processes at most (also capped by the items, and by the cores divided by
            ``resources.cpus``).
        resources: per-task CPUs and retries (``memory_bytes`` is not enforced locally).

    A task that raises is run again while it has retries left. A worker process that dies
    (a segfault, the kernel's OOM killer) breaks the process pool: every task that was
    still in it counts one failed attempt, and those with retries left run again on a new
    pool. In this process (one worker) a crash ends the job, as it would a serial run.
    """

    name = "local"

    def __init__(self, workers: int = 2, resources: Resources | None = None) -> None:
        self.workers = max(1, int(workers))
        self.resources = resources or Resources()

    def processes(self, n_items: int) -> int:
        """How many worker processes a job of ``n_items`` tasks gets."""
        cores = os.cpu_count() or 1
        by_cpus = max(1, int(cores // self.resources.cpus))
        return max(1, min(self.workers, n_items, cores, by_cpus))

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Finished[R]]:
        if self.processes(len(items)) == 1:
            yield from self._serial(fn, items)
        else:
            yield from self._pool(fn, items)

    def _serial(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Finished[R]]:
        for i, item in enumerate(items):
            for attempt in range(1, self.resources.retries + 2):
                try:
                    result = fn(item)
                except Exception as exc:
                    if attempt > self.resources.retries:
                        yield Finished(i, None, one_line(exc), attempt)
                    else:
                        log.warning("task %d failed (%s); trying again", i, one_line(exc))
                    continue
                yield Finished(i, result, None, attempt)
                break

    def _pool(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Finished[R]]:
        attempts = [0] * len(items)
        todo = list(range(len(items)))
        while todo:
            # max_tasks_per_child=1: a task's results never depend on what ran before it in
            # the same worker (the guarantee of a serial run of separate commands)
            per_child = 1 if self.resources.fresh_process else None
            with ProcessPoolExecutor(
                max_workers=self.processes(len(todo)), max_tasks_per_child=per_child
            ) as pool:
                todo = yield from self._drain(pool, fn, items, todo, attempts)

    def _drain(
        self,
        pool: ProcessPoolExecutor,
        fn: Callable[[T], R],
        items: Sequence[T],
        todo: list[int],
        attempts: list[int],
    ) -> Generator[Finished[R], None, list[int]]:
        """Run ``todo`` on ``pool`` (retrying exceptions); returns the items a broken pool
        left to run again on a new one."""
        pending: dict[Future[R], int] = {}

        again: list[int] = []

        def submit(i: int) -> None:
            try:
                pending[pool.submit(fn, items[i])] = i
            except BrokenProcessPool:  # broken by another task's worker: on the next pool
                again.append(i)
                return
            attempts[i] += 1

        for i in todo:
            submit(i)
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = pending.pop(fut)
                exc = fut.exception()
                if exc is None:
                    yield Finished(i, fut.result(), None, attempts[i])
                elif attempts[i] > self.resources.retries:
                    yield Finished(i, None, one_line(exc), attempts[i])
                elif isinstance(exc, BrokenProcessPool):
                    again.append(i)
                else:
                    log.warning("task %d failed (%s); trying again", i, one_line(exc))
                    submit(i)
        if again:
            log.warning("a worker process died; %d tasks run again on a new pool", len(again))
        return sorted(again)
