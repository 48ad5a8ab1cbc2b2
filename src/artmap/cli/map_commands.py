"""``artmap map RECORDING``: map a ROS 1 / ROS 2 / MCAP recording offline.

Writes ``artifacts.yaml`` (checkpointed while running), ``markers.mcap``
(``visualization_msgs/MarkerArray`` over time, for Foxglove or bag playback
into rviz), ``config.yaml`` and ``run.json`` into ``--out``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from artmap import _startup
from artmap.cli.map_batch import MapJob, expand_recordings, map_many, output_folders
from artmap.cli.map_batch import run_info as _run_info
from artmap.cli.map_batch import write_occupancy as _write_occupancy
from artmap.cli.parallel_options import (
    CpusPerTaskOpt,
    MemoryPerTaskOpt,
    RayOpt,
    RetriesOpt,
    executor_from_options,
)
from artmap.cli.segment import (
    ClassesOpt,
    ConfOpt,
    IouOpt,
    ModelOpt,
    NamesOpt,
    ProvidersOpt,
    make_segmenter,
    segmenter_help,
)
from artmap.cli.shared_options import (
    OutFolderOpt,
    print_on,
    reads_recording,
    recording_topics,
)

#: where the command prints (``register`` sets the CLI's console)
console = Console()
err_console = Console(stderr=True)

SegmenterOpt = Annotated[str, typer.Option("--segmenter", help=segmenter_help(recordings=True))]
ConfigOpt = Annotated[Path | None, typer.Option("--config", "-c", help="artmap config YAML.")]
IdsTopicOpt = Annotated[
    str | None, typer.Option(help="Instance-id image topic (instance-ids segmenter).")
]
LabelsTopicOpt = Annotated[
    str | None, typer.Option(help="Instance labels topic (std_msgs/String JSON).")
]
MapFrameOpt = Annotated[str | None, typer.Option(help="Fixed frame [map].")]
BaseFrameOpt = Annotated[str | None, typer.Option(help="Robot base frame [base_link].")]
CameraFrameOpt = Annotated[
    str | None, typer.Option(help="Camera optical frame (default: header frame_id).")
]
LidarFrameOpt = Annotated[str | None, typer.Option(help="Lidar frame (default: header frame_id).")]
DepthToleranceOpt = Annotated[
    float | None, typer.Option(min=0.0, help="Depth-image matching tolerance [s].")
]
LidarToleranceOpt = Annotated[
    float | None, typer.Option(min=0.0, help="Lidar-image matching tolerance [s].")
]
MotionCompensationOpt = Annotated[
    bool | None,
    typer.Option(
        "--motion-compensation/--no-motion-compensation",
        help="Compensate the robot's motion between lidar and image stamps via TF.",
    ),
]
CheckpointEveryOpt = Annotated[
    float | None, typer.Option(min=0.1, help="Checkpoint period [s, wall clock; 10].")
]
CheckpointFramesOpt = Annotated[
    int | None, typer.Option(min=1, help="Also checkpoint every N frames [100].")
]
MarkersOpt = Annotated[bool, typer.Option("--markers/--no-markers", help="Write markers.mcap.")]
MaxFramesOpt = Annotated[int | None, typer.Option(min=1, help="Stop after N images.")]
StrictOpt = Annotated[
    bool,
    typer.Option("--strict", help="Exit non-zero (7) when the recording has corrupt chunks."),
]
RecordingsArg = Annotated[
    list[Path],
    typer.Argument(
        help="Recordings: a ROS 1 .bag, a ROS 2 bag folder (or .db3), an .mcap; several, a "
        "folder of them or a glob map each into OUT/<name>/.",
        show_default=False,
    ),
]
MapWorkersOpt = Annotated[
    int, typer.Option(min=1, help="Worker processes for several recordings (one per recording).")
]
PrefetchProcessOpt = Annotated[
    bool | None,
    typer.Option(
        "--prefetch-process/--no-prefetch-process",
        help="Read and decode the recording (and run the instance-ids segmenter) in a second "
        "process while this one maps; the same map. Default: on with 2+ cores.",
        show_default=False,
    ),
]
ListTopicsOpt = Annotated[
    bool, typer.Option("--list-topics", help="List the recording's topics and exit.")
]


def register(app: typer.Typer, console_: Console | None = None) -> None:
    """Add ``artmap map`` to ``app``; it prints on ``console_`` (default: its own console)."""
    print_on(__name__, console_)
    app.command("map")(map_command)


@reads_recording
def map_command(
    recordings: RecordingsArg,
    out: OutFolderOpt = Path("artmap-map"),
    config: ConfigOpt = None,
    ids_topic: IdsTopicOpt = None,
    labels_topic: LabelsTopicOpt = None,
    map_frame: MapFrameOpt = None,
    base_frame: BaseFrameOpt = None,
    camera_frame: CameraFrameOpt = None,
    lidar_frame: LidarFrameOpt = None,
    depth_tolerance: DepthToleranceOpt = None,
    lidar_tolerance: LidarToleranceOpt = None,
    motion_compensation: MotionCompensationOpt = None,
    checkpoint_every: CheckpointEveryOpt = None,
    checkpoint_frames: CheckpointFramesOpt = None,
    markers: MarkersOpt = True,
    max_frames: MaxFramesOpt = None,
    strict: StrictOpt = False,
    prefetch_process: PrefetchProcessOpt = None,
    list_topics: ListTopicsOpt = False,
    segmenter: SegmenterOpt = "onnx",
    model: ModelOpt = None,
    names: NamesOpt = None,
    classes: ClassesOpt = None,
    conf: ConfOpt = 0.25,
    iou: IouOpt = 0.45,
    providers: ProvidersOpt = None,
    workers: MapWorkersOpt = 2,
    ray: RayOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
    memory_per_task: MemoryPerTaskOpt = None,
    retries: RetriesOpt = 0,
    **reading: Any,  # RECORDING_OPTIONS: --sensors, --topics, --rgb-topic, ...
) -> None:
    """Map a recording: segment its images, fuse depth and lidar, write the artifacts.

    Topics are auto-detected by message type unless given; use
    --segmenter instance-ids for simulated recordings that carry instance-id images.
    Several recordings (a list, a folder, a glob): one task per recording, in --workers
    processes or on Ray (--ray), each into OUT/<name>/; a rerun skips those mapped already.
    """
    from artmap.cli.options import load_cli_config as _load
    from artmap.cli.options import with_recording_options
    from artmap.io.output import writable_folder, write_run_files

    found, batch = expand_recordings(recordings)
    if list_topics:
        for r in found:
            _print_topics(r)
        return
    cfg = with_recording_options(
        _load(config, reading["sensors"], {"manager": {"stabilizer": "inline"}}),
        reading["topics_file"],
        {**{f"topics.{k}": v for k, v in recording_topics(reading).items()},
         "topics.instance_ids": ids_topic, "topics.instance_classes": labels_topic,
         "frames.map": map_frame, "frames.base": base_frame, "frames.camera": camera_frame,
         "frames.lidar": lidar_frame, "sync.depth_tolerance_s": depth_tolerance,
         "sync.lidar_tolerance_s": lidar_tolerance,
         "sync.motion_compensation": motion_compensation,
         "checkpoint_every_s": checkpoint_every,
         "checkpoint_every_frames": checkpoint_frames},
    )  # fmt: skip
    rec_cfg = cfg.recording  # --config's recording: section, then --topics, then the flags
    seg_args = (segmenter, model, names, classes, conf, iou, providers)
    seg = make_segmenter(*seg_args)  # a bad model or option fails here, before any task
    writable_folder(out)  # before the recording is read, not after
    if batch or ray is not None:
        executor = executor_from_options(workers, ray, cpus_per_task, memory_per_task, retries)
        _map_batch(found, out, cfg, seg_args, markers, max_frames, strict, executor)
        return
    recording, map_path, t0 = found[0], out / "artifacts.yaml", time.perf_counter()
    markers_path = out / "markers.mcap" if markers else None
    run = (cfg, seg, rec_cfg, map_path, markers_path, max_frames, prefetch_process)
    result = _map(recording, *run)
    occupancy = _write_occupancy(recording, out, rec_cfg.frames.map)
    info = _run_info(recording, rec_cfg, result, occupancy)
    write_run_files(out, cfg, {**info, "wall_s": time.perf_counter() - t0})
    _print_result(result, map_path, markers_path)
    _check_chunks(result.chunk_report, recording, map_path, strict)
    _print_next(map_path, occupancy)


def _map_batch(
    found: list[Path],
    out: Path,
    cfg: Any,
    seg_args: tuple[Any, ...],
    markers: bool,
    max_frames: int | None,
    strict: bool,
    executor: Any,
) -> None:
    """Several recordings, one task each, into ``out/<name>/``, with a progress bar over
    the job; a table of what each gave."""
    jobs = [MapJob(r, o, cfg, seg_args, markers, max_frames)
            for r, o in zip(found, output_folders(found, out), strict=True)]  # fmt: skip
    with Progress(
        TextColumn(f"[bold]mapping ({executor.name})"), BarColumn(), MofNCompleteColumn(),
        TextColumn("{task.fields[last]}"), TimeElapsedColumn(), console=err_console,
    ) as bar:  # fmt: skip
        task = bar.add_task("recordings", total=len(jobs), last="")

        def on_done(info: dict[str, Any], i: int, n: int) -> None:
            bar.update(task, completed=i, last=Path(info["recording"]).name)

        infos = map_many(jobs, executor, on_done)
    table = Table(title=f"{len(jobs)} recordings mapped into {out}")
    for col in ("recording", "folder", "images", "mapped", "artifacts", "note"):
        table.add_column(col)
    corrupt = []
    for job, info in zip(jobs, infos, strict=True):
        bad = bool((info.get("corrupt_chunks") or {}).get("corrupt"))
        if bad:
            corrupt.append(job.recording)
        note = "done before" if info.get("resumed") else ("corrupt chunks" if bad else "")
        table.add_row(str(job.recording), str(job.out), str(info["images"]),
                      str(info["processed"]), str(info.get("artifacts", "-")), note)  # fmt: skip
    console.print(table)
    if corrupt and strict:
        from artmap.io.recording import RecordingError

        raise RecordingError(f"{len(corrupt)} recordings have corrupt chunks (--strict): "
                             f"{', '.join(map(str, corrupt))}; the maps of the rest were saved")  # fmt: skip


def _print_topics(recording: Path) -> None:
    """``--list-topics``: the recording's topics, their types and counts."""
    from artmap.io.recording import open_recording
    from artmap.io.recording.mapping import describe_topics

    reader = open_recording(recording)
    try:
        console.print(f"{recording} ({reader.format}):\n{describe_topics(reader.topics())}")
    finally:
        reader.close()


