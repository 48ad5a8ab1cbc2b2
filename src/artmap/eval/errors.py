"""Errors of the evaluation."""

from __future__ import annotations

from artmap.errors import ArtmapError


class EvaluationError(ArtmapError, ValueError):
    """A ground-truth file that cannot be read, or inputs that cannot be evaluated."""

    exit_code = 8
