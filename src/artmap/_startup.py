"""Start-up of a mapping run: two costs paid once before the first frame (issue 16).

Neither changes a result; both only move or skip work.

* **The cyclic garbage collector paused during start-up** (:func:`gc_paused`). Importing
  numpy, numba, pydantic and the CLI, building the config and the mapper allocate about a
  million objects that all live on; the collections this triggers (about 300 young, 30
  middle and 2 full ones before the first frame) free nothing and cost ~0.15 s CPU. The
  pauses nest; when the last one ends, the objects allocated so far are moved to the
  permanent generation (``gc.freeze``: otherwise the next young collection would examine
  them all) and the collector runs again, if it ran before the first pause (a program
  that disabled it keeps it disabled). A reference cycle made during a pause is then never
  collected; start-up makes none worth the name. ``artmap`` pauses it while its
  modules are imported and its commands registered, ``artmap map`` while it builds the
  mapper, and the thread below while it works.
* **numba's CPU target set up in a background thread** (:func:`warm_numba`): the first
  numba kernel of a process, cached or not, first loads numba's typing and lowering
  registries (importing ``numba.np.arraymath``, and through numba's BLAS check
  ``scipy.linalg``): ~0.4 s CPU before the first frame can be mapped. Started when the
  recording's reading starts, it runs while this process reads the recording's occupancy
  map and waits for the first frame. It holds numba's compiler lock while it works, so a
  kernel called meanwhile waits for it and then finds the target ready; the set-up is
  numba's own (``refresh``, idempotent), done once a process.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import threading
from collections.abc import Iterator

log = logging.getLogger(__name__)

_lock = threading.Lock()
#: gc_paused blocks running
_depth = 0
#: whether the collector ran when the outermost pause began
_was_enabled = False
#: the warm-up thread, once started (one a process)
_warm: threading.Thread | None = None


@contextlib.contextmanager
def gc_paused() -> Iterator[None]:
    """The cyclic garbage collector paused while the block runs (see the module)."""
    global _depth, _was_enabled
    with _lock:
        if _depth == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _was_enabled:
                gc.freeze()  # what the block left behind is never examined again
                gc.enable()


def warm_numba() -> None:
    """Set numba's CPU target up in a daemon thread (the first call of a process only)."""
    global _warm
    with _lock:
        if _warm is not None:
            return
        _warm = threading.Thread(target=_set_up_numba, name="artmap-numba-set-up", daemon=True)
    _warm.start()


def wait_numba() -> None:
    """Wait for the thread of :func:`warm_numba` if it still runs (before a fork, or before
    a check that no other thread runs)."""
    thread = _warm
    if thread is not None and thread.is_alive():
        thread.join()


def _set_up_numba() -> None:
    try:
        with gc_paused():
            from numba.core.compiler_lock import global_compiler_lock
            from numba.core.registry import cpu_target

            with global_compiler_lock:
                cpu_target.target_context.refresh()
    except Exception as exc:  # the first kernel then sets the target up itself
        log.debug("numba's target set-up ahead of the first kernel failed: %s", exc)
