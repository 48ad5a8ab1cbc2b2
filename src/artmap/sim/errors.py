"""Errors of the simulator: bad world / profile files and failures while simulating."""

from __future__ import annotations

from artmap.errors import ArtmapError, ConfigError


class SimulationError(ArtmapError):
    """A simulation that cannot run (e.g. objects that cannot be placed, no path)."""

    exit_code = 7


class WorldError(SimulationError, ConfigError):
    """An invalid world or sensor-profile file; the message names the field and the reason."""

    exit_code = 3
