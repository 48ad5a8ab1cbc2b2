"""artmap._startup: the collector paused during start-up, numba's target set up ahead of
the first kernel (issue 16); neither changes a result."""

from __future__ import annotations

import gc
import subprocess
import sys

import pytest

from artmap import _startup


@pytest.fixture
def collector_on():
    was = gc.isenabled()
    gc.enable()
    yield
    if not was:
        gc.disable()


def test_gc_paused_nests_and_restores_the_collector(collector_on) -> None:
    with _startup.gc_paused():
        assert not gc.isenabled()
        with _startup.gc_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # the outer pause still holds
    assert gc.isenabled()


def test_gc_paused_keeps_a_disabled_collector_disabled(collector_on) -> None:
    gc.disable()
    with _startup.gc_paused():
        pass
    assert not gc.isenabled()


def test_gc_paused_ends_on_an_error(collector_on) -> None:
    with pytest.raises(ValueError), _startup.gc_paused():
        raise ValueError("x")
    assert gc.isenabled()


def test_warm_numba_sets_the_target_up_once_and_a_kernel_runs_after() -> None:
    code = (
        "import gc, threading\n"
        "from artmap import _startup\n"
        "_startup.warm_numba(); _startup.warm_numba()\n"
        "print(threading.active_count())\n"
        "_startup.wait_numba()\n"
        "import sys\n"
        "print('numba.np.arraymath' in sys.modules, gc.isenabled(), threading.active_count())\n"
        "import numba, numpy as np\n"
        "f = numba.njit(lambda a: a.sum() * 2.0)\n"
        "print(f(np.arange(4.0)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = out.stdout.split("\n")
    assert lines[0] == "2"  # one set-up thread, however often it is asked for
    # the registries loaded (arraymath is one), the collector back on, the thread done
    assert lines[1].split() == ["True", "True", "1"]
    assert lines[2] == "12.0"
