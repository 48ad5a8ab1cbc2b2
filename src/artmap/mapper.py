"""``artmap.Mapper``: the core pipeline plus configuration and saving.

The pipeline itself (:class:`artmap.core.pipeline.ArtifactsMapper`) is pure;
this facade adds what a tool needs around it: building from a validated
config, saving the map atomically with its effective config and the artmap
version, and periodic checkpoints on long runs.
"""

from __future__ import annotations

import time
from pathlib import Path

from artmap.config import ArtmapConfig, config_to_dict
from artmap.core.artifact_map import ArtifactMap
from artmap.core.pipeline import ArtifactsMapper, MapperStats
from artmap.core.types import Artifact


class Mapper(ArtifactsMapper):
    """The artifacts mapper with ``save`` / ``checkpoint``.

    Args:
        config: an :class:`ArtmapConfig` (defaults from the paper when omitted).
        frame_id: the map frame name written to the map file.
    """

    def __init__(self, config: ArtmapConfig | None = None, *, frame_id: str = "map") -> None:
        self.config = config or ArtmapConfig()
        self.frame_id = frame_id
        super().__init__(self.config.to_params())
        self._last_checkpoint = time.monotonic()

    def to_map(
        self,
        *,
        frame_id: str | None = None,
        config: dict | None = None,
        generator: str | None = None,
    ) -> ArtifactMap:
        from artmap import __version__

        return super().to_map(
            frame_id=frame_id or self.frame_id,
            config=config if config is not None else config_to_dict(self.config),
            generator=generator or f"artmap {__version__}",
        )

    def save(self, path: str | Path) -> Path:
        """Write the stable map (merged if :meth:`finalize` ran) atomically to ``path``."""
        from artmap.io.map_yaml import save_map

        return save_map(self.to_map(), path)

    def checkpoint(self, path: str | Path, every_s: float) -> bool:
        """Save to ``path`` if ``every_s`` seconds passed since the last checkpoint."""
        now = time.monotonic()
        if now - self._last_checkpoint < every_s:
            return False
        self.save(path)
        self._last_checkpoint = now
        return True


__all__ = ["Artifact", "ArtifactMap", "Mapper", "MapperStats"]
