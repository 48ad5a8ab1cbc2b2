"""``artmap.Mapper``: the core pipeline plus configuration and saving.

The pipeline itself (:class:`artmap.core.pipeline.ArtifactsMapper`) is pure;
this facade adds what a tool needs around it: building from a validated
config, saving the map atomically with its effective config and the artmap
version, and periodic checkpoints on long runs.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from artmap.config import ArtmapConfig, IdentityConfig, config_to_dict
from artmap.core.artifact_map import ArtifactMap, Environment, utc_stamp
from artmap.core.pipeline import ArtifactsMapper, MapperStats
from artmap.core.types import Artifact
from artmap.errors import ArtmapError, OutputError

log = logging.getLogger(__name__)

#: a checkpoint is skipped while the time since the last one is below this many times the
#: last save's duration, so checkpoints take at most ~1/(1 + 9) of a run even on huge maps
CHECKPOINT_MAX_SHARE = 9.0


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
        if self.config.identity.occupancy_map:  # the map the robot is localized in
            from artmap.io.occupancy_map import read_occupancy

            self.set_static_map(read_occupancy(self.config.identity.occupancy_map))
        self._last_checkpoint = time.monotonic()
        self._checkpoint_frames = 0  # frames seen at the last checkpoint (or attempt)
        self._save_s = 0.0  # how long the last checkpoint took
        #: checkpoints that failed (logged, retried at the next interval)
        self.checkpoint_failures = 0
        #: where the last checkpoint that succeeded was written (None: none yet)
        self.last_checkpoint: Path | None = None
        #: frames seen when it was written
        self.last_checkpoint_frames = 0
        identity = self.config.identity
        #: (robot, session) written as every artifact's provenance (``identity``)
        self.source = (identity.robot, identity.session or utc_stamp())
        #: the map's environment (``identity``; None: unknown); a caller that knows the
        #: run's occupancy map may set it
        self.environment = environment_of(identity)

    def to_map(
        self,
        *,
        frame_id: str | None = None,
        config: dict | None = None,
        generator: str | None = None,
    ) -> ArtifactMap:
        from artmap._version import __version__

        return (
            super()
            .to_map(
                frame_id=frame_id or self.frame_id,
                config=config if config is not None else config_to_dict(self.config),
                generator=generator or f"artmap {__version__}",
            )
            .stamped(self.environment, self.source)
        )

    def save(self, path: str | Path) -> Path:
        """Write the stable map (merged if :meth:`finalize` ran) atomically to ``path``."""
        from artmap.io.map_yaml import save_map

        return save_map(self.to_map(), path)

    def checkpoint(self, path: str | Path, every_s: float, every_frames: int | None = None) -> bool:
        """Save to ``path`` when ``every_s`` seconds or ``every_frames`` frames passed.

        Frames count processed and skipped frames alike. A checkpoint is never
        fatal: a failed save (``OSError``, an :class:`ArtmapError`) is logged as
        one warning line, counted in :attr:`checkpoint_failures` and retried at
        the next interval; the file at ``path`` keeps the previous checkpoint
        (writes are atomic). Returns whether a checkpoint was written.
        """
        now = time.monotonic()
        seen = self.stats.frames + self.stats.frames_skipped
        since = now - self._last_checkpoint
        due = since >= every_s or (
            every_frames is not None and seen - self._checkpoint_frames >= every_frames
        )
        if not due or since < CHECKPOINT_MAX_SHARE * self._save_s:
            return False
        self._last_checkpoint, self._checkpoint_frames = now, seen
        try:
            self.save(path)
        except (OSError, ArtmapError) as exc:
            self.checkpoint_failures += 1
            log.warning(
                "checkpoint to %s failed (%s); retrying at the next interval",
                path, _cause(exc),
            )  # fmt: skip
            return False
        finally:
            self._save_s = time.monotonic() - now
        self.last_checkpoint, self.last_checkpoint_frames = Path(path), seen
        return True

    def save_final(self, path: str | Path, error: type[ArtmapError] = OutputError) -> Path:
        """:meth:`save` whose failure is one ``error`` line saying where the last checkpoint is."""
        try:
            return self.save(path)
        except (OSError, ArtmapError) as exc:
            if self.last_checkpoint is not None:
                kept = (
                    f"the last good checkpoint ({self.last_checkpoint_frames} frames) is "
                    f"{self.last_checkpoint}"
                )
            else:
                kept = "no checkpoint was written"
            raise error(f"cannot save the map to {path}: {_cause(exc)}; {kept}") from None


def environment_of(identity: IdentityConfig) -> Environment | None:
    """The environment ``identity`` names: ``environment`` (or the stem of ``occupancy_map``)
    with the occupancy map's SHA-256 when one is given; None when neither is set.

    Raises:
        MapFormatError: ``occupancy_map`` cannot be read.
    """
    if not identity.occupancy_map:
        return Environment(identity.environment) if identity.environment else None
    from artmap.io.occupancy_map import occupancy_sha256

    path = Path(identity.occupancy_map)
    return Environment(identity.environment or path.stem, occupancy_sha256(path))


def _cause(exc: BaseException) -> str:
    """One line for an ``OSError`` (its strerror and file) or any other error."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror + (f": {exc.filename}" if exc.filename else "")
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


__all__ = ["Artifact", "ArtifactMap", "Mapper", "MapperStats"]
