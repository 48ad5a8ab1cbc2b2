"""Reports of evaluations: JSON, Markdown tables, and rich console tables."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from artmap.eval.metrics import FAR_MIN_DETECTIONS, Outcome, RunEvaluation
from artmap.eval.stats import SeedSummary
from artmap.io.atomic import atomic_write_text

#: The paper's figures (Table I, Section IV): simulation and real robot.
PAPER: dict[str, dict[str, dict[str, float]]] = {
    "simulation": {
        "camera": {"found_pct": 92, "correct_pct": 92, "correct": 386, "wrong_localization": 12,
                   "duplicate": 19, "wrong_classification": 0, "artifacts": 417, "objects": 422},
        "lidar": {"found_pct": 93, "correct_pct": 91, "correct": 391, "wrong_localization": 13,
                  "duplicate": 24, "wrong_classification": 0, "artifacts": 428, "objects": 422},
        "fusion": {"found_pct": 99, "correct_pct": 95, "correct": 416, "wrong_localization": 7,
                   "duplicate": 15, "wrong_classification": 0, "artifacts": 433, "objects": 422},
    },
    "real": {
        "camera": {"found_pct": 85, "correct_pct": 76, "correct": 86, "wrong_localization": 10,
                   "duplicate": 10, "wrong_classification": 7, "artifacts": 113, "objects": 101},
        "lidar": {"found_pct": 80, "correct_pct": 68, "correct": 81, "wrong_localization": 14,
                  "duplicate": 14, "wrong_classification": 11, "artifacts": 120, "objects": 101},
        "fusion": {"found_pct": 98, "correct_pct": 88, "correct": 99, "wrong_localization": 2,
                   "duplicate": 6, "wrong_classification": 6, "artifacts": 113, "objects": 101},
    },
}  # fmt: skip

#: the paper's block each simulator profile is compared with
PAPER_OF_PROFILE: dict[str, dict[str, dict[str, float]]] = {
    "ideal": PAPER["simulation"],
    "realistic": PAPER["real"],
}

_ROWS = [
    ("Correct detection", Outcome.CORRECT.value),
    ("Wrong localization", Outcome.WRONG_LOCALIZATION.value),
    ("Duplication", Outcome.DUPLICATE.value),
    ("Wrong classification", Outcome.WRONG_CLASSIFICATION.value),
]


def _f(x: float | None, digits: int = 1) -> str:
    return (
        "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"
    )


def run_markdown(ev: RunEvaluation, title: str = "") -> str:
    """A Markdown report of one map's evaluation."""
    lines = [f"# {title or ev.name or 'evaluation'}", ""]
    lines += [
        "| metric | value |",
        "|---|---|",
        f"| objects | {ev.objects} |",
        f"| artifacts (detections) | {ev.artifacts} |",
        f"| found | {ev.found} ({_f(ev.found_pct)} %) |",
        f"| correct | {ev.counts['correct']} ({_f(ev.correct_pct)} % of artifacts) |",
    ]
    for label, key in _ROWS[1:]:
        lines.append(f"| {label.lower()} | {ev.counts[key]} |")
    lines += [
        f"| localization error, median / p90 [m] | {_f(ev.median_error, 3)} / {_f(ev.p90_error, 3)} |",
        f"| nearest / farthest detection of a found object [m] | {_f(ev.nearest, 2)} / {_f(ev.farthest, 2)} |",
        f"| farthest correctly mapped object [m] | {_f(ev.farthest_correct, 2)} |",
    ]
    if ev.seen_objects is not None:
        lines.append(f"| objects the detector ever saw | {ev.seen_objects} |")
    if ev.far_objects is not None:
        lines.append(f"| {_FAR_LABEL} | {far_cell(ev)} |")
    if ev.moving_objects:
        lines.append(
            f"| moving objects / artifacts on their paths (not scored) | {ev.moving_objects} / "
            f"{ev.moving_artifacts} |"
        )
    lines += ["", "| class | objects | found |", "|---|---|---|"]
    for cls, n in ev.objects_by_class.items():
        lines.append(f"| {cls} | {n} | {ev.found_by_class.get(cls, 0)} |")
    lines += ["", f"Distances in the {'floor plane' if ev.metric == 'xy' else '3-D space'}.", ""]
    return "\n".join(lines)


_FAR_LABEL = f"far objects mapped (>= {FAR_MIN_DETECTIONS} detections at 15-25 m)"


def far_cell(ev: RunEvaluation) -> str:
    """``5/6 (83.3 %)`` far objects found; ``-`` when not recorded, ``0/0`` when none."""
    if ev.far_objects is None or ev.far_found is None:
        return "-"
    if not ev.far_objects:
        return "0/0"
    return f"{ev.far_found}/{ev.far_objects} ({_f(ev.far_found_pct)} %)"


def seed_table_markdown(summaries: Mapping[str, SeedSummary]) -> str:
    """One row per sensor setup: runs, found %, correct %, median error (mean ± 95 % half
    width across seeds) and far objects mapped (pooled)."""
    lines = [
        "| setup | runs | found % | correct % | median error [m] | far objects mapped |",
        "|---|---|---|---|---|---|",
    ]
    for s, v in summaries.items():
        lines.append(
            f"| {s} | {len(v.seeds)} | {v.found_pct.format(note=False)} | "
            f"{v.correct_pct.format(note=False)} | {v.median_error.format(3, note=False)} | "
            f"{far_cell(v.pooled)} |"
        )
    if _one_seed(summaries):
        lines += ["", "One seed: no interval."]
    return "\n".join(lines) + "\n"


