"""A Ray on this machine (2 CPUs) for the module that asks for it; skipped without Ray."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest


def ray_or_skip() -> Any:
    try:
        import ray
    except Exception as exc:  # not installed, or installed but unloadable
        pytest.skip(
            f"ray cannot be imported ({type(exc).__name__}: {exc}); the Ray backend's tests "
            "need it: pip install -e '.[ray]'"
        )
    return ray


@pytest.fixture(scope="module")
def local_ray() -> Iterator[Any]:
    """``ray.init(num_cpus=2)``: two workers at a time, stopped after the module."""
    ray = ray_or_skip()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()
