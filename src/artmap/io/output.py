"""Output folders and files: refuse an unwritable folder before the work, one line on failure.

Commands call :func:`writable_folder` on their output folder before they start (so
``artmap demo --out /read-only`` fails at once, not after minutes of simulation) and
write inside :func:`writing`, which turns an ``OSError`` (a full disk, a folder made
read-only meanwhile) into :class:`artmap.errors.OutputError` naming the path.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from artmap.errors import OutputError


def cannot_write(path: str | Path, exc: OSError) -> OutputError:
    """``cannot write PATH: <the OS's reason>`` as an :class:`OutputError`."""
    return OutputError(f"cannot write {path}: {exc.strerror or exc}")


def writable_folder(folder: str | Path) -> Path:
    """Create ``folder`` (and its parents) and check a file can be created in it.

    Raises:
        OutputError: naming the folder and the reason (read-only, a parent is a file,
            a virtual file system such as /proc, no permission).
    """
    p = Path(folder)
    with writing(p):
        _probe(p)
    return p


def writable_parent(path: str | Path) -> Path:
    """:func:`writable_folder` for the folder of a file ``path``; errors name the file."""
    p = Path(path)
    with writing(p):
        _probe(p.parent)
    return p


def _probe(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    fd, probe = tempfile.mkstemp(prefix=".artmap-write-check-", dir=folder)
    os.close(fd)
    os.unlink(probe)


@contextlib.contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Turn an ``OSError`` raised inside the block into ``OutputError`` naming ``path``."""
    try:
        yield
    except OutputError:
        raise
    except OSError as exc:
        raise cannot_write(path, exc) from None
