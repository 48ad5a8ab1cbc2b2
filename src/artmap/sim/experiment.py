"""The paper's simulation protocol (Section IV-A): worlds x seeds x sensor configurations.

Each (world, seed, profile) is simulated once and mapped with every sensor
configuration on the same frames; the runs are spread over worker processes.
Results are aggregated per profile and sensor configuration (Table I, Fig. 3).

Seeds are split into the *tuning* seeds (:data:`TUNING_SEEDS`, 0-4: the seeds
artmap's parameters were tuned on) and *held-out* seeds (every other seed). Per
profile, world, split and sensor configuration the summary gives found %, correct %
and the median localization error as the mean over seeds with a 95 % Student-t
interval (:mod:`artmap.eval.stats`), the pooled Table I counts, and the far-object
figure: of the objects detected >= 10 times from 15-25 m, the share found
(:data:`artmap.eval.metrics.FAR_MIN_DETECTIONS`). :func:`write_experiment` writes
``summary.json``, ``report.md`` and ``found.png``.
"""

from __future__ import annotations

import dataclasses
import logging
import pickle
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from artmap.config import ArtmapConfig, config_from_dict, config_to_dict
from artmap.errors import InputError
from artmap.eval.metrics import RunEvaluation, aggregate
from artmap.eval.stats import SeedSummary, seed_summary
from artmap.parallel import Executor, make_executor, run_all

log = logging.getLogger(__name__)

SETUPS = ("camera", "lidar", "fusion")
BASELINE = "fusion-baseline"  # the setup name of ``--baseline``'s fusion mapper
#: the seeds artmap's parameters were tuned on (benchmarks/experiment_targets.md)
TUNING_SEEDS: tuple[int, ...] = (0, 1, 2, 3, 4)
TUNING, HELD_OUT = "tuning", "held-out"  # the two seed splits
#: a finished task's record in its folder (written last, atomically): what a rerun with the
#: same ``--out`` reads instead of running the task again
RESULT_FILE = "task-result.pkl"
RESULT_FORMAT = 1


def parse_seeds(text: str, what: str = "seeds") -> tuple[int, ...]:
    """Seeds from a list such as ``0-4,11-12`` (ranges inclusive; order kept, repeats dropped).

    Raises:
        InputError: naming the bad item (``seeds: '4-2' is a descending range``).
    """
    seeds: list[int] = []
    items = [t.strip() for t in text.replace(" ", ",").split(",") if t.strip()]
    if not items:
        raise InputError(f"{what}: no seeds in {text!r} (e.g. 0-4,11-12)")
    for item in items:
        lo, sep, hi = item.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise InputError(
                f"{what}: {item!r} is not a seed or a range of seeds (e.g. 0-4,11-12)"
            ) from None
        if a > b:
            raise InputError(f"{what}: {item!r} is a descending range")
        if b - a >= 100_000:
            raise InputError(f"{what}: {item!r} has more than 100000 seeds")
        seeds.extend(range(a, b + 1))
    return tuple(dict.fromkeys(seeds))


def split_list(values: Sequence[str] | None) -> list[str]:
    """Names given comma-separated and/or repeated (``["office,maze", "lab"]``), in order,
    repeats dropped."""
    names = [n.strip() for v in values or () for n in v.split(",") if n.strip()]
    return list(dict.fromkeys(names))


def seed_split(seed: int, tuning_seeds: Sequence[int] = TUNING_SEEDS) -> str:
    """``"tuning"`` for a seed the parameters were tuned on, else ``"held-out"``."""
    return TUNING if seed in tuning_seeds else HELD_OUT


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
    max_frames: int | None = None  # stop each simulation after this many frames (tests)
    #: more mappers on the same frames, name -> full config (a sweep's variants)
    variants: dict[str, dict[str, Any]] | None = None

    @property
    def label(self) -> str:
        return f"{self.profile}/{Path(self.world).stem}-s{self.seed}"


@dataclass
class TaskResult:
    task: Task
    evaluations: dict[str, RunEvaluation]
    frames: int
    seconds: float
    resumed: bool = False  # read from an earlier run's RESULT_FILE, not computed now


