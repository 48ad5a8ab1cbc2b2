"""Parameter sweeps: many mapper configurations on the same rendered frames.

A sweep file (YAML, format in ``docs/sweeps.md``) names the variants: a ``grid`` of
dotted config keys, each with a list of values (every combination is a variant), and/or
``variants``, named override dicts; ``base`` overrides apply to all of them first. Each
variant is the experiment's mapper config with its overrides
(:func:`artmap.config.with_overrides`).

Every (world, seed, profile) is simulated once and its frames and detections feed one
mapper per variant (render once, map many: the differences are the mapper's alone);
:func:`write_sweep` writes ``sweep.md`` (one table), ``sweep.png`` (found % per variant
with 95 % intervals) and ``sweep.json`` (found / correct / median error of every variant,
mean and Student-t interval across the runs, :mod:`artmap.eval.stats`).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from artmap.config import ArtmapConfig, with_overrides
from artmap.errors import ConfigError, InputError
from artmap.eval.stats import SeedSummary, seed_summary
from artmap.sim.experiment import ExperimentResult

_KEYS = {"base", "grid", "variants"}


@dataclass(frozen=True)
class Sweep:
    """A sweep's variants, in file order.

    Attributes:
        variants: name -> overrides (dotted config key -> value), ``base`` merged in first.
        source: the file (for messages and ``sweep.json``).
    """

    variants: dict[str, dict[str, Any]]
    source: str = "<sweep>"

    def configs(self, config: ArtmapConfig) -> dict[str, ArtmapConfig]:
        """Every variant's full config: ``config`` with the variant's overrides.

        Raises:
            ConfigError: a bad key or value, naming the file and the variant.
        """
        return {
            name: with_overrides(config, o, f"{self.source} variant {name!r}")
            for name, o in self.variants.items()
        }


def _value_text(v: Any) -> str:
    return json.dumps(v) if isinstance(v, dict | list) else str(v)


def _grid(grid: Any, where: str) -> list[tuple[str, dict[str, Any]]]:
    """``{key: [values]}`` -> every combination, named ``key=value,key=value``."""
    if not isinstance(grid, Mapping) or not grid:
        raise InputError(f"{where}: grid must map config keys to lists of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{where}: grid.{key} must be a non-empty list of values")
    keys = list(grid)
    return [
        (",".join(f"{k}={_value_text(v)}" for k, v in zip(keys, combo, strict=True)),
         dict(zip(keys, combo, strict=True)))
        for combo in itertools.product(*(grid[k] for k in keys))
    ]  # fmt: skip


def _named(variants: Any, where: str) -> list[tuple[str, dict[str, Any]]]:
    """``{name: {overrides}}`` or ``[{name: ..., overrides: {...}}]``."""
    if isinstance(variants, Mapping):
        items = list(variants.items())
    elif isinstance(variants, list):
        items = []
        for i, v in enumerate(variants):
            if not isinstance(v, Mapping) or "name" not in v or set(v) - {"name", "overrides"}:
                raise InputError(
                    f"{where}: variants[{i}] must be {{name: ..., overrides: {{...}}}}"
                )
            items.append((str(v["name"]), v.get("overrides") or {}))
    else:
        raise InputError(f"{where}: variants must map names to overrides, or list them")
    for name, o in items:
        if not isinstance(o, Mapping):
            raise InputError(f"{where}: variant {name!r}: overrides must be a mapping")
    return [(str(n), dict(o)) for n, o in items]


def sweep_from_dict(data: Any, source: str = "<sweep>") -> Sweep:
    """A :class:`Sweep` from a parsed sweep file.

    Raises:
        InputError: one line naming the file and what is wrong (no variants, an unknown
            top-level key, a grid value that is not a list, two variants of one name, a
            name with a ``/``).
    """
    if not isinstance(data, Mapping) or not data:
        raise InputError(f"{source}: a sweep needs 'grid' and/or 'variants'")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise InputError(f"{source}: unknown key {unknown[0]!r} (known: base, grid, variants)")
    base = data.get("base") or {}
    if not isinstance(base, Mapping):
        raise InputError(f"{source}: base must be a mapping of config overrides")
    items = _named(data["variants"], source) if "variants" in data else []
    items += _grid(data["grid"], source) if "grid" in data else []
    if not items:
        raise InputError(f"{source}: a sweep needs 'grid' and/or 'variants'")
    names = [n for n, _ in items]
    for n in names:
        if names.count(n) > 1:
            raise InputError(f"{source}: two variants are named {n!r}")
        if not n or "/" in n or n.startswith("."):
            raise InputError(f"{source}: variant name {n!r} cannot be a folder name")
    return Sweep({n: {**base, **o} for n, o in items}, source)


def load_sweep(path: Path) -> Sweep:
    """Read a sweep file (:func:`sweep_from_dict`)."""
    from artmap.io.yamlfile import read_yaml_file

    return sweep_from_dict(read_yaml_file(path, InputError, "sweep file"), str(path))


#: ``per_profile[profile][variant]`` and ``per_world[profile][world][variant]``
Summaries = dict[str, dict[str, SeedSummary]]


def summarize_sweep(
    res: ExperimentResult,
) -> tuple[Summaries, dict[str, Summaries]]:
    """Per profile and variant, and per profile, world and variant: the spread across the
    runs (every world and seed; per world: its seeds) and the pooled counts."""
    runs: dict[str, dict[str, list[Any]]] = {}
    worlds: dict[str, dict[str, dict[str, list[Any]]]] = {}
    for r in res.results:
        p, w = Path(r.task.profile).stem, Path(r.task.world).stem
        for v, ev in r.evaluations.items():
            runs.setdefault(p, {}).setdefault(v, []).append((r.task.seed, ev))
            worlds.setdefault(p, {}).setdefault(w, {}).setdefault(v, []).append((r.task.seed, ev))
    per_profile = {
        p: {v: seed_summary(x, f"{p} {v}") for v, x in d.items()} for p, d in runs.items()
    }
    per_world = {
        p: {w: {v: seed_summary(x, f"{p} {w} {v}") for v, x in d.items()} for w, d in wd.items()}
        for p, wd in worlds.items()
    }
    return per_profile, per_world


def sweep_markdown(sweep: Sweep, per_profile: Summaries, per_world: dict[str, Summaries],
                   command: str = "") -> str:  # fmt: skip
    """``sweep.md``: per profile one row per variant (then the same per world)."""
    lines = ["# artmap sweep", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    lines += [
        f"{len(sweep.variants)} variants from `{sweep.source}`, each mapping the same frames. "
        "Found %, correct % and the median localization error: mean over the runs ± the half "
        "width of a 95 % Student-t interval across them (one run: no interval); pooled: the "
        "runs' counts summed.",
        "",
    ]
    for prof, d in per_profile.items():
        lines += [f"## Profile `{prof}`", "", _table(sweep, d)]
        for w, wd in per_world.get(prof, {}).items():
            if len(per_world[prof]) > 1:
                lines += [f"### {prof} / {w}", "", _table(sweep, wd)]
    return "\n".join(lines) + "\n"


def _table(sweep: Sweep, d: dict[str, SeedSummary]) -> str:
    rows = [
        "| variant | overrides | runs | found % | correct % | median error [m] | found / objects |",
        "|---|---|---|---|---|---|---|",
    ]
    for v, s in d.items():
        o = ", ".join(f"`{k}: {_value_text(x)}`" for k, x in sweep.variants.get(v, {}).items())
        rows.append(
            f"| {v} | {o or '-'} | {len(s.seeds)} | {s.found_pct.format(note=False)} | "
            f"{s.correct_pct.format(note=False)} | {s.median_error.format(3, note=False)} | "
            f"{s.pooled.found}/{s.pooled.objects} |"
        )
    return "\n".join(rows) + "\n"


def sweep_data(sweep: Sweep, res: ExperimentResult, per_profile: Summaries,
               per_world: dict[str, Summaries], command: str = "") -> dict[str, Any]:  # fmt: skip
    """``sweep.json``: the variants and, per profile (and world), every variant's figures."""
    return {
        "command": command,
        "sweep": sweep.source,
        "variants": sweep.variants,
        "seeds": sorted({r.task.seed for r in res.results}),
        "worlds": sorted({Path(r.task.world).stem for r in res.results}),
        "results": {p: {v: s.to_dict() for v, s in d.items()} for p, d in per_profile.items()},
        "by_world": {
            p: {w: {v: s.to_dict() for v, s in wd.items()} for w, wd in d.items()}
            for p, d in per_world.items()
        },
    }


