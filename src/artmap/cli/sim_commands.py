"""Simulator and evaluation commands: ``demo``, ``simulate``, ``evaluate``, ``experiment``.

``register(app)`` adds them to the ``artmap`` typer app (called from ``artmap.cli.main``).
"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from artmap.cli.parallel_options import (
    CpusPerTaskOpt,
    MemoryPerTaskOpt,
    RayOpt,
    RetriesOpt,
    executor_from_options,
)
from artmap.cli.shared_options import MapperConfigOpt, OutFolderOpt, ThreadsOpt
from artmap.core.types import SensorSetup
from artmap.io.atomic import atomic_write_text

console = Console()
err_console = Console(stderr=True)

#: the sim's mapper config (documented in docs/simulator.md); None: the paper defaults
DEFAULT_SIM_CONFIG = "configs/default.yaml"


#: the option types of these commands (``OutFolderOpt`` and the like: shared with others)
WorldOpt = Annotated[
    str, typer.Option("--world", "-w", help="office | maze | warehouse | lab | a world YAML.")
]
SeedOpt = Annotated[int, typer.Option(min=0, help="Object placement, path and noise seed.")]
SensorsListOpt = Annotated[
    list[SensorSetup] | None,
    typer.Option("--sensors", "-s", help="camera | lidar | fusion (repeatable; default fusion)."),
]
ProfileOpt = Annotated[
    str, typer.Option("--profile", "-p", help="ideal | realistic | a profile YAML.")
]
BagOpt = Annotated[
    Path | None,
    typer.Option(
        "--bag",
        help="Also write the run as a recording: out.bag (ROS 1), out.mcap, or a "
        "folder (ROS 2 bag); map it back with `artmap map FILE --segmenter instance-ids`.",
    ),
]
ArtifactsArg = Annotated[Path, typer.Argument(help="An artifacts map YAML.")]
GroundTruthArg = Annotated[Path, typer.Argument(help="A ground-truth YAML.")]
EvaluationOutOpt = Annotated[
    Path | None,
    typer.Option("--out", "-o", help="Write evaluation.json, report.md, map.png here."),
]
MetricOpt = Annotated[str, typer.Option(help="xy (floor plane) | xyz (3-D distances).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the evaluation as JSON.")]
AllowFrameMismatchOpt = Annotated[
    bool,
    typer.Option(
        "--allow-frame-mismatch",
        help="Compare even when the map's frame_id and the ground truth's differ.",
    ),
]
ProfilesOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--profiles",
        "--profile",
        "-p",
        help="Profiles: comma-separated and/or repeated (default ideal,realistic).",
    ),
]
WorldsOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--worlds",
        "--world",
        "-w",
        help="Shipped world names or world YAMLs: comma-separated and/or repeated "
        "(default office,maze: the paper's protocol).",
    ),
]
SeedsOpt = Annotated[str, typer.Option(help="Seeds per world, e.g. 0-4,11-12 (ranges inclusive).")]
TuningSeedsOpt = Annotated[
    str,
    typer.Option(
        help="The seeds artmap's parameters were tuned on; the summary reports them "
        "apart from the held-out seeds.",
    ),
]
WorkersOpt = Annotated[int, typer.Option(min=1, help="Worker processes.")]
PicturesOpt = Annotated[bool, typer.Option(help="Write a map.png per run.")]
BaselineOpt = Annotated[
    Path | None,
    typer.Option(
        "--baseline",
        help="A second mapper config (e.g. src/artmap/sim/configs/paper.yaml), "
        "run as fusion on the same frames and reported as 'fusion-baseline'.",
    ),
]
SweepOpt = Annotated[
    Path | None,
    typer.Option(
        "--sweep",
        help="A sweep file (docs/sweeps.md): a grid of config keys and values and/or named "
        "overrides; every variant maps the same simulated frames; writes sweep.md, "
        "sweep.png and sweep.json instead of the protocol's report.",
    ),
]
HiddenMaxFramesOpt = Annotated[
    int | None, typer.Option(min=1, hidden=True, help="Frames per run (smoke tests).")
]


def _command_line(default: str) -> str:
    """The command as the user typed it (for run.json), or ``default`` without arguments."""
    return "artmap " + shlex.join(sys.argv[1:]) if sys.argv[1:] else default


def _progress(extra: str = "") -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn(extra),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    )


def _config(path: Path | None):  # type: ignore[no-untyped-def]
    """The mapper config: ``--config`` or the simulator's default config."""
    import importlib.resources

    from artmap.config import config_from_dict, load_config

    if path is not None:
        return load_config(path)
    res = importlib.resources.files("artmap.sim").joinpath(DEFAULT_SIM_CONFIG)
    if res.is_file():
        import yaml

        return config_from_dict(
            yaml.safe_load(res.read_text(encoding="utf-8")), "sim default config"
        )
    return config_from_dict({}, "<defaults>")