def _one_seed(summaries: Mapping[str, SeedSummary]) -> bool:
    return any(len(v.seeds) == 1 for v in summaries.values())


def seed_rich_table(summaries: Mapping[str, SeedSummary], title: str) -> Any:
    """A rich Table of :func:`seed_table_markdown`."""
    from rich.table import Table

    t = Table(title=title, caption="one seed: no interval" if _one_seed(summaries) else None)
    for col in ("setup", "runs", "found %", "correct %", "median error [m]", "far mapped"):
        t.add_column(col, justify="left" if col == "setup" else "right")
    for s, v in summaries.items():
        t.add_row(
            s, str(len(v.seeds)), v.found_pct.format(note=False),
            v.correct_pct.format(note=False), v.median_error.format(3, note=False),
            far_cell(v.pooled),
        )  # fmt: skip
    return t


def table_markdown(
    results: Mapping[str, RunEvaluation], paper: Mapping[str, Mapping[str, float]] | None = None
) -> str:
    """The Table I equivalent for sensor configurations (columns), with the paper's figures."""
    setups = list(results)
    head = "| | " + " | ".join(setups) + " |"
    if paper:
        head = "| | " + " | ".join(f"{s} (paper)" for s in setups) + " |"
    lines = [head, "|---" * (len(setups) + 1) + "|"]

    def cell(s: str, ours: Any, key: str, pct: bool = False) -> str:
        v = _f(ours) if pct else str(ours)
        if paper and s in paper and key in paper[s]:
            p = paper[s][key]
            v += f" ({p:.0f})" if pct else f" ({int(p)})"
        return v

    for label, key in _ROWS:
        lines.append(
            f"| **{label}** | "
            + " | ".join(cell(s, results[s].counts[key], key) for s in setups)
            + " |"
        )
    lines.append(
        "| **Total detections** | "
        + " | ".join(cell(s, results[s].artifacts, "artifacts") for s in setups)
        + " |"
    )
    lines.append(
        "| **Total objects** | "
        + " | ".join(cell(s, results[s].objects, "objects") for s in setups)
        + " |"
    )
    lines.append(
        "| **Found %** | "
        + " | ".join(cell(s, results[s].found_pct, "found_pct", True) for s in setups)
        + " |"
    )
    lines.append(
        "| **Correct %** | "
        + " | ".join(cell(s, results[s].correct_pct, "correct_pct", True) for s in setups)
        + " |"
    )
    lines.append(
        "| median / p90 error [m] | "
        + " | ".join(
            f"{_f(results[s].median_error, 3)} / {_f(results[s].p90_error, 3)}" for s in setups
        )
        + " |"
    )
    lines.append(
        "| nearest / farthest detection of a found object [m] | "
        + " | ".join(f"{_f(results[s].nearest, 2)} / {_f(results[s].farthest, 2)}" for s in setups)
        + " |"
    )
    lines.append(
        "| farthest correctly mapped object [m] | "
        + " | ".join(_f(results[s].farthest_correct, 2) for s in setups)
        + " |"
    )
    if any(r.far_objects is not None for r in results.values()):
        lines.append(f"| {_FAR_LABEL} | " + " | ".join(far_cell(results[s]) for s in setups) + " |")
    return "\n".join(lines) + "\n"


def rich_table(
    results: Mapping[str, RunEvaluation], title: str, paper: Mapping | None = None
) -> Any:
    """A rich Table of :func:`table_markdown` (paper figures in brackets)."""
    from rich.table import Table

    t = Table(title=title)
    t.add_column("")
    for s in results:
        t.add_column(s + (" (paper)" if paper else ""), justify="right")

    def p(s: str, key: str, pct: bool = False) -> str:
        if not paper or s not in paper or key not in paper[s]:
            return ""
        return f" ({paper[s][key]:.0f})" if pct else f" ({int(paper[s][key])})"

    for label, key in _ROWS:
        t.add_row(label, *(f"{r.counts[key]}{p(s, key)}" for s, r in results.items()))
    t.add_row(
        "Total detections", *(f"{r.artifacts}{p(s, 'artifacts')}" for s, r in results.items())
    )
    t.add_row("Total objects", *(f"{r.objects}{p(s, 'objects')}" for s, r in results.items()))
    t.add_row(
        "Found %", *(f"{_f(r.found_pct)}{p(s, 'found_pct', True)}" for s, r in results.items())
    )
    t.add_row(
        "Correct %",
        *(f"{_f(r.correct_pct)}{p(s, 'correct_pct', True)}" for s, r in results.items()),
    )
    t.add_row("Median error [m]", *(_f(r.median_error, 3) for r in results.values()))
    t.add_row("p90 error [m]", *(_f(r.p90_error, 3) for r in results.values()))
    t.add_row(
        "Nearest / farthest detection [m]",
        *(f"{_f(r.nearest, 2)} / {_f(r.farthest, 2)}" for r in results.values()),
    )
    t.add_row(
        "Farthest correctly mapped [m]", *(_f(r.farthest_correct, 2) for r in results.values())
    )
    if any(r.far_objects is not None for r in results.values()):
        t.add_row("Far objects mapped", *(far_cell(r) for r in results.values()))
    return t


def write_json(path: str | Path, data: Any) -> Path:
    """Write JSON atomically."""
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def summary_dict(results: Mapping[str, RunEvaluation]) -> dict[str, Any]:
    return {k: v.to_dict(details=False) for k, v in results.items()}


def evaluations_by_setup(
    items: Sequence[tuple[str, RunEvaluation]],
) -> dict[str, list[RunEvaluation]]:
    out: dict[str, list[RunEvaluation]] = {}
    for k, v in items:
        out.setdefault(k, []).append(v)
    return out
