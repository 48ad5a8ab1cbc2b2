"""The ``ray`` executor: one Ray task per item, on a cluster or on a Ray started for the job.

``pip install 'artmap[ray]'``; Ray is imported only when a job runs. Every node of an
existing cluster needs artmap (with the extras the tasks use) installed in the Python the
cluster runs, and the job's output folder on storage every node can write (the tasks
write their results themselves, as each finishes).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from artmap.errors import require
from artmap.parallel.base import Finished, ParallelError, Resources, one_line

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")


class RayExecutor:
    """Tasks on Ray: ``address`` None starts a local Ray for the job (and stops it after).

    Args:
        address: a running cluster (``ray://host:10001``, ``host:6379`` or ``auto``); None:
            a Ray on this machine with ``num_cpus`` cores, started and stopped by the job.
            When the process has initialised Ray itself already, that Ray is used as it is.
        num_cpus: the cores of a Ray started for the job (None: all of this machine's).
        resources: per task: ``cpus`` (Ray's ``num_cpus``), ``memory_bytes`` (Ray's
            ``memory``, a reservation the scheduler honours, not a limit), ``retries`` and
            ``fresh_process`` (Ray's ``max_calls=1``: one task per worker process).

    Retries: a task that raises is retried (Ray's ``retry_exceptions=True``), and so is one
    whose worker process died (a segfault, an OOM kill: Ray's ``max_retries``), up to
    ``resources.retries`` times; a node that is lost counts as a worker crash.
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        resources: Resources | None = None,
    ) -> None:
        self.address = address or None
        self.num_cpus = num_cpus
        self.resources = resources or Resources()

    def _connect(self, ray: Any) -> bool:
        """Connect to / start Ray; True when this call started it (and must stop it)."""
        if ray.is_initialized():
            return False
        try:
            ray.init(
                address=self.address,
                num_cpus=self.num_cpus if self.address is None else None,
                include_dashboard=False,
                logging_level=logging.WARNING,
            )
        except Exception as exc:  # ConnectionError, a bad address, no free ports, ...
            where = f"the Ray cluster at {self.address}" if self.address else "a local Ray"
            raise ParallelError(f"cannot start or reach {where}: {one_line(exc)}") from exc
        return True

    def _options(self) -> dict[str, Any]:
        r = self.resources
        opts: dict[str, Any] = {
            "num_cpus": r.cpus,
            "max_retries": r.retries,
            "retry_exceptions": True,
        }
        if r.memory_bytes is not None:
            opts["memory"] = int(r.memory_bytes)
        if r.fresh_process:
            opts["max_calls"] = 1
        return opts

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[Finished[R]]:
        if not items:
            return
        ray: Any = require("ray", "ray")
        started = self._connect(ray)
        try:
            remote = ray.remote(**self._options())(fn)
            pending = {remote.remote(item): i for i, item in enumerate(items)}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    i = pending.pop(ref)
                    yield self._finished(ray, ref, i)
        finally:
            if started:
                ray.shutdown()

    def _finished(self, ray: Any, ref: Any, index: int) -> Finished[Any]:
        """A finished task's result, or its cause of failure (after Ray's retries)."""
        try:
            return Finished(index, ray.get(ref), None, 1)
        except ray.exceptions.RayTaskError as exc:  # the task raised, on every attempt
            cause = exc.cause if getattr(exc, "cause", None) is not None else exc
            return Finished(index, None, one_line(cause), self.resources.retries + 1)
        except ray.exceptions.RayError as exc:  # its worker died on every attempt, ...
            return Finished(index, None, one_line(exc), self.resources.retries + 1)
