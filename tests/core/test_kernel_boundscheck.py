"""The kernel fuzz tests again, compiled with ``NUMBA_BOUNDSCHECK=1`` (issue 10).

With bounds checks an out-of-bounds index raises ``IndexError`` instead of
silently corrupting memory, so a kernel bug the unchecked run survives by luck
fails here. The run uses its own ``NUMBA_CACHE_DIR``: the bounds-checked
machine code must not replace the cached production kernels.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

MODULES = ["tests/core/test_kernel_safety.py", "tests/core/test_estimation.py"]
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(
    os.environ.get("NUMBA_BOUNDSCHECK") == "1", reason="already running bounds-checked"
)
def test_kernel_fuzz_suite_passes_with_numba_boundscheck(tmp_path: Path) -> None:
    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *MODULES],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert " passed" in proc.stdout