def _variant_configs(task: Task) -> dict[str, ArtmapConfig]:
    """The task's extra mappers: the baseline (as fusion), then the sweep variants."""
    variants = {}
    if task.baseline is not None:
        variants[BASELINE] = config_from_dict(
            {**task.baseline, "sensors": "fusion"}, "<baseline config>"
        )
    for name, data in (task.variants or {}).items():
        variants[name] = config_from_dict(data, f"<variant {name}>")
    return variants


def run_task(task: Task) -> TaskResult:
    """Simulate one task and write its outputs, then its :data:`RESULT_FILE` (runs in a
    worker process)."""
    import time

    from artmap.io.atomic import atomic_write_bytes
    from artmap.sim.output import write_setup
    from artmap.sim.profile import load_profile
    from artmap.sim.run import simulate
    from artmap.sim.world_spec import load_world

    t0 = time.perf_counter()
    cfg = config_from_dict(task.config, "<experiment config>") if task.config else None
    variants = _variant_configs(task)
    run = simulate(
        load_world(task.world),
        load_profile(task.profile),
        seed=task.seed,
        setups=task.setups,
        config=cfg,
        nthreads=task.nthreads,
        variants=variants,
        max_frames=task.max_frames,
    )
    evs = {
        s: write_setup(Path(task.out) / s, run, s, picture=task.pictures, metric=task.metric)
        for s in (*task.setups, *variants)
    }
    result = TaskResult(task, evs, run.frames, time.perf_counter() - t0)
    record = {"format": RESULT_FORMAT, "task": task, "result": result}
    atomic_write_bytes(Path(task.out) / RESULT_FILE, pickle.dumps(record, protocol=5))
    return result


def load_done(task: Task) -> TaskResult | None:
    """The result of ``task`` from an earlier run, when its :data:`RESULT_FILE` is complete
    and valid: readable, of this format, for the same task (the ray-casting threads may
    differ: they change no result) and with every configuration's ``evaluation.json`` on
    disk. None otherwise (the task runs again)."""
    path = Path(task.out) / RESULT_FILE
    if not path.is_file():
        return None
    try:
        record = pickle.loads(path.read_bytes())
        old, result = record["task"], record["result"]
        ok = (
            record.get("format") == RESULT_FORMAT
            and isinstance(result, TaskResult)
            and dataclasses.replace(old, nthreads=task.nthreads) == task
            and set(result.evaluations) == {*task.setups, *_variant_names(task)}
            and all((Path(task.out) / s / "evaluation.json").is_file() for s in result.evaluations)
        )
    except Exception as exc:  # a truncated or foreign file, a class changed since: redo
        log.info("%s: %s; the task runs again", path, type(exc).__name__)
        return None
    if not ok:
        log.info("%s is for another task or incomplete; the task runs again", path)
        return None
    return dataclasses.replace(result, task=task, resumed=True)


def _variant_names(task: Task) -> list[str]:
    return ([BASELINE] if task.baseline is not None else []) + list(task.variants or {})


#: ``splits[profile][world][split][setup]``: the seed split summaries
Splits = dict[str, dict[str, dict[str, dict[str, SeedSummary]]]]