def _simulate_and_write(
    world: str,
    seed: int,
    sensors: list[str],
    profile: str,
    out: Path,
    config: Path | None,
    threads: int,
    command: str,
    bag: Path | None = None,
) -> dict:
    from artmap.eval.report import rich_table
    from artmap.io.output import writable_folder, writable_parent, writing
    from artmap.sim.output import write_setup
    from artmap.sim.profile import load_profile
    from artmap.sim.run import simulate
    from artmap.sim.world_spec import load_world

    spec = load_world(world)
    prof = load_profile(profile)
    cfg = _config(config)
    writable_folder(out)  # before minutes of simulation, not after them
    if bag is not None:
        writable_parent(bag)
    t0 = time.perf_counter()
    with _progress("{task.fields[fps]} frames/s") as progress:
        task = progress.add_task(f"{spec.name} seed {seed} ({prof.name})", total=None, fps="-")

        def on_frame(i: int, n: int) -> None:
            fps = i / max(time.perf_counter() - t0, 1e-6)
            progress.update(task, completed=i, total=n, fps=f"{fps:.1f}")

        recorded: list[tuple[Any, list[Any]]] = []
        run = simulate(
            spec, prof, seed=seed, setups=sensors, config=cfg, nthreads=threads, on_frame=on_frame,
            on_frame_data=(lambda f, d: recorded.append((f, d))) if bag is not None else None,
            checkpoints={s: (out if len(sensors) == 1 else out / s) / "artifacts.yaml"
                         for s in sensors},
        )  # fmt: skip
    if bag is not None:
        from artmap.io.recording import write_recording
        from artmap.sim.floorplan import world_occupancy

        with writing(bag):
            write_recording(bag, recorded, overwrite=True, occupancy=world_occupancy(spec))
        console.print(f"recording of {len(recorded)} frames written to {bag}")
    evs = {}
    single = len(sensors) == 1
    for s in sensors:
        folder = out if single else out / s
        import json

        with writing(folder):
            evs[s] = write_setup(folder, run, s, occupancy=True)
            info = json.loads((folder / "run.json").read_text())
            info["command"] = command
            if bag is not None:
                info["recording"] = str(bag)
            atomic_write_text(folder / "run.json", json.dumps(info, indent=2) + "\n")
    console.print(rich_table(evs, f"{spec.name}, seed {seed}, profile {prof.name}"))
    console.print(
        f"{run.frames} frames, {run.path_length_m:.0f} m path, {time.perf_counter() - t0:.1f} s; "
        f"outputs in {out}"
    )
    from artmap.cli.ui_commands import ui_command
    from artmap.sim.output import OCCUPANCY_YAML

    folders = [out] if single else [out / s for s in sensors]
    console.print("look at and edit the map (walls from the world's occupancy map):")
    for folder in folders:
        console.print(
            ui_command(folder / "artifacts.yaml", folder / OCCUPANCY_YAML),
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip
    return evs


def register(app: typer.Typer) -> None:
    """Add the simulator / evaluation commands to ``app``."""
    for command in (demo, simulate, evaluate, experiment):
        app.command()(command)


def demo(
    out: OutFolderOpt = Path("artmap-demo"),
    threads: ThreadsOpt = 0,
) -> None:
    """The main job: map the office world (seed 0) with camera-lidar fusion and the
    realistic sensor profile; writes artifacts.yaml, ground_truth.yaml, report.md,
    map.png and the world's occupancy map (occupancy.yaml + .pgm) into OUT, prints the
    evaluation and the `artmap ui` command that opens the map over the walls."""
    _simulate_and_write("office", 0, ["fusion"], "realistic", out, None, threads, "artmap demo")


def simulate(
    world: WorldOpt = "office",
    seed: SeedOpt = 0,
    sensors: SensorsListOpt = None,
    profile: ProfileOpt = "realistic",
    out: OutFolderOpt = Path("artmap-sim"),
    config: MapperConfigOpt = None,
    threads: ThreadsOpt = 0,
    bag: BagOpt = None,
) -> None:
    """Simulate one run and map it; with several --sensors, one sub-folder per configuration."""
    setups = [s.value for s in (sensors or [SensorSetup.FUSION])]
    _simulate_and_write(
        world, seed, list(dict.fromkeys(setups)), profile, out, config, threads,
        _command_line("artmap simulate"), bag,
    )  # fmt: skip


def evaluate(
    artifacts: ArtifactsArg,
    ground_truth: GroundTruthArg,
    out: EvaluationOutOpt = None,
    metric: MetricOpt = "xy",
    json_: JsonOpt = False,
    allow_frame_mismatch: AllowFrameMismatchOpt = False,
) -> None:
    """Evaluate any artifacts map against any ground truth (the paper's protocol)."""
    import json

    from artmap.eval.groundtruth import check_same_frame, load_ground_truth
    from artmap.eval.metrics import evaluate as run_eval
    from artmap.eval.report import rich_table, run_markdown, write_json
    from artmap.io.map_yaml import load_map
    from artmap.io.output import writable_folder, writing

    if out is not None:
        writable_folder(out)
    m = load_map(artifacts)
    gt = load_ground_truth(ground_truth)
    if allow_frame_mismatch and m.frame_id != gt.frame_id:
        err_console.print(
            f"[yellow]warning:[/] comparing a map in {m.frame_id!r} with ground truth in "
            f"{gt.frame_id!r} (--allow-frame-mismatch)", markup=True, highlight=False,
        )  # fmt: skip
    elif not allow_frame_mismatch:
        check_same_frame(m.frame_id, gt, map_source=str(artifacts), gt_source=str(ground_truth))
    ev = run_eval(list(m.artifacts), gt, metric=metric, name=str(artifacts))  # type: ignore[arg-type]
    if json_:
        sys.stdout.write(json.dumps(ev.to_dict(), indent=2) + "\n")
    else:
        console.print(rich_table({"map": ev}, f"{artifacts} vs {ground_truth}"))
    if out is not None:
        from artmap.eval.plots import map_png

        with writing(out):
            write_json(out / "evaluation.json", ev.to_dict())
            atomic_write_text(out / "report.md", run_markdown(ev, str(artifacts)))
            map_png(out / "map.png", gt, ev)


def experiment(
    out: OutFolderOpt = Path("artmap-experiment"),
    profiles: ProfilesOpt = None,
    worlds: WorldsOpt = None,
    seeds: SeedsOpt = "0-4",
    tuning_seeds: TuningSeedsOpt = "0-4",
    workers: WorkersOpt = 2,
    config: MapperConfigOpt = None,
    pictures: PicturesOpt = True,
    baseline: BaselineOpt = None,
    ray: RayOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
    memory_per_task: MemoryPerTaskOpt = None,
    retries: RetriesOpt = 0,
    sweep: SweepOpt = None,
    max_frames: HiddenMaxFramesOpt = None,
) -> None:
    """The paper's protocol: worlds x seeds x (camera, lidar, fusion), per profile;
    prints Table I beside the paper's figures, and per world the tuning and held-out
    seeds apart (mean and 95 % interval across seeds).

    One task per simulation, in --workers local processes or on Ray (--ray); each writes
    its folder as it finishes, so a killed experiment rerun with the same --out skips the
    simulations already done."""
    from artmap.io.output import writable_folder, writing
    from artmap.sim import experiment as exp
    from artmap.sim.output import write_run_files
    from artmap.sim.profile import load_profile
    from artmap.sim.world_spec import load_world

    profile_list = exp.split_list(profiles) or ["ideal", "realistic"]
    world_list = exp.split_list(worlds) or ["office", "maze"]
    seed_list = exp.parse_seeds(seeds, "--seeds")
    tuning = exp.parse_seeds(tuning_seeds, "--tuning-seeds")
    for w in world_list:
        load_world(w)  # fail early on a bad file
    for p in profile_list:
        load_profile(p)
    cfg = _config(config)
    base = _config(baseline) if baseline is not None else None
    swept = _load_sweep(sweep, cfg)
    executor = executor_from_options(workers, ray, cpus_per_task, memory_per_task, retries)
    writable_folder(out)  # before the runs (minutes to hours), not after them
    tasks = exp.make_tasks(
        out, worlds=world_list, seeds=seed_list, profiles=profile_list, config=cfg,
        workers=workers, pictures=pictures, baseline=base, max_frames=max_frames,
        nthreads=max(1, round(cpus_per_task)) if ray is not None or workers > 1 else 0,
        setups=exp.SETUPS if swept is None else (), variants=swept and swept[1],
    )  # fmt: skip
    t0 = time.perf_counter()
    res = _run_experiment(tasks, executor, tuning)
    command = _command_line("artmap experiment")
    if swept is not None:
        _print_sweep(res)
    else:
        _print_experiment(res, len(tasks) // len(profile_list))
    with writing(out):
        if swept is not None:
            from artmap.sim.sweep import write_sweep

            write_sweep(out, swept[0], res, command)
        else:
            exp.write_experiment(out, res, command)
        write_run_files(
            out,
            cfg,
            {
                "command": command,
                "runs": len(tasks),
                "seconds": round(time.perf_counter() - t0, 1),
            },
        )
    files = "report.md, summary.json, found.png" if swept is None else "sweep.md/.json/.png"
    console.print(f"saved to {out} ({files}, one folder per run)")


def _load_sweep(path: Path | None, cfg: Any) -> tuple[Any, dict[str, Any]] | None:
    """``--sweep``: the sweep and its variants' configs (None without ``--sweep``)."""
    if path is None:
        return None
    from artmap.sim.experiment import BASELINE, SETUPS
    from artmap.sim.sweep import check_variant_names, load_sweep

    sw = load_sweep(path)
    check_variant_names(list(sw.variants), [*SETUPS, BASELINE])
    return sw, sw.configs(cfg)


def _print_sweep(res: Any) -> None:
    """Per profile: every variant's found / correct / error across the runs."""
    from artmap.eval.report import seed_rich_table
    from artmap.sim.sweep import summarize_sweep

    per_profile, _ = summarize_sweep(res)
    for prof, d in per_profile.items():
        console.print(seed_rich_table(d, f"sweep, profile {prof} (mean ± 95 % interval)"))


def _run_experiment(tasks: list[Any], executor: Any, tuning: Any) -> Any:
    """``run_experiment`` with a progress bar over the whole job that names the last run
    done (and how many were done already, by an earlier run into the same --out)."""
    from artmap.sim import experiment as exp

    with _progress("{task.fields[last]}") as progress:
        name = f"experiment ({executor.name})"
        bar = progress.add_task(name, total=len(tasks), last="")
        resumed = 0

        def done(r, i: int, n: int) -> None:  # type: ignore[no-untyped-def]
            nonlocal resumed
            resumed += r.resumed
            s = "fusion" if "fusion" in r.evaluations else next(iter(r.evaluations), None)
            f = r.evaluations.get(s) if s else None
            last = f"{r.task.label}: {s} {f.found}/{f.objects}" if f else r.task.label
            was = f"; {resumed} done before" if resumed else ""
            progress.update(bar, completed=i, last=last + was)

        return exp.run_experiment(tasks, executor=executor, on_done=done, tuning_seeds=tuning)


def _print_experiment(res: Any, runs_per_profile: int) -> None:
    """Table I per profile, then per profile / world / seed split the seed statistics."""
    from artmap.eval.report import PAPER_OF_PROFILE, rich_table, seed_rich_table

    for prof, setups in res.aggregates.items():
        console.print(
            rich_table(
                setups,
                f"profile {prof}: {runs_per_profile} runs x {len(setups)} configurations",
                PAPER_OF_PROFILE.get(prof),
            )
        )
    for prof, wd in res.splits.items():
        for w, sd in wd.items():
            for split, summaries in sd.items():
                title = f"{prof} / {w} / {split} seeds (mean ± 95 % interval across seeds)"
                console.print(seed_rich_table(summaries, title))
