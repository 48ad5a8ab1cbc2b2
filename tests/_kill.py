"""Helpers for the ``kill -9`` tests: run ``artmap`` in a subprocess, kill it at a chosen moment."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Callable

_MAIN = "import sys; from artmap.cli.main import main; sys.argv[0] = 'artmap'; main()"


def artmap_process(*args: str) -> subprocess.Popen:
    """``artmap ARGS`` in a subprocess (stdout dropped, stderr piped)."""
    return subprocess.Popen(
        [sys.executable, "-c", _MAIN, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )


def kill_9_when(proc: subprocess.Popen, ready: Callable[[], bool], limit_s: float = 300) -> None:
    """SIGKILL ``proc`` as soon as ``ready()``; fails if it ends first.

    ``limit_s`` is a safety net for a hung run, not a speed goal.
    """
    try:
        deadline = time.monotonic() + limit_s
        while not ready():
            assert proc.poll() is None, "the run ended before it was ready to be killed"
            assert time.monotonic() < deadline, "the run did not get ready in time"
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before the kill"
        proc.send_signal(signal.SIGKILL)
        assert proc.wait() == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