@dataclass
class ExperimentResult:
    """Per-run results and their aggregates: ``aggregates[profile][setup]``,
    ``by_world[profile][world][setup]`` (pooled over all seeds) and ``splits`` (per seed
    split, :func:`summarize_splits`) for the seeds ``tuning_seeds`` declared tuned on."""

    results: list[TaskResult]
    aggregates: dict[str, dict[str, RunEvaluation]] = field(default_factory=dict)
    by_world: dict[str, dict[str, dict[str, RunEvaluation]]] = field(default_factory=dict)
    splits: Splits = field(default_factory=dict)
    tuning_seeds: tuple[int, ...] = TUNING_SEEDS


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
    max_frames: int | None = None,
    variants: dict[str, ArtmapConfig] | None = None,
    nthreads: int | None = None,
) -> list[Task]:
    """The protocol's tasks; each writes into ``out/<profile>/<world>-s<seed>/<setup>/``.

    ``baseline``: a second fusion configuration mapped on the same frames (e.g. the paper's
    pipeline), written and reported as the setup ``fusion-baseline``. ``variants``: more
    mappers on the same frames, name -> config (a sweep; each written as a setup of its
    name). ``nthreads``: ray-casting threads per task (None: 1 with several workers, else
    all cores).
    """
    data = config_to_dict(config) if config is not None else None
    base = config_to_dict(baseline) if baseline is not None else None
    more = {k: config_to_dict(v) for k, v in variants.items()} if variants else None
    if nthreads is None:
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
            max_frames=max_frames,
            variants=more,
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
    tuning_seeds: Sequence[int] = TUNING_SEEDS,
    executor: Executor | None = None,
    resume: bool = True,
) -> ExperimentResult:
    """Run the tasks and aggregate; seeds in ``tuning_seeds`` are summarised apart from the
    held-out ones.

    Args:
        executor: where the tasks run (:mod:`artmap.parallel`); None: the ``local`` pool of
            ``workers`` processes (1: in this process). One process per task either way: a
            task's results never depend on which tasks ran before it in the same worker.
        resume: a task whose folder holds a valid :data:`RESULT_FILE` of an earlier run is
            not run again (:func:`load_done`); its result is read back.

    Raises:
        artmap.parallel.TaskError: tasks failed after their retries (the others' results
            are written; a rerun with the same folders redoes only the failed ones).
    """
    ex = executor if executor is not None else make_executor("local", workers=workers)
    results = run_all(ex, run_task, tasks, done=load_done if resume else None, on_done=on_done)
    agg, byw = summarize(results)
    tuning = tuple(tuning_seeds)
    return ExperimentResult(results, agg, byw, summarize_splits(results, tuning), tuning)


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


def summarize_splits(
    results: Sequence[TaskResult], tuning_seeds: Sequence[int] = TUNING_SEEDS
) -> Splits:
    """Per profile, world, seed split (tuning / held-out) and setup: the spread across seeds
    and the pooled counts (:class:`artmap.eval.stats.SeedSummary`); splits without runs are
    left out."""
    groups: dict[str, dict[str, dict[str, dict[str, list[tuple[int, RunEvaluation]]]]]] = {}
    for r in results:
        prof, w = Path(r.task.profile).stem, Path(r.task.world).stem
        split = seed_split(r.task.seed, tuning_seeds)
        for s, ev in r.evaluations.items():
            d = groups.setdefault(prof, {}).setdefault(w, {}).setdefault(split, {})
            d.setdefault(s, []).append((r.task.seed, ev))
    return {
        p: {
            w: {
                split: {s: seed_summary(v, f"{p} {w} {split} {s}") for s, v in d[split].items()}
                for split in (TUNING, HELD_OUT)
                if split in d
            }
            for w, d in wd.items()
        }
        for p, wd in groups.items()
    }


def _seed_list(seeds: Sequence[int]) -> str:
    """``0-4,11-12`` for (0, 1, 2, 3, 4, 11, 12)."""
    out: list[str] = []
    ordered = sorted(set(seeds))
    i = 0
    while i < len(ordered):
        j = i
        while j + 1 < len(ordered) and ordered[j + 1] == ordered[j] + 1:
            j += 1
        out.append(str(ordered[i]) if i == j else f"{ordered[i]}-{ordered[j]}")
        i = j + 1
    return ",".join(out)


def splits_markdown(res: ExperimentResult) -> str:
    """The per world and seed split section of the report (means with 95 % intervals)."""
    from artmap.eval.report import seed_table_markdown, table_markdown

    tuning = _seed_list(res.tuning_seeds) or "none"
    lines = [
        "## Tuning and held-out seeds",
        "",
        f"Tuning seeds (artmap's parameters were tuned on them): {tuning}; every other seed "
        "is held out. Per world and sensor setup: found %, correct % and the median "
        "localization error as the mean over seeds ± the half width of a 95 % Student-t "
        "interval across seeds (one seed: no interval); far objects: of the objects detected "
        ">= 10 times from 15-25 m, how many were mapped correctly (pooled over the seeds).",
        "",
    ]
    for prof, wd in res.splits.items():
        for w, sd in wd.items():
            for split, setups in sd.items():
                seeds = next(iter(setups.values())).seeds
                lines += [
                    f"### {prof} / {w} / {split} seeds ({_seed_list(seeds)})",
                    "",
                    seed_table_markdown(setups),
                    "Pooled over these seeds (Table I):",
                    "",
                    table_markdown({s: v.pooled for s, v in setups.items()}),
                ]
    return "\n".join(lines) + "\n"


