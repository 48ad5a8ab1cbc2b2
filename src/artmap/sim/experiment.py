"""The paper's simulation protocol (Section IV-A): worlds x seeds x sensor configurations.

Each (world, seed, profile) is simulated once and mapped with every sensor
configuration on the same frames; the runs are spread over worker processes.
Results are aggregated per profile and sensor configuration (Table I, Fig. 3).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from artmap.config import ArtmapConfig, config_from_dict, config_to_dict
from artmap.eval.metrics import RunEvaluation, aggregate

log = logging.getLogger(__name__)

SETUPS = ("camera", "lidar", "fusion")
BASELINE = "fusion-baseline"  # the setup name of ``--baseline``'s fusion mapper


@dataclass(frozen=True)
class Task:
    """One simulation: a world, a seed and a profile, mapped with ``setups``."""

    world: str
    seed: int
    profile: str
    setups: tuple[str, ...]
    out: str
    config: dict[str, Any] | None = None
    nthreads: int = 1
    metric: str = "xy"
    pictures: bool = True
    baseline: dict[str, Any] | None = None  # a second fusion config, mapped as BASELINE

    @property
    def label(self) -> str:
        return f"{self.profile}/{Path(self.world).stem}-s{self.seed}"


@dataclass
class TaskResult:
    task: Task
    evaluations: dict[str, RunEvaluation]
    frames: int
    seconds: float


def run_task(task: Task) -> TaskResult:
    """Simulate one task and write its outputs (runs in a worker process)."""
    import time

    from artmap.sim.output import write_setup
    from artmap.sim.profile import load_profile
    from artmap.sim.run import simulate
    from artmap.sim.world import load_world

    t0 = time.perf_counter()
    cfg = config_from_dict(task.config, "<experiment config>") if task.config else None
    variants = {}
    if task.baseline is not None:
        variants[BASELINE] = config_from_dict(
            {**task.baseline, "sensors": "fusion"}, "<baseline config>"
        )
    run = simulate(
        load_world(task.world),
        load_profile(task.profile),
        seed=task.seed,
        setups=task.setups,
        config=cfg,
        nthreads=task.nthreads,
        variants=variants,
    )
    evs = {
        s: write_setup(Path(task.out) / s, run, s, picture=task.pictures, metric=task.metric)
        for s in (*task.setups, *variants)
    }
    return TaskResult(task, evs, run.frames, time.perf_counter() - t0)


@dataclass
class ExperimentResult:
    """Per-run results and their aggregates: ``aggregates[profile][setup]``."""

    results: list[TaskResult]
    aggregates: dict[str, dict[str, RunEvaluation]] = field(default_factory=dict)
    by_world: dict[str, dict[str, dict[str, RunEvaluation]]] = field(default_factory=dict)


def make_tasks(
    out: Path,
    *,
    worlds: Sequence[str] = ("office", "maze"),
    seeds: Sequence[int] = range(5),
    profiles: Sequence[str] = ("ideal", "realistic"),
    setups: Sequence[str] = SETUPS,
    config: ArtmapConfig | None = None,
    workers: int = 2,
    metric: str = "xy",
    pictures: bool = True,
    baseline: ArtmapConfig | None = None,
) -> list[Task]:
    """The protocol's tasks; each writes into ``out/<profile>/<world>-s<seed>/<setup>/``.

    ``baseline``: a second fusion configuration mapped on the same frames (e.g. the paper's
    pipeline), written and reported as the setup ``fusion-baseline``.
    """
    data = config_to_dict(config) if config is not None else None
    base = config_to_dict(baseline) if baseline is not None else None
    nthreads = 1 if workers > 1 else 0
    return [
        Task(
            world=w,
            seed=s,
            profile=p,
            setups=tuple(setups),
            out=str(out / Path(p).stem / f"{Path(w).stem}-s{s}"),
            config=data,
            nthreads=nthreads,
            metric=metric,
            pictures=pictures,
            baseline=base,
        )
        for p in profiles
        for w in worlds
        for s in seeds
    ]


def run_experiment(
    tasks: Sequence[Task],
    *,
    workers: int = 2,
    on_done: Callable[[TaskResult, int, int], None] | None = None,
) -> ExperimentResult:
    """Run the tasks (in ``workers`` processes; 1: in this process) and aggregate."""
    results: list[TaskResult] = []
    workers = max(1, min(workers, len(tasks), os.cpu_count() or 1))
    if workers == 1:
        for t in tasks:
            results.append(run_task(t))
            if on_done:
                on_done(results[-1], len(results), len(tasks))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(run_task, t) for t in tasks]
            for fut in as_completed(futures):
                results.append(fut.result())
                if on_done:
                    on_done(results[-1], len(results), len(tasks))
    order = {t.out: i for i, t in enumerate(tasks)}
    results.sort(key=lambda r: order[r.task.out])
    return ExperimentResult(results, *summarize(results))


def summarize(
    results: Sequence[TaskResult],
) -> tuple[dict[str, dict[str, RunEvaluation]], dict[str, dict[str, dict[str, RunEvaluation]]]]:
    """Aggregates per profile and setup, and per profile, world and setup."""
    groups: dict[str, dict[str, list[RunEvaluation]]] = {}
    worlds: dict[str, dict[str, dict[str, list[RunEvaluation]]]] = {}
    for r in results:
        prof = Path(r.task.profile).stem
        w = Path(r.task.world).stem
        for s, ev in r.evaluations.items():
            groups.setdefault(prof, {}).setdefault(s, []).append(ev)
            worlds.setdefault(prof, {}).setdefault(w, {}).setdefault(s, []).append(ev)
    agg = {p: {s: aggregate(v, f"{p} {s}") for s, v in d.items()} for p, d in groups.items()}
    byw = {
        p: {w: {s: aggregate(v, f"{p} {w} {s}") for s, v in d.items()} for w, d in wd.items()}
        for p, wd in worlds.items()
    }
    return agg, byw


def experiment_markdown(res: ExperimentResult, command: str = "") -> str:
    """The experiment report: Table I per profile beside the paper's figures, per world too."""
    from artmap.eval.report import PAPER, table_markdown

    lines = ["# artmap simulation experiment", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    n_runs = len(res.results)
    lines += [
        f"{n_runs} simulations; every simulation is mapped with each sensor configuration.",
        "",
    ]
    paper_of = {"ideal": PAPER["simulation"], "realistic": PAPER["real"]}
    for prof, setups in res.aggregates.items():
        ref = paper_of.get(prof)
        which = {"ideal": "simulation", "realistic": "real robot"}.get(prof, "")
        lines += [
            f"## Profile `{prof}`"
            + (f" (in brackets: the paper's {which} figures)" if ref else ""),
            "",
        ]
        lines.append(table_markdown(setups, ref))
        for w, d in res.by_world.get(prof, {}).items():
            lines += [f"### {prof} / {w}", "", table_markdown(d), ""]
    lines += [
        "## Runs",
        "",
        "| run | frames | seconds | " + " | ".join(f"{s} found/objects" for s in SETUPS) + " |",
    ]
    lines.append("|---|---|---|" + "---|" * len(SETUPS))
    for r in res.results:
        cells = [
            f"{r.evaluations[s].found}/{r.evaluations[s].objects}" if s in r.evaluations else "-"
            for s in SETUPS
        ]
        lines.append(
            f"| {r.task.label} | {r.frames} | {r.seconds:.0f} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"
