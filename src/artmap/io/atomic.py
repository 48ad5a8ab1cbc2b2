"""Atomic file writes: a crash never leaves a truncated file behind.

A rewritten file keeps its previous permission bits; a new one gets
``0o666 & ~umask``, as ``open()`` would give it. A failed write (a full disk,
a read-only folder) leaves the old file as it was and no temp file behind.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import shutil
import stat
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)


def atomic_write_text(path: str | Path, text: str, *, backup: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically: temp file in the same folder, fsync, rename.

    Readers see either the old file or the new one, never a mix. With
    ``backup=True`` the previous version is kept as ``path + "~"``.

    Returns:
        The path written.
    """
    return atomic_write_bytes(path, text.encode("utf-8"), backup=backup)


def atomic_write_bytes(path: str | Path, data: bytes, *, backup: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically, like :func:`atomic_write_text`."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(target)
    fd, tmp = _create_temp(target, ".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            _keep_mode(target, fh.fileno())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if backup and target.exists():
            _backup(target)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(target.parent)
    return target


def _create_temp(target: Path, suffix: str) -> tuple[int, str]:
    """A new, empty ``.<name>.<random><suffix>`` next to ``target``, opened for writing.

    Created with mode 0o666 so that the kernel applies the umask (``mkstemp``
    would make it 0o600 whatever the umask).
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = target.parent / f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}{suffix}"
        try:
            return os.open(tmp, flags, 0o666), str(tmp)
        except FileExistsError:  # pragma: no cover - 2^32 names
            continue
    raise FileExistsError(f"no free temp file name next to {target}")  # pragma: no cover


def remove_stale_temps(target: Path) -> list[Path]:
    """Remove the temp files of ``target`` that killed writers left (their PID is gone).

    A temp file of a process still running (another writer of the same file) is kept;
    one named without a PID (written before PIDs were added) is left alone too.
    Returns what was removed (each logged)."""
    removed = []
    for tmp in target.parent.glob(f".{target.name}.*-*.tmp"):
        pid = tmp.name[len(target.name) + 2 :].split("-", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
            removed.append(tmp)
            log.info("removed %s, left by a writer that was killed", tmp)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it runs
        return True
    return True


def _keep_mode(target: Path, fd: int) -> None:
    """Give the open temp file ``fd`` the permission bits of ``target``, if it exists."""
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        return  # a new file: the umask decided
    with contextlib.suppress(OSError):  # a file system without modes
        os.fchmod(fd, mode)


def _backup(target: Path) -> None:
    """Copy the current version to ``target~`` (itself atomically): the target never disappears.

    A failed copy (a full disk) removes its partial temp file and raises.
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".bak", dir=target.parent)
    os.close(fd)
    try:
        shutil.copy2(target, tmp)  # the permission bits too
        os.replace(tmp, target.with_name(target.name + "~"))
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if not isinstance(exc, FileNotFoundError) or target.exists():
            raise
        # else the target vanished meanwhile: nothing to back up


def _fsync_dir(folder: Path) -> None:
    """Persist the rename itself (POSIX); a no-op where directories cannot be opened."""
    try:
        dfd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(dfd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(dfd)