def experiment_markdown(res: ExperimentResult, command: str = "") -> str:
    """The experiment report: Table I per profile beside the paper's figures, per world too."""
    from artmap.eval.report import PAPER_OF_PROFILE, table_markdown

    lines = ["# artmap simulation experiment", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    n_runs = len(res.results)
    lines += [
        f"{n_runs} simulations; every simulation is mapped with each sensor configuration.",
        "",
    ]
    for prof, setups in res.aggregates.items():
        ref = PAPER_OF_PROFILE.get(prof)
        which = {"ideal": "simulation", "realistic": "real robot"}.get(prof, "")
        lines += [
            f"## Profile `{prof}`"
            + (f" (in brackets: the paper's {which} figures)" if ref else ""),
            "",
        ]
        lines.append(table_markdown(setups, ref))
        for w, d in res.by_world.get(prof, {}).items():
            lines += [f"### {prof} / {w}", "", table_markdown(d), ""]
    if res.splits:
        lines.append(splits_markdown(res))
    lines += [
        "## Runs",
        "",
        "| run | seeds | frames | seconds | "
        + " | ".join(f"{s} found/objects" for s in SETUPS)
        + " |",
    ]
    lines.append("|---|---|---|---|" + "---|" * len(SETUPS))
    for r in res.results:
        cells = [
            f"{r.evaluations[s].found}/{r.evaluations[s].objects}" if s in r.evaluations else "-"
            for s in SETUPS
        ]
        split = seed_split(r.task.seed, res.tuning_seeds)
        lines.append(
            f"| {r.task.label} | {split} | {r.frames} | {r.seconds:.0f} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines) + "\n"


def summary_data(res: ExperimentResult, command: str = "") -> dict[str, Any]:
    """``summary.json``: pooled aggregates (per profile, per world), the seed splits, the runs
    and the paper's figures."""
    from artmap.eval.report import PAPER, summary_dict

    seeds = sorted({r.task.seed for r in res.results})
    return {
        "command": command,
        "seeds": seeds,
        "tuning_seeds": list(res.tuning_seeds),
        "held_out_seeds": [s for s in seeds if s not in res.tuning_seeds],
        "aggregates": {p: summary_dict(d) for p, d in res.aggregates.items()},
        "by_world": {
            p: {w: summary_dict(d) for w, d in wd.items()} for p, wd in res.by_world.items()
        },
        "splits": {
            p: {
                w: {split: {s: v.to_dict() for s, v in sd.items()} for split, sd in wsd.items()}
                for w, wsd in wd.items()
            }
            for p, wd in res.splits.items()
        },
        "runs": [
            {
                "run": r.task.label,
                "world": Path(r.task.world).stem,
                "seed": r.task.seed,
                "profile": Path(r.task.profile).stem,
                "split": seed_split(r.task.seed, res.tuning_seeds),
                "frames": r.frames,
                "seconds": round(r.seconds, 1),
                **{s: ev.to_dict(details=False) for s, ev in r.evaluations.items()},
            }
            for r in res.results
        ],
        "paper": PAPER,
    }


def write_experiment(out: Path, res: ExperimentResult, command: str = "") -> list[Path]:
    """Write ``summary.json``, ``report.md`` and ``found.png`` into ``out``; returns them."""
    from artmap.eval.plots import bar_chart_png
    from artmap.eval.report import PAPER_OF_PROFILE, write_json
    from artmap.io.atomic import atomic_write_text

    return [
        write_json(out / "summary.json", summary_data(res, command)),
        atomic_write_text(out / "report.md", experiment_markdown(res, command)),
        bar_chart_png(
            out / "found.png",
            res.aggregates,
            {p: PAPER_OF_PROFILE[p] for p in res.aggregates if p in PAPER_OF_PROFILE},
        ),
    ]
