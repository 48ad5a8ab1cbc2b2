"""Artifacts manager association cost (Section III-B) with a large map already built.

The map holds N artifacts (1k, 100k or 1M) at random positions over a
1000 x 1000 x 2 m area, 8 classes mixed, radii 0.3-0.8 m; half of them have
been seen 5 times and promoted to the stable buffer by a stabilizer pass, the
rest are temporary. Then batches of prebuilt observations (not timed) go
through ``ArtifactsManager.update``: 80% land within a few centimetres of an
existing artifact of their class (they associate and update its filter), 20%
land anywhere (they mostly create new artifacts). The figure is wall time per
observation, median over rounds, for per-frame batches of 5 (as the mapper
calls it) and for one call with the whole round.

Observations without a covariance take the radius gate and the moving average; with one
(every observation the mapper makes has one) the Mahalanobis gate and the precision-weighted
mean (docs/uncertainty.md): both are timed.

The map is built once per size and gate through ``ArtifactsManager.update`` itself (not
timed; about 100 s for 1M artifacts on one core); each timed variant runs in a fresh
process that builds its own map (at 1M artifacts both variants share one build). Printed beside the
figures: the build time and the memory of the map, RSS growth over the build divided by
the number of artifacts (bytes per artifact, the truth list excluded).

Run: ``python benchmarks/bench_manager.py`` (``--sizes 1000,100000`` for fewer sizes,
``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import sys
import time

import numpy as np

from artmap.core.manager import ArtifactsManager
from artmap.core.params import ManagerParams
from artmap.core.types import Observation, Sensor

S = 1_000_000_000
CLASSES = ("backpack", "drill", "extinguisher", "helmet", "rope", "survivor", "vent", "phone")
EXTENT = np.array([1000.0, 1000.0, 2.0])
SENSORS = frozenset({Sensor.CAMERA, Sensor.LIDAR})


#: set by ``bench(covariance=True)``: every observation carries this covariance, so the
#: manager takes its Mahalanobis gate and precision-weighted mean (docs/uncertainty.md)
_COVARIANCE: list[np.ndarray | None] = [None]


def observation(cls: str, p: np.ndarray, r: float, stamp: int, angle: float) -> Observation:
    return Observation(
        class_name=cls,
        position=p,
        radius=r,
        view_angle=angle,
        sensors=SENSORS,
        distance=3.0,
        stamp=stamp,
        covariance=_COVARIANCE[0],
    )


def build_from(truth: list[tuple], rng: np.random.Generator) -> ArtifactsManager:
    """A manager holding the ``truth`` artifacts (half stable), built through ``update``."""
    m = ArtifactsManager(ManagerParams(stabilizer="inline"))
    t = 0
    m.update(observation(c, p, r, t, 0.0) for c, p, r in truth)
    for k in range(4):  # half of them seen 5 times, consistently: promoted
        t = (k + 1) * S // 10
        m.update(
            observation(c, p + rng.normal(0.0, 0.01, 3), r, t, 0.1 * k)
            for c, p, r in truth[: len(truth) // 2]
        )
    m.stabilize()
    return m


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (Linux /proc)."""
    with open(f"/proc/{os.getpid()}/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def make_round(truth: list[tuple], n_obs: int, stamp: int, rng: np.random.Generator) -> list:
    """``n_obs`` prebuilt observations: 80% near a known artifact, 20% anywhere."""
    out = []
    pick = rng.integers(0, len(truth), n_obs)
    far = rng.random(n_obs) < 0.2
    for i in range(n_obs):
        cls, p, r = truth[pick[i]]
        if far[i]:
            p = rng.random(3) * EXTENT
        else:
            p = p + rng.normal(0.0, 0.03, 3)
        out.append(observation(cls, p, r * rng.uniform(0.9, 1.1), stamp, rng.uniform(-3, 3)))
    return out


def timed(
    m: ArtifactsManager, truth: list[tuple], n_obs: int, rounds: int, batch: int, seed: int
) -> tuple[float, float, dict]:
    """Median wall and CPU µs per observation over ``rounds`` rounds of ``n_obs`` prebuilt
    observations (plus one warm-up round) through ``m``, in batches of ``batch``."""
    rng = np.random.default_rng(seed + 1)
    data = [make_round(truth, n_obs, S + k * S // 10, rng) for k in range(rounds + 1)]
    wall, cpu = [], []
    for k, obs in enumerate(data):
        batches = [obs[i : i + batch] for i in range(0, len(obs), batch)]
        t0, c0 = time.perf_counter(), time.thread_time()
        for b in batches:
            m.update(b)
        dt, dc = time.perf_counter() - t0, time.thread_time() - c0
        if k:  # the first round is a warm-up
            wall.append(1e6 * dt / len(obs))
            cpu.append(1e6 * dc / len(obs))
    stats = {"artifacts": len(m), "stable": len(m.stable_artifacts())}
    return statistics.median(wall), statistics.median(cpu), stats


def bench(
    n_map: int,
    n_obs: int,
    rounds: int,
    batches: list[int],
    seed: int = 0,
    covariance: bool = False,
) -> dict:
    """Build a map of ``n_map`` artifacts (``covariance``: every observation with a 0.1 m
    sigma covariance; not timed), then time rounds in batches of each of ``batches`` on it,
    one after the other. Run in a fresh process (:func:`bench_in_subprocess`), the RSS growth
    over the build is the map's memory."""
    _COVARIANCE[0] = np.diag([0.01, 0.01, 0.01]) if covariance else None
    rng = np.random.default_rng(seed)
    pos = rng.random((n_map, 3)) * EXTENT  # the truth, drawn before the map's memory is read
    cls = rng.integers(0, len(CLASSES), n_map)
    rad = rng.uniform(0.3, 0.8, n_map)
    truth = [(CLASSES[c], p, r) for c, p, r in zip(cls, pos, rad, strict=True)]
    gc.collect()
    rss0, c0 = rss_bytes(), time.process_time()
    m = build_from(truth, rng)
    gc.collect()
    built = {
        "build_s": time.process_time() - c0,
        "bytes_per_artifact": (rss_bytes() - rss0) / len(m),
    }
    out: dict = {"batches": []}
    for batch in batches:
        wall, cpu, stats = timed(m, truth, n_obs, rounds, batch, seed)
        out["batches"].append({**built, "wall": wall, "cpu": cpu, **stats})
    return out


def bench_in_subprocess(
    n_map: int, n_obs: int, rounds: int, batches: list[int], covariance: bool, cpu: int | None
) -> list[dict]:
    """:func:`bench` in a fresh interpreter (a clean heap for the memory figure)."""
    import subprocess

    spec = json.dumps([n_map, n_obs, rounds, batches, covariance])
    cmd = [sys.executable, __file__, "--one", spec, "--side", repr(float(EXTENT[0]))]
    cmd += [] if cpu is None else ["--cpu", str(cpu)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])["batches"]  # type: ignore[no-any-return]


def measure(
    n_map: int, n_obs: int, rounds: int, covariance: bool, cpu: int | None
) -> tuple[dict, dict]:
    """(batches of 5, one call per round): each on a freshly built map, except at 1M
    artifacts and more, where both run on one build, one after the other (a build takes
    minutes; the first variant's ~14k new artifacts are 1.4 % of the map)."""
    if n_map >= 1_000_000:
        r5, rn = bench_in_subprocess(n_map, n_obs, rounds, [5, n_obs], covariance, cpu)
        return r5, rn
    return (
        bench_in_subprocess(n_map, n_obs, rounds, [5], covariance, cpu)[0],
        bench_in_subprocess(n_map, n_obs, rounds, [n_obs], covariance, cpu)[0],
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small rounds: a smoke run for CI")
    ap.add_argument("--cpu", type=int, default=None, help="core to pin to (default: first)")
    ap.add_argument(
        "--sizes", default="1000,100000,1000000", help="artifacts in the map, comma-separated"
    )
    ap.add_argument(
        "--side", type=float, default=1000.0, help="side of the square map area [m] (1000)"
    )
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: one bench() call, JSON out
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        cpu = args.cpu if args.cpu is not None else min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
    EXTENT[:2] = args.side
    if args.one:
        n_map, n_obs, rounds, batches, cov = json.loads(args.one)
        print(json.dumps(bench(n_map, n_obs, rounds, batches, covariance=cov)))
        return 0
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = Console(width=140)
    sizes = [int(v) for v in args.sizes.split(",")]
    n_obs, rounds = (1000, 3) if args.quick else (10_000, 7)
    if args.quick:
        sizes = [n for n in sizes if n <= 100_000]
    table = Table(
        title="ArtifactsManager.update, one core, µs per observation (median over rounds)",
        box=box.MARKDOWN,
    )
    cols = ("gate", "artifacts in map", "5 / call: wall", "CPU", f"{n_obs} / call: wall", "CPU")
    for col in (*cols, "map after", "bytes / artifact", "build [s]"):
        table.add_column(col, justify="right")
    for cov, gate in ((False, "radius"), (True, "mahalanobis")):
        for n_map in sizes:
            r5, rn = measure(n_map, n_obs, rounds, cov, args.cpu)
            table.add_row(
                gate, f"{n_map:,}", f"{r5['wall']:.2f}", f"{r5['cpu']:.2f}", f"{rn['wall']:.2f}",
                f"{rn['cpu']:.2f}", f"{r5['artifacts']:,} ({r5['stable']:,} stable)",
                f"{r5['bytes_per_artifact']:,.0f}", f"{r5['build_s']:.0f}",
            )  # fmt: skip
            console.print(f"{gate} {n_map:,}: built in {r5['build_s']:.0f} s CPU", style="dim")
    console.print(table)
    console.print(
        f"{n_obs:,} prebuilt observations per round, 80% within ~3 cm of an artifact of their "
        "class, 20% anywhere; 8 classes, radii 0.3-0.8 m, map "
        f"{EXTENT[0]:g} x {EXTENT[1]:g} x 2 m. 'wall': "
        "perf_counter, 'CPU': thread_time (not inflated by other processes sharing the core). "
        "'bytes / artifact': RSS growth over the build / artifacts; 'build': CPU s, not timed."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