@contextmanager
def _mapping_progress() -> Iterator[Callable[[Any], None]]:
    """A progress bar on stderr; yields the ``progress`` callback of ``map_recording``.

    The bar (and its refresh thread) starts at the first callback, after the first frame:
    the reading process is forked before, from a process without threads.
    """
    bar = Progress(
        TextColumn("[bold]mapping"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("processed {task.fields[processed]}"),
        TextColumn("skipped {task.fields[skipped]}"),
        TextColumn("artifacts {task.fields[artifacts]}"),
        TimeElapsedColumn(),
        console=err_console,
    )
    task = bar.add_task("mapping", total=None, processed=0, skipped=0, artifacts=0)
    started = False
    try:

        def on_progress(p: Any) -> None:
            nonlocal started
            if not started:
                started = True
                bar.start()
            bar.update(
                task,
                total=p.total_images or None,
                completed=p.images,
                processed=p.processed,
                skipped=p.skipped_total,
                artifacts=p.artifacts,
            )

        yield on_progress
    finally:
        if started:
            bar.stop()


def _map(
    recording: Path,
    cfg: Any,
    seg: Any,
    rec_cfg: Any,
    map_path: Path,
    markers_path: Path | None,
    max_frames: int | None,
    prefetch_process: bool | None = None,
) -> Any:
    """``map_recording`` with a progress bar: the recording mapped into ``map_path``."""
    with _startup.gc_paused():  # start-up: objects that live on (artmap._startup)
        from artmap.io.recording import map_recording
        from artmap.mapper import Mapper

        mapper = Mapper(cfg, frame_id=rec_cfg.frames.map)
    with _mapping_progress() as on_progress:
        return map_recording(
            recording, mapper=mapper, segmenter=seg, recording=rec_cfg, out_map=map_path,
            markers=markers_path, progress=on_progress, max_frames=max_frames,
            prefetch_process=prefetch_process,
        )  # fmt: skip


def _print_result(result: Any, map_path: Path, markers_path: Path | None) -> None:
    """The topics used, the frames skipped (a table) and what was written."""
    p = result.progress
    console.print(
        "topics: " + ", ".join(
            f"{k}={v}" for k, v in result.topics.model_dump().items()
            if isinstance(v, str) and v and k not in ("tf", "tf_static")
        )
    )  # fmt: skip
    if p.skipped or p.notes:
        table = Table(title="frames skipped / partial")
        table.add_column("reason")
        table.add_column("frames", justify="right")
        for reason, n in sorted(p.skipped.items(), key=lambda kv: -kv[1]):
            table.add_row(f"skipped: {reason}", str(n))
        for note, n in sorted(p.notes.items(), key=lambda kv: -kv[1]):
            table.add_row(f"used without: {note}", str(n))
        console.print(table)
    console.print(
        f"{p.images} images: {p.processed} mapped, {p.skipped_total} skipped; "
        f"{len(result.artifacts)} artifacts written to {map_path}"
        + (f"; markers in {markers_path}" if markers_path else "")
    )
    if result.checkpoint_failures:
        console.print(f"[yellow]warning:[/] {result.checkpoint_failures} checkpoints failed "
                      "(see the log); the final map was saved")  # fmt: skip


def _check_chunks(chunks: Any, recording: Path, map_path: Path, strict: bool) -> None:
    """Corrupt chunks: a warning, or (``--strict``) a RecordingError after the map was saved."""
    if chunks is not None and chunks.corrupt:
        if strict:
            from artmap.io.recording import RecordingError

            raise RecordingError(f"{chunks.summary(recording)} (--strict); the map of the "
                                 f"rest was saved to {map_path}")  # fmt: skip
        console.print(f"[yellow]warning:[/] {chunks.summary(recording)}", soft_wrap=True,
                      highlight=False)  # fmt: skip


def _print_next(map_path: Path, occupancy: tuple[str, Path] | None) -> None:
    """Where the occupancy map went, and the ``artmap ui`` command that opens the map."""
    from artmap.cli.ui_commands import ui_command

    if occupancy is not None:
        console.print(f"occupancy map (latest {occupancy[0]}) written to {occupancy[1]}")
    console.print("look at and edit the map:")
    console.print(
        ui_command(map_path, None if occupancy is None else occupancy[1]),
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip
