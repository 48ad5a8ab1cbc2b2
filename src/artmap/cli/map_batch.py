"""``artmap map`` of several recordings: one task per recording, each into its own folder;
and the steps a mapping of one recording shares with it (the occupancy grid, ``run.json``).

The recordings come as a list, a folder of recordings, or a glob (:func:`expand_recordings`);
recording ``NAME`` is mapped into ``OUT/NAME/`` exactly as ``artmap map NAME --out
OUT/NAME`` would (same config, same segmenter, same files), in the local process pool or
on Ray (:mod:`artmap.parallel`). A recording whose folder holds a complete ``run.json``
of that recording is not mapped again (a killed job rerun with the same ``--out`` goes on).
"""

from __future__ import annotations

import glob
import json
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from artmap.errors import InputError

log = logging.getLogger(__name__)

#: file names a folder of recordings is searched for (a ROS 2 bag: a folder with metadata.yaml)
RECORDING_SUFFIXES = (".bag", ".mcap", ".db3")


def write_occupancy(recording: Path, out: Path, map_frame: str) -> tuple[str, Path] | None:
    """The recording's latest /map grid as ``out/occupancy.yaml`` + ``.pgm``; (topic, yaml)."""
    import logging

    from artmap.io.occupancy_map import save_occupancy
    from artmap.io.recording import RecordingError
    from artmap.io.recording.occupancy import occupancy_from_recording

    log = logging.getLogger("artmap.map")
    try:
        found = occupancy_from_recording(recording)
    except RecordingError as exc:  # the map is written already: a bad /map only costs the grid
        log.warning("occupancy map not written: %s", exc)
        return None
    if found is None:
        return None
    topic, grid = found
    if grid.frame_id != map_frame:
        log.warning(
            "%s is in frame %r, the artifacts in %r: the UI draws them over each other as if "
            "the frames were the same", topic, grid.frame_id, map_frame,
        )  # fmt: skip
    return topic, save_occupancy(grid, out / "occupancy.yaml")


def run_info(
    recording: Path, rec_cfg: Any, result: Any, occupancy: tuple[str, Path] | None
) -> dict[str, Any]:
    """``run.json``'s record of a mapping (without the wall time)."""
    p = result.progress
    return {
        "command": "map",
        "recording": str(recording),
        "topics": result.topics.model_dump(),
        "recording_config": rec_cfg.model_dump(),
        "images": p.images,
        "processed": p.processed,
        "skipped": p.skipped,
        "notes": p.notes,
        "stats": result.stats,
        "corrupt_chunks": dict(vars(result.chunk_report)) if result.chunk_report else None,
        "checkpoint_failures": result.checkpoint_failures,
        "reader_process_cpu_s": result.reader_process_cpu_s,
        "occupancy_map": None if occupancy is None else str(occupancy[1]),
    }


def _is_bag_folder(p: Path) -> bool:
    return p.is_dir() and (p / "metadata.yaml").is_file()


def _in_folder(folder: Path) -> list[Path]:
    """The recordings directly inside ``folder`` (files by suffix, ROS 2 bag folders)."""
    return sorted(
        p
        for p in folder.iterdir()
        if (p.is_file() and p.suffix in RECORDING_SUFFIXES) or _is_bag_folder(p)
    )


def expand_recordings(paths: Sequence[Path]) -> tuple[list[Path], bool]:
    """The recordings ``paths`` name, in order, repeats dropped; and whether they are a batch
    (several, a folder of recordings, or a glob) rather than one recording named alone.

    A ROS 2 bag folder (``metadata.yaml`` inside) is one recording; any other folder stands
    for the recordings in it; a path that does not exist but holds ``*``, ``?`` or ``[`` is
    a glob.

    Raises:
        InputError: a glob or folder without recordings (one line naming it).
    """
    found: list[Path] = []
    batch = len(paths) > 1
    for p in paths:
        if not p.exists() and any(c in str(p) for c in "*?["):
            hits = [Path(h) for h in sorted(glob.glob(str(p)))]
            if not hits:
                raise InputError(f"{p}: no file or folder matches this pattern")
            found += hits
            batch = True
        elif p.is_dir() and not _is_bag_folder(p):
            inside = _in_folder(p)
            if not inside:
                raise InputError(
                    f"{p}: a folder with no recordings in it (.bag, .mcap, .db3 files or ROS 2 "
                    "bag folders)"
                )
            found += inside
            batch = True
        else:
            found.append(p)
    return list(dict.fromkeys(found)), batch


def output_folders(recordings: Sequence[Path], out: Path) -> list[Path]:
    """``out/<stem>`` per recording (``out/<file name>`` where two stems are the same)."""
    stems = [r.stem if r.is_file() else r.name for r in recordings]
    return [
        out / (stem if stems.count(stem) == 1 else r.name)
        for r, stem in zip(recordings, stems, strict=True)
    ]


@dataclass(frozen=True)
class MapJob:
    """One recording to map: everything a worker needs (picklable)."""

    recording: Path
    out: Path
    config: Any  # ArtmapConfig
    segmenter: tuple[Any, ...]  # make_segmenter's arguments
    markers: bool = True
    max_frames: int | None = None

    @property
    def label(self) -> str:
        return str(self.recording)


def map_one(job: MapJob) -> dict[str, Any]:
    """Map one recording into ``job.out`` (runs in a worker); returns its run.json."""
    from artmap.cli.segment import make_segmenter
    from artmap.io.output import writable_folder, write_run_files
    from artmap.io.recording import map_recording
    from artmap.mapper import Mapper

    t0 = time.perf_counter()
    cfg, rec_cfg = job.config, job.config.recording
    writable_folder(job.out)
    result = map_recording(
        job.recording,
        mapper=Mapper(cfg, frame_id=rec_cfg.frames.map),
        segmenter=make_segmenter(*job.segmenter),
        recording=rec_cfg,
        out_map=job.out / "artifacts.yaml",
        markers=job.out / "markers.mcap" if job.markers else None,
        max_frames=job.max_frames,
        prefetch_process=False,  # the recordings are mapped in parallel already
    )
    occupancy = write_occupancy(job.recording, job.out, rec_cfg.frames.map)
    info = {**run_info(job.recording, rec_cfg, result, occupancy),
            "artifacts": len(result.artifacts), "wall_s": time.perf_counter() - t0}  # fmt: skip
    write_run_files(job.out, cfg, info)  # run.json last: the job's mark of a finished map
    return info


def done_before(job: MapJob) -> dict[str, Any] | None:
    """The run.json of an earlier, complete mapping of ``job.recording`` into ``job.out``
    (valid JSON of that recording, with its wall time and its artifacts.yaml); else None."""
    try:
        info = json.loads((job.out / "run.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    complete = (
        isinstance(info, dict)
        and info.get("recording") == str(job.recording)
        and "wall_s" in info
        and (job.out / "artifacts.yaml").is_file()
    )
    return {**info, "resumed": True} if complete else None


def map_many(jobs: Sequence[MapJob], executor: Any, on_done: Any = None) -> list[dict[str, Any]]:
    """Map every job with ``executor`` (finished ones skipped); their run.json, in order."""
    from artmap.parallel import run_all

    return run_all(executor, map_one, jobs, done=done_before, on_done=on_done)