def sweep_png(path: Path, per_profile: Summaries) -> Path:
    """Found % per variant (a dot at the mean, a bar over the 95 % interval), one panel per
    profile; variants top to bottom in file order."""
    from artmap.errors import require
    from artmap.io.atomic import atomic_write_bytes

    mpl: Any = require("matplotlib", "sim")
    mpl.use("Agg")
    import io

    import matplotlib.pyplot as plt

    names = list(next(iter(per_profile.values())))
    fig, axes = plt.subplots(1, len(per_profile), figsize=(4.5 * len(per_profile) + 2,
                             0.45 * len(names) + 1.5), squeeze=False, sharey=True)  # fmt: skip
    for ax, (prof, d) in zip(axes[0], per_profile.items(), strict=True):
        means = [d[n].found_pct.mean for n in names]
        half = [d[n].found_pct.half_width or 0.0 for n in names]
        ys = list(range(len(names)))[::-1]
        ax.errorbar(means, ys, xerr=half, fmt="o", capsize=3, color="#1f77b4")
        ax.set_title(f"profile {prof}")
        ax.set_xlabel("found % (mean, 95 % interval)")
        lo = min((m - h for m, h in zip(means, half, strict=True) if math.isfinite(m)), default=0)
        ax.set_xlim(max(0.0, lo - 5), 100.5)
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(list(range(len(names)))[::-1], names)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def write_sweep(out: Path, sweep: Sweep, res: ExperimentResult, command: str = "") -> list[Path]:
    """Write ``sweep.json``, ``sweep.md`` and ``sweep.png`` into ``out``; returns them."""
    from artmap.eval.report import write_json
    from artmap.io.atomic import atomic_write_text

    per_profile, per_world = summarize_sweep(res)
    return [
        write_json(out / "sweep.json", sweep_data(sweep, res, per_profile, per_world, command)),
        atomic_write_text(out / "sweep.md", sweep_markdown(sweep, per_profile, per_world, command)),
        sweep_png(out / "sweep.png", per_profile),
    ]


def check_variant_names(names: Sequence[str], setups: Sequence[str]) -> None:
    """Variant names that would share a folder with a sensor setup are refused."""
    clash = sorted(set(names) & set(setups))
    if clash:
        raise ConfigError(f"sweep variant {clash[0]!r} has the name of a sensor setup")
