"""Pictures: a top-down map of a run, and the per-configuration bar chart (paper's Fig. 3)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from artmap.eval.groundtruth import GroundTruth
from artmap.eval.metrics import Outcome, RunEvaluation

OUTCOME_COLOURS = {
    Outcome.CORRECT: "#2ca02c",
    Outcome.DUPLICATE: "#1f77b4",
    Outcome.WRONG_LOCALIZATION: "#e377c2",
    Outcome.WRONG_CLASSIFICATION: "#d62728",
}
CLASS_COLOURS = {
    "person": "#d62728",
    "couch": "#1f77b4",
    "vase": "#ff7f0e",
    "plant": "#2ca02c",
    "chair": "#9467bd",
}


def _pyplot() -> Any:
    from artmap.errors import require

    mpl: Any = require("matplotlib", "sim")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _rect_patch(plt: Any, cx: float, cy: float, sx: float, sy: float, yaw: float, **kw: Any) -> Any:
    c, s = math.cos(yaw), math.sin(yaw)
    pts = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 2
    pts = pts @ np.array([[c, s], [-s, c]]) + (cx, cy)
    return plt.Polygon(pts, closed=True, **kw)


def _draw_world(ax: Any, plt: Any, gt: GroundTruth) -> None:
    """The floor, the walls, the obstacles and the robot path."""
    if gt.floor is not None:
        (x0, y0), (x1, y1) = gt.floor
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fc="#f4f4f0", ec="none"))
    for (a, b), t in ((w[:2], w[2]) for w in gt.walls):
        ax.plot(
            [a[0], b[0]], [a[1], b[1]], color="#333333", lw=max(1.0, 20 * t), solid_capstyle="butt"
        )
    for o in gt.obstacles:
        p, s = o.get("position", (0, 0)), o.get("size", (0.1, 0.1, 0.1))
        ax.add_patch(
            _rect_patch(plt, p[0], p[1], s[0], s[1], o.get("yaw", 0.0), fc="#bbbbbb", ec="#888888")
        )
    if len(gt.trajectory):
        ax.plot(
            gt.trajectory[:, 0],
            gt.trajectory[:, 1],
            color="#999999",
            lw=1,
            ls="--",
            label="robot path",
        )


def _draw_objects(ax: Any, plt: Any, gt: GroundTruth, found: Mapping[int, bool]) -> None:
    """Ground-truth objects: their footprint and a circle of their radius (solid: found)."""
    for obj in gt.objects:
        col = CLASS_COLOURS.get(obj.class_name, "#7f7f7f")
        if obj.path is not None:  # a moving object: its walk, dash-dotted
            walk = np.asarray(obj.path)
            ax.plot(walk[:, 0], walk[:, 1], color=col, lw=1.0, ls="-.", alpha=0.7)
        if obj.size is not None:
            ax.add_patch(
                _rect_patch(
                    plt,
                    obj.position[0],
                    obj.position[1],
                    obj.size[0],
                    obj.size[1],
                    obj.yaw,
                    fc=col,
                    alpha=0.25,
                    ec="none",
                )
            )
        ax.add_patch(
            plt.Circle(
                obj.position[:2],
                obj.radius,
                fill=False,
                ec=col,
                lw=1.5 if found.get(obj.id) else 0.8,
                ls="-" if found.get(obj.id) else ":",
            )
        )


def _draw_artifacts(ax: Any, ev: RunEvaluation) -> None:
    """The artifacts, one marker colour per outcome."""
    for out in Outcome:
        pts = [a.position for a in ev.outcomes if a.outcome is out]
        if pts:
            arr = np.asarray(pts)
            ax.scatter(
                arr[:, 0],
                arr[:, 1],
                s=28,
                marker="x" if out is not Outcome.CORRECT else "o",
                color=OUTCOME_COLOURS[out],
                label=f"{out.value} ({len(pts)})",
                zorder=5,
            )


def map_png(
    path: str | Path, gt: GroundTruth, ev: RunEvaluation, title: str = "", dpi: int = 110
) -> Path:
    """Top-down map: walls, the robot path, ground-truth objects (circles of their real
    radius, coloured by class) and artifacts (markers coloured by outcome)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 7))
    _draw_world(ax, plt, gt)
    _draw_objects(ax, plt, gt, ev.object_found)
    _draw_artifacts(ax, ev)
    for cls, col in CLASS_COLOURS.items():
        if any(o.class_name == cls for o in gt.objects):
            ax.plot([], [], color=col, lw=2, label=f"{cls} (truth)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        title
        or f"found {ev.found}/{ev.objects} objects, {ev.counts['correct']}/{ev.artifacts} artifacts correct"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def bar_chart_png(
    path: str | Path,
    results: Mapping[str, Mapping[str, RunEvaluation]],
    paper: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
    setups: Sequence[str] = ("camera", "lidar", "fusion"),
) -> Path:
    """Found % per sensor configuration, one block per profile (the paper's Fig. 3),
    with the paper's figures as outlined bars when given (keys: profile -> paper block)."""
    plt = _pyplot()
    profiles = list(results)
    fig, ax = plt.subplots(figsize=(2.8 * len(profiles) + 1.5, 4))
    width = 0.8 / len(setups)
    colours = ["#1f77b4", "#2ca02c", "#d62728"]
    for i, prof in enumerate(profiles):
        for j, s in enumerate(setups):
            ev = results[prof].get(s)
            if ev is None:
                continue
            x = i + (j - (len(setups) - 1) / 2) * width
            ax.bar(x, ev.found_pct, width * 0.9, color=colours[j % 3], label=s if i == 0 else None)
            ax.text(x, ev.found_pct + 1, f"{ev.found_pct:.0f}", ha="center", fontsize=8)
            if paper and prof in paper and s in paper[prof]:
                ax.bar(
                    x,
                    paper[prof][s]["found_pct"],
                    width * 0.9,
                    fill=False,
                    ec="black",
                    ls="--",
                    lw=1,
                    label="paper" if i == 0 and j == 0 else None,
                )
    ax.set_xticks(range(len(profiles)), profiles)
    ax.set_ylabel("correctly mapped objects [% of objects]")
    ax.set_ylim(0, 110)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
