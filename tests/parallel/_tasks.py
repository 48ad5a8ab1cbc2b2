"""Task functions the executor tests run in worker processes (importable by reference)."""

from __future__ import annotations

import os
from pathlib import Path


def square(x: int) -> int:
    return x * x


def flaky(job: tuple[str, int, str]) -> tuple[int, int]:
    """``(marker, x, how)``: the first run of ``x`` creates ``marker`` and fails (``raise``:
    an exception; ``exit``: the worker process dies); later runs return (x * 10, pid)."""
    marker, x, how = job
    p = Path(marker)
    if how != "ok" and not p.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
        p.touch()
        if how == "exit":
            os._exit(3)
        raise RuntimeError(f"task {x} fails once")
    return x * 10, os.getpid()


def always_fails(x: int) -> int:
    raise ValueError(f"bad item {x}")
