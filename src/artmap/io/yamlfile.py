"""Reading YAML files safely, with one clear error naming the file.

The one reader path of every file a user hands artmap (maps, configs, ground
truth, worlds, sensor profiles, recording configs, names files): a missing or
unreadable file, bytes that are not UTF-8 (a binary file, a Latin-1 export) and
text that is not YAML each raise the caller's :class:`~artmap.errors.ArtmapError`
subclass with one line naming the file and the cause.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from artmap.errors import ArtmapError

SAFE_LOADER: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""The safe loader, in C (libyaml) when PyYAML has it: about 5x faster on large maps."""


def read_text_file(path: str | Path, error: type[ArtmapError], what: str) -> str:
    """The UTF-8 text of a file.

    Raises:
        error: the file cannot be read (named with the OS's reason), or is not UTF-8 text.
    """
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} {p} is not UTF-8 text (byte {exc.start}: 0x{exc.object[exc.start]:02x}); "
            "is it the right file?"
        ) from None
    except OSError as exc:
        raise error(f"cannot read {what} {p}: {exc.strerror or exc}") from None


def yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error as one line: the problem and where (``line L, column C``)."""
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        context = f" ({exc.context})" if exc.context else ""
        return f"{exc.problem}{where}{context}"
    return " ".join(str(exc).split())


def parse_yaml_text(text: str, error: type[ArtmapError], what: str) -> Any:
    """Parse YAML text with the safe loader; ``what`` names it in messages ("map m.yaml").

    Raises:
        error: the text is not valid YAML (or nests too deeply to parse).
    """
    try:
        return yaml.load(text, Loader=SAFE_LOADER)  # a safe loader (C or Python)
    except yaml.YAMLError as exc:
        raise error(f"{what} is not valid YAML: {yaml_problem(exc)}") from None
    except RecursionError:
        raise error(f"{what} is not valid YAML: nested too deeply") from None


def read_yaml_file(path: str | Path, error: type[ArtmapError], what: str) -> Any:
    """Parse a YAML file with the safe loader.

    Args:
        path: the file; error: the exception class to raise; what: the file's role
            in messages ("map", "config", "ground truth").

    Raises:
        error: the file cannot be read, is not UTF-8 text, or is not valid YAML.
    """
    return parse_yaml_text(read_text_file(path, error, what), error, f"{what} {Path(path)}")
