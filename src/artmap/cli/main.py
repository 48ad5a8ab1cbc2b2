"""The ``artmap`` command line: one entry point, one sub-command per job.

Known errors (:class:`artmap.errors.ArtmapError`) become one clear red line
and the error's exit code; usage errors (a missing argument, an unknown option
or command, a bad value) one line and exit code 2; anything else is a bug and
keeps its traceback. Help texts are plain text (no rich markup), so ``[m]``,
``[s]`` and ``[map]`` read as written.
"""

from __future__ import annotations

import importlib
import logging
import math
import sys
import time
from pathlib import Path
from typing import Annotated

from artmap import _startup

with _startup.gc_paused():  # objects that live on: collecting them is wasted start-up time
    import typer
    import yaml
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )
    from rich.table import Table

    from artmap.cli.options import load_cli_config as _load
    from artmap.config import dump_config, load_config
    from artmap.core.types import SensorSetup
    from artmap.errors import ArtmapError
    from artmap.io.output import write_run_files

app = typer.Typer(
    name="artmap",
    help="Multi-modal (RGB-D camera + lidar) semantic artifact mapping for mobile robots.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts hold "[m]", "[s]", "[map]": not markup
    epilog="Errors are one line and an exit code: 2 usage error or bad input, 3 config, "
    "4 map file, 5 estimation, 6 dependency, 7 perception / recording / simulation, "
    "8 evaluation, 9 an output that cannot be written (or another I/O error), 10 a parallel "
    "job (tasks failed after their retries, Ray out of reach), 130 interrupted.",
)
config_app = typer.Typer(
    help="Show and check configurations.", no_args_is_help=True, rich_markup_mode=None
)
app.add_typer(config_app, name="config")

console = Console()
err_console = Console(stderr=True)


def _version(value: bool) -> None:
    if value:
        from artmap._version import __version__

        console.print(f"artmap {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log debug messages.")] = False,
) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )


# ----------------------------------------------------------------------------- example


@app.command()
def example(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path(
        "artmap-example"
    ),
    sensors: Annotated[
        SensorSetup | None, typer.Option(help="camera | lidar | fusion (default: the config's).")
    ] = None,
    frames: Annotated[int, typer.Option(min=1, help="Frames along the path.")] = 80,
    seed: Annotated[int, typer.Option(help="Sensor-noise seed.")] = 0,
    config: Annotated[Path | None, typer.Option("--config", "-c", help="YAML config file.")] = None,
) -> None:
    """Map the built-in example: a rendered room with eight objects, seen along a loop.

    Writes artifacts.yaml, ground_truth.yaml, config.yaml and run.json into OUT
    and prints each object's localization error.
    """
    from artmap.io.atomic import atomic_write_text
    from artmap.io.output import writable_folder, writing
    from artmap.mapper import Mapper
    from artmap.run import Callback, run_frames
    from artmap.sim.synthetic import (
        ExampleSource,
        example_ground_truth,
        example_matches,
        example_scene,
    )

    cfg = _load(config, sensors, {"manager": {"stabilizer": "inline"}})
    writable_folder(out)  # before the work, not after it
    scene = example_scene(seed=seed)
    mapper = Mapper(cfg)
    t0 = time.perf_counter()
    with _progress() as progress:
        task = progress.add_task("mapping", total=frames, artifacts=0)
        bar = Callback(lambda st: progress.update(task, advance=1,
                                                  artifacts=len(st.mapper.stable_artifacts())))  # fmt: skip
        state = run_frames(ExampleSource(scene, frames), mapper, sinks=[bar])
    artifacts = state.artifacts["map"]
    t_map = state.mapping_s["map"]
    with writing(out / "artifacts.yaml"):
        map_path = mapper.save(out / "artifacts.yaml")
    gt = example_ground_truth(scene)
    with writing(out / "ground_truth.yaml"):
        atomic_write_text(out / "ground_truth.yaml", yaml.safe_dump(gt, sort_keys=False))
    write_run_files(
        out,
        cfg,
        {
            "command": "example",
            "frames": frames,
            "seed": seed,
            "stats": mapper.stats.__dict__,
            "mapping_ms_per_frame": 1e3 * t_map / frames,
        },
    )
    table = Table(
        title=f"example ({cfg.sensors.value}): {len(artifacts)} artifacts for "
        f"{len(gt['objects'])} objects"
    )
    for col in ("object", "class", "truth [m]", "artifact", "error xy [m]", "found"):
        table.add_column(escape(col))
    matches = example_matches(scene, artifacts)
    for m in matches:
        obj = m.box
        table.add_row(
            str(obj.instance_id),
            obj.class_name,
            f"{obj.center[0]:.2f}, {obj.center[1]:.2f}",
            str(m.artifact.id) if m.artifact is not None else "-",
            f"{m.error_xy:.3f}" if m.artifact is not None else "-",
            "yes" if m.found else "no",
        )
    console.print(table)
    found = sum(m.found for m in matches)
    console.print(
        f"found {found}/{len(matches)} objects (within their radius); mapping "
        f"{1e3 * t_map / frames:.1f} ms/frame; "
        f"total {time.perf_counter() - t0:.1f} s; map written to {map_path}"
    )


