"""Errors of the recording adapters."""

from __future__ import annotations

from artmap.errors import ArtmapError


class RecordingError(ArtmapError):
    """A recording that cannot be read or mapped: missing topics, corrupt data, bad settings."""

    exit_code = 7


class TfLookupError(LookupError):
    """A transform the TF buffer cannot give (unknown frame, no path, outside the buffered time)."""
