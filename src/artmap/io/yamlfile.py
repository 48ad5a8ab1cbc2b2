"""Reading YAML files safely, with one clear error naming the file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from artmap.errors import ArtmapError


def read_yaml_file(path: str | Path, error: type[ArtmapError], what: str) -> Any:
    """Parse a YAML file with the safe loader.

    Args:
        path: the file; error: the exception class to raise; what: the file's role
            in messages ("map", "config", "ground truth").

    Raises:
        error: the file cannot be read, or is not valid YAML.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"cannot read {what} {p}: {exc.strerror or exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{what} {p} is not valid YAML: {exc}") from None
