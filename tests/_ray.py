"""A Ray on this machine for the tests that need one; skipped, with the reason, without Ray.

Import the fixture into a test module (``from tests._ray import local_ray``): one Ray per
module, 2 CPUs (two tasks at a time), stopped after the module. Ray's start takes seconds
of both cores: run these modules one at a time.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest


def ray_or_skip() -> Any:
    """The ``ray`` module, or a skip naming why it cannot be imported."""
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
    """``ray.init(num_cpus=2)``: a local cluster of two worker slots for the module."""
    ray = ray_or_skip()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()
