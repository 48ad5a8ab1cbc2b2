"""Errors of the perception adapters."""

from __future__ import annotations

from artmap.errors import ArtmapError


class PerceptionError(ArtmapError):
    """A segmentation model or names file that cannot be used.

    Raised for a missing or corrupt model file, a model whose inputs or outputs
    do not have a layout this package can interpret, or an unreadable names
    file. The message always names the file and the problem. Bad images raise
    :class:`artmap.errors.InputError`, bad option values
    :class:`artmap.errors.ConfigError`.
    """

    exit_code = 7
