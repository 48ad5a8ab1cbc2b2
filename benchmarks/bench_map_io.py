"""Map file I/O cost: ``save_map``, ``load_map`` and ``artmap show`` at 1k / 25k / 100k artifacts.

A map of N stable artifacts (random positions in a 200 m square, 8 classes, both
sensors) plus N / 100 tombstones is saved, loaded back and shown with the CLI
(``artmap show``, a fresh process: interpreter start-up included). Each step is
timed once per size (``--repeat`` for the best of several), in wall and CPU
seconds; whether PyYAML has the C ``libyaml`` loader/dumper is printed.

Run: ``python benchmarks/bench_map_io.py`` (``--sizes 1000 25000`` for a subset).
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from artmap.core.artifact_map import ArtifactMap, Tombstone
from artmap.core.types import Artifact
from artmap.io.map_yaml import load_map, save_map

CLASSES = ("backpack", "helmet", "drill", "extinguisher", "rope", "phone", "survivor", "vent")


def make_map(n: int, seed: int = 0) -> ArtifactMap:
    """N stable artifacts and N // 100 tombstones with random (seeded) values."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-100.0, 100.0, (n, 3))
    radius = rng.uniform(0.1, 0.8, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    var = rng.uniform(0.0, 0.05, n)
    obs = rng.integers(5, 500, n)
    t0 = rng.integers(0, 10**12, n)
    artifacts = [
        Artifact(
            id=i,
            class_name=CLASSES[i % len(CLASSES)],
            position=pos[i],
            radius=float(radius[i]),
            view_angle=float(phi[i]),
            variance=float(var[i]),
            observations=int(obs[i]),
            first_seen=int(t0[i]),
            last_seen=int(t0[i]) + 10**9,
            stable=True,
            sensor_counts={"camera": int(obs[i]), "lidar": int(obs[i]) // 2},
        )
        for i in range(n)
    ]
    tombstones = tuple(
        Tombstone(n + i, "rope", (1.0 * i, 2.0, 0.5), 0.3, "2026-01-01T00:00:00Z", "ui", "dup")
        for i in range(n // 100)
    )
    m = ArtifactMap.create(artifacts, frame_id="map", generator="bench_map_io")
    return ArtifactMap(
        artifacts=m.artifacts,
        frame_id=m.frame_id,
        created=m.created,
        generator=m.generator,
        tombstones=tombstones,
    )


def timed(repeat: int, fn: Callable[[], object]) -> tuple[float, float]:
    """The fastest of ``repeat`` runs of ``fn()``: ``(wall s, CPU s)``, child processes included.

    CPU time (user + system) is printed too because wall time on a loaded
    machine mostly measures the other processes.
    """
    best = (math.inf, math.inf)
    for _ in range(repeat):
        c0 = _cpu()
        t = time.perf_counter()
        fn()
        wall = time.perf_counter() - t
        best = min(best, (wall, _cpu() - c0))
    return best


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 25_000, 100_000])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--no-show", action="store_true", help="skip the `artmap show` step")
    args = ap.parse_args()
    c_yaml = getattr(yaml, "__with_libyaml__", False)
    print(f"PyYAML {yaml.__version__}, libyaml available: {c_yaml}")
    print("wall s (CPU s)")
    print(f"{'artifacts':>10} {'file MiB':>9} {'save':>16} {'load':>16} {'show':>16}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            m = make_map(n)
            path = Path(tmp) / f"map_{n}.yaml"
            t_save = timed(args.repeat, lambda: save_map(m, path))  # noqa: B023 (called at once)
            t_load = timed(args.repeat, lambda: load_map(path))  # noqa: B023
            loaded = load_map(path)
            assert len(loaded.artifacts) == n and len(loaded.tombstones) == n // 100
            t_show = (math.nan, math.nan)
            if not args.no_show:
                cmd = [sys.executable, "-m", "artmap.cli.main", "show", str(path)]
                t_show = timed(
                    args.repeat,
                    lambda: subprocess.run(cmd, check=True, capture_output=True),  # noqa: B023
                )
            mib = path.stat().st_size / 2**20
            cells = " ".join(f"{w:>7.2f} ({c:>6.2f})" for w, c in (t_save, t_load, t_show))
            print(f"{n:>10} {mib:>9.1f} {cells}", flush=True)


if __name__ == "__main__":
    main()
