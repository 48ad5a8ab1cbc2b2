"""Run independent tasks in parallel: one executor Protocol, backends in a registry.

An *executor* runs a picklable function on every item of a list and reports each result as
it finishes (:class:`Executor`). The backends are named in :data:`EXECUTORS`:

- ``local`` (:class:`artmap.parallel.local.LocalExecutor`): worker processes on this
  machine (``concurrent.futures``), or this process with one worker. The default.
- ``ray`` (:class:`artmap.parallel.ray_backend.RayExecutor`): tasks on a Ray cluster, an
  existing one (its address) or one started on this machine for the job;
  ``pip install 'artmap[ray]'``, imported only when used.

:func:`run_all` adds what every job needs on top of an executor: tasks whose result is
already on disk are skipped (resume), failures are collected and reported together after
the other tasks finished, and a callback sees every result in completion order.

The package depends on the standard library and :mod:`artmap.errors` only, so the simulator
(``artmap.sim``) and the command line (``artmap.cli``) both use it.
"""

from __future__ import annotations

from artmap.parallel.base import (
    EXECUTORS,
    Executor,
    Finished,
    ParallelError,
    Resources,
    TaskError,
    make_executor,
    run_all,
    task_label,
)

__all__ = [
    "EXECUTORS",
    "Executor",
    "Finished",
    "ParallelError",
    "Resources",
    "TaskError",
    "make_executor",
    "run_all",
    "task_label",
]