def _progress() -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("artifacts {task.fields[artifacts]}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    )


# ----------------------------------------------------------------------------- show


@app.command()
def show(
    path: Annotated[Path, typer.Argument(help="An artifacts map YAML.")],
    limit: Annotated[
        int, typer.Option("--limit", "-n", min=0, help="Show the first N artifacts (by id).")
    ] = 100,
    show_all: Annotated[bool, typer.Option("--all", help="Show every artifact.")] = False,
) -> None:
    """Print the artifacts of a saved map (a count per class, then the first --limit rows)."""
    from artmap.io.map_yaml import load_map

    m = load_map(path)
    n = len(m.artifacts)
    rows = m.artifacts if show_all else m.artifacts[:limit]
    title = f"{path} — {n} artifacts, frame '{m.frame_id}', {m.generator}"
    if len(rows) < n:
        by_class = Table(title=title)
        by_class.add_column("class")
        by_class.add_column("artifacts", justify="right")
        for name, count in m.by_class().items():
            by_class.add_row(escape(name), str(count))
        console.print(by_class)
        title = f"the first {len(rows)} of {n} artifacts (--limit N or --all for more)"
    table = Table(title=title)
    for col in ("id", "class", "x", "y", "z", "radius", "φ [deg]", "obs", "sensors"):
        table.add_column(col, justify="right" if col not in ("class", "sensors") else "left")
    for a in rows:
        x, y, z = (float(v) for v in a.position)
        table.add_row(
            str(a.id), escape(a.class_name), f"{x:.2f}", f"{y:.2f}", f"{z:.2f}",
            f"{a.radius:.2f}", f"{math.degrees(a.view_angle):.0f}", str(a.observations),
            ",".join(a.sensors),
        )  # fmt: skip
    console.print(table)
    if m.tombstones:
        console.print(f"{len(m.tombstones)} deleted artifact(s) kept as tombstones")


@app.command()
def merge(
    base: Annotated[Path, typer.Argument(help="The existing (operator-edited) map.")],
    update: Annotated[Path, typer.Argument(help="A later run's map.")],
    more: Annotated[
        list[Path] | None,
        typer.Argument(
            help="More maps: a fleet merge of all of them (needs --out).",
            show_default=False,
            metavar="MAP",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="Write here (default: update BASE in place, keeping BASE~)."
        ),
    ] = None,
    distance_factor: Annotated[
        float, typer.Option(min=0.0, help="Overlap: XY distance < factor x (r_a + r_b).")
    ] = 1.0,
    fleet: Annotated[
        bool, typer.Option("--fleet", help="Fleet merge even for two maps (needs --out).")
    ] = False,
    force: Annotated[
        bool, typer.Option("--force", help="Merge maps of different environments anyway.")
    ] = False,
) -> None:
    """Merge maps: overlapping artifacts fuse, deleted ones stay deleted.

    Two maps: a later run (UPDATE) into a map (BASE), BASE's ids kept. Three or more (or
    --fleet): a fleet merge of all maps of one environment in one pass, into --out.
    """
    from artmap.io.map_yaml import load_map
    from artmap.io.output import writable_parent

    paths = [base, update, *(more or [])]
    if (len(paths) > 2 or fleet) and out is None:
        raise typer.BadParameter(
            f"--out FLEET.yaml is needed to merge {len(paths)} maps in one pass",
            param_hint="'--out'",
        )
    writable_parent(out or base)
    maps = [load_map(p) for p in paths]
    if len(paths) > 2 or fleet:
        _merge_fleet(paths, maps, out, distance_factor, force)  # type: ignore[arg-type]
    else:
        _merge_two(paths, maps, out, distance_factor, force)


def _warn(lines: tuple[str, ...]) -> None:
    for line in lines:
        err_console.print(f"[yellow]warning:[/] {escape(line)}", highlight=False, soft_wrap=True)


def _merge_two(paths: list[Path], maps: list, out: Path | None, factor: float, force: bool) -> None:
    """``artmap merge BASE UPDATE``: :func:`artmap.core.artifact_map.merge_maps`."""
    from artmap.core.artifact_map import merge_maps
    from artmap.io.map_yaml import save_map
    from artmap.io.output import writing

    base = paths[0]
    merged, report = merge_maps(
        maps[0], maps[1], distance_factor=factor, force=force, names=(str(paths[0]), str(paths[1]))
    )
    _warn(report.warnings)
    with writing(out or base):
        target = save_map(merged, out or base, backup=out is None)
    console.print(
        f"{len(report.fused)} fused, {len(report.added)} added, {len(report.suppressed)} "
        f"suppressed by tombstones -> {len(merged.artifacts)} artifacts in {target}"
    )


def _merge_fleet(paths: list[Path], maps: list, out: Path, factor: float, force: bool) -> None:
    """``artmap merge MAP... --out FLEET``: :func:`artmap.core.fleet.merge_fleet`."""
    from artmap._version import __version__
    from artmap.core.fleet import merge_fleet
    from artmap.io.map_yaml import save_map
    from artmap.io.output import writing

    merged, report = merge_fleet(
        maps,
        names=[str(p) for p in paths],
        distance_factor=factor,
        force=force,
        generator=f"artmap {__version__} merge",
    )
    _warn(report.warnings)
    with writing(out):
        target = save_map(merged, out)
    env = "unknown environment" if merged.environment is None else merged.environment.id
    console.print(
        f"{len(paths)} maps, {report.artifacts_in} artifacts: {report.merges} fused, "
        f"{len(report.suppressed)} suppressed by tombstones -> {len(merged.artifacts)} "
        f"artifacts ({env}) in {target}"
    )


# ----------------------------------------------------------------------------- config


@config_app.command("dump")
def config_dump(
    sensors: Annotated[
        SensorSetup | None, typer.Option(help="Override the sensor configuration.")
    ] = None,
    config: Annotated[
        Path | None, typer.Option("--config", "-c", help="Start from this file.")
    ] = None,
) -> None:
    """Print the effective configuration as YAML (the paper's defaults without --config)."""
    sys.stdout.write(dump_config(_load(config, sensors)))


@config_app.command("check")
def config_check(path: Annotated[Path, typer.Argument(help="A YAML config file.")]) -> None:
    """Validate a config file; exit 0 when it is valid."""
    load_config(path)
    console.print(f"[green]{escape(str(path))}: valid")


# ----------------------------------------------------------------------------- plug-ins


def _register_commands() -> None:
    from artmap.cli import doctor_commands, map_commands, segment, sim_commands, ui_commands

    sim_commands.register(app)
    segment.register(app, console)
    map_commands.register(app, console)
    doctor_commands.register(app, console)
    ui_commands.register(app, console)


with _startup.gc_paused():
    _register_commands()


# ----------------------------------------------------------------------------- entry


#: exit code of a usage error (click's): missing argument, unknown option or command, bad value
USAGE_EXIT_CODE = 2
#: exit code of an interrupted run (Ctrl-C), as a shell reports SIGINT
ABORT_EXIT_CODE = 130


def _click_classes(name: str) -> tuple[type[BaseException], ...]:
    """``name`` (e.g. ``"ClickException"``) from typer's vendored click and from click.

    typer >= 0.2x raises its own ``typer._click`` exception types, older typer
    (and code calling click directly) click's; either may be absent.
    """
    found: list[type[BaseException]] = []
    for module in ("typer._click.exceptions", "click.exceptions"):
        try:
            cls = getattr(importlib.import_module(module), name, None)
        except ImportError:
            continue
        if isinstance(cls, type) and issubclass(cls, BaseException) and cls not in found:
            found.append(cls)
    return tuple(found)


_USAGE_ERRORS = _click_classes("ClickException")  # UsageError, NoSuchOption, BadParameter, ...
_EXITS: tuple[type[BaseException], ...] = (typer.Exit, *_click_classes("Exit"))
_ABORTS: tuple[type[BaseException], ...] = (
    typer.Abort,
    *_click_classes("Abort"),
    KeyboardInterrupt,
)


def _error_line(message: str) -> None:
    """Print ``error: MESSAGE`` as one line on stderr; the message is not read as markup."""
    one_line = " ".join(message.split())
    err_console.print(f"[bold red]error:[/] {escape(one_line)}", highlight=False, soft_wrap=True)


def _usage_error(exc: BaseException) -> int:
    """One line for a click/typer usage error: the message and where to find help."""
    ctx = getattr(exc, "ctx", None)
    if type(exc).__name__ == "NoArgsIsHelpError":  # bare ``artmap`` / ``artmap config``
        sys.stderr.write(exc.format_message() + "\n")  # type: ignore[attr-defined]
        return USAGE_EXIT_CODE
    format_message = getattr(exc, "format_message", None)
    message = format_message() if callable(format_message) else str(exc)
    if ctx is not None and getattr(ctx, "command_path", None):
        message += f" (try '{ctx.command_path} --help')"
    _error_line(message)
    code = getattr(exc, "exit_code", USAGE_EXIT_CODE)
    return code if isinstance(code, int) and code else USAGE_EXIT_CODE


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point: run the app, turning known errors into one line.

    Exit codes: 0 success; 2 usage error or bad input; the ``exit_code`` of the
    :class:`~artmap.errors.ArtmapError` subclass otherwise (README, "Errors"): 3
    config, 4 map file, 5 estimation, 6 dependency, 7 perception / recording /
    simulation, 8 evaluation, 9 an output that cannot be written (or another I/O
    error), 10 a parallel job (:class:`~artmap.parallel.ParallelError`); 130 interrupted.
    """
    from artmap.cli.parallel_options import ray_flag_argv  # a bare --ray: a local Ray

    args = ray_flag_argv(sys.argv[1:] if argv is None else list(argv))
    try:
        rv = app(args=args, prog_name="artmap", standalone_mode=False)
    except ArtmapError as exc:
        _error_line(str(exc))
        return exc.exit_code
    except _EXITS as exc:
        code = getattr(exc, "exit_code", 0)
        return code if isinstance(code, int) else 0
    except _ABORTS:
        err_console.print("aborted")
        return ABORT_EXIT_CODE
    except _USAGE_ERRORS as exc:
        return _usage_error(exc)
    except OSError as exc:  # the environment (a disk, a device), not a bug: one line too
        from artmap.errors import OutputError

        logging.getLogger("artmap").debug("I/O error", exc_info=True)  # the traceback with -v
        where = f" on {exc.filename}" if exc.filename else ""
        _error_line(f"I/O error{where}: {exc.strerror or exc}")
        return OutputError.exit_code
    # non-standalone click returns a ``typer.Exit``'s code instead of raising it
    return rv if isinstance(rv, int) and not isinstance(rv, bool) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
