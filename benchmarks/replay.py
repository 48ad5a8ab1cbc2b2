"""Render simulator runs once, then map them many times (fast mapper studies).

    python benchmarks/replay.py record --worlds office maze --seeds 0 1 2 --profile realistic
    python benchmarks/replay.py map benchmarks/ablations.yaml --worlds office maze --seeds 0 1 2

``record`` simulates each (world, seed, profile) and stores every frame and its detections
exactly as the mappers got them (depth kept only inside the detections' masks: the mapper
reads nothing else of it) plus the ground truth, in ``--cache`` (default
``.cache/replay``, git-ignored; the first ``FULL_DEPTH_FRAMES`` frames keep their whole
depth image, which the lidar-camera extrinsic refinement reads; ``add-depth`` renders them
again for a run recorded before that). ``map`` replays the stored frames through every variant
of a variants file (the format of ``benchmarks/ablate.py``) and prints found % / correct % /
median error per world and variant, and pooled. Replaying a run takes seconds instead of
the minute and a half of rendering, so a parameter can be studied over many runs; the
figures equal those of ``artmap experiment`` for the same config (same frames, same
detections, same mapper).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import pickle
import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ablate import _deep, _variant  # the variants-file format is ablate.py's

CACHE = Path(".cache/replay")
#: frames whose depth is stored whole (the extrinsic refinement's window reads all of it)
FULL_DEPTH_FRAMES = 150


def _path(cache: Path, profile: str, world: str, seed: int) -> Path:
    return cache / f"{profile}-{Path(world).stem}-s{seed}.pkl"


def record(job: tuple[Any, ...]) -> str:
    """Simulate one run and store its frames, detections and ground truth."""
    from artmap.config import config_from_dict
    from artmap.sim.profile import load_profile
    from artmap.sim.run import simulate
    from artmap.sim.world_spec import load_world

    world, seed, profile, cache = job[:4]
    max_frames = job[4] if len(job) > 4 else None
    out = _path(Path(cache), profile, world, seed)
    if max_frames is not None and not out.exists():
        raise SystemExit(f"{out}: not recorded; `record` it (which keeps the whole depth too)")
    frames: list[bytes] = []

    def keep(frame: Any, detections: list[Any]) -> None:
        depth = frame.depth
        if depth is not None and len(frames) >= FULL_DEPTH_FRAMES:
            union = np.zeros(depth.shape, dtype=bool)
            for d in detections:
                union |= d.mask
            depth = np.where(union, depth, 0).astype(depth.dtype)
        slim = replace(frame, depth=depth, rgb=None)
        frames.append(zlib.compress(pickle.dumps((slim, detections), protocol=5), 1))

    cfg = config_from_dict({"manager": {"stabilizer": "inline"}}, "replay")
    t0 = time.perf_counter()
    run = simulate(
        load_world(world), load_profile(profile), seed=seed, setups=(), config=cfg,
        variants={"fusion": cfg}, nthreads=1, on_frame_data=keep, max_frames=max_frames,
    )  # fmt: skip
    if max_frames is not None:  # `add-depth`: the first frames whole, into the stored run
        return _add_depth(out, frames, time.perf_counter() - t0)
    _write(out, {"frames": frames, "ground_truth": run.ground_truth,
                 "full_depth_frames": FULL_DEPTH_FRAMES})  # fmt: skip
    return f"{out} ({len(frames)} frames, {time.perf_counter() - t0:.0f} s)"


def _write(out: Path, data: dict[str, Any]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    try:
        with tmp.open("wb") as f:
            pickle.dump(data, f, protocol=5)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)


def _add_depth(out: Path, fresh: list[bytes], seconds: float) -> str:
    """Put the whole depth of the first frames (rendered again) into a run recorded before
    ``FULL_DEPTH_FRAMES`` existed, after checking that the renders are the same frames."""
    data = pickle.loads(out.read_bytes())
    for o in data["ground_truth"].objects:
        _complete(o)  # a run stored by an older tree: the fields added since, or it won't pickle
    for k, blob in enumerate(fresh):
        new, dets = pickle.loads(zlib.decompress(blob))
        old, _ = pickle.loads(zlib.decompress(data["frames"][k]))
        if old.stamp != new.stamp or (old.depth is None) != (new.depth is None):
            raise SystemExit(f"{out}: frame {k} differs from the stored run; record it again")
        if new.depth is not None:
            union = np.zeros(new.depth.shape, dtype=bool)
            for d in dets:
                union |= d.mask
            if not np.array_equal(np.where(union, new.depth, 0).astype(new.depth.dtype), old.depth):
                raise SystemExit(f"{out}: frame {k}'s depth differs from the stored run")
        data["frames"][k] = blob
    data["full_depth_frames"] = len(fresh)
    _write(out, data)
    return f"{out} (whole depth of the first {len(fresh)} frames, {seconds:.0f} s)"


def replay(job: tuple[Path, dict[str, dict[str, Any]]]) -> tuple[str, dict[str, Any]]:
    """Map one stored run with every variant; returns per-variant evaluation figures."""
    from artmap.config import config_from_dict
    from artmap.eval.metrics import evaluate
    from artmap.mapper import Mapper
    from artmap.sim.floorplan import world_occupancy
    from artmap.sim.world_spec import load_world

    path, variants = job
    data = pickle.loads(path.read_bytes())
    for o in data["ground_truth"].objects:
        _complete(o)
    base = {"manager": {"stabilizer": "inline"}}
    mappers = {
        k: Mapper(config_from_dict(_deep(base, _variant(v)), k)) for k, v in variants.items()
    }
    grid = world_occupancy(load_world(path.stem.split("-")[1]))
    for m in mappers.values():
        m.set_static_map(grid)  # the world's floor plan, as `artmap simulate` gives it
    whole = data.get("full_depth_frames", 0)
    for k, blob in enumerate(data["frames"]):
        frame, dets = pickle.loads(zlib.decompress(blob))
        _complete(frame)
        for name, m in mappers.items():
            if k >= whole and m.extrinsic.wants_frames:
                # the refinement would read depth the cache holds only inside the masks
                raise SystemExit(
                    f"{path}: variant {name!r} refines the extrinsic on frame {k}, but the "
                    f"cache holds whole depth images for the first {whole} frames only: run "
                    "`add-depth` for it (or record it again)"
                )
            m.process(frame, dets, on_error="skip")
    out = {}
    for k, m in mappers.items():
        e = evaluate(m.finalize(), data["ground_truth"])
        out[k] = {
            "objects": e.objects,
            "found": e.found,
            "artifacts": e.artifacts,
            "counts": dict(e.counts),
            "errors": list(e.localization_errors),
        }
    return path.stem, out


def _complete(obj: Any) -> None:
    """Give a dataclass unpickled from an older tree the defaults of fields added since."""
    for f in dataclasses.fields(obj):
        if not hasattr(obj, f.name) and f.default is not dataclasses.MISSING:
            object.__setattr__(obj, f.name, f.default)


def _jobs(args: argparse.Namespace) -> list[tuple[str, int]]:
    return [(w, s) for w in args.worlds for s in args.seeds]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("record", "map", "add-depth"):
        p = sub.add_parser(name)
        if name == "map":
            p.add_argument("variants", type=Path, help="YAML: name -> config overrides")
        p.add_argument("--worlds", nargs="+", default=["office", "maze"])
        p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
        p.add_argument("--profile", default="realistic")
        p.add_argument("--workers", type=int, default=2)
        p.add_argument("--cache", type=Path, default=CACHE)
    args = ap.parse_args()
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        if args.cmd in ("record", "add-depth"):
            n = FULL_DEPTH_FRAMES if args.cmd == "add-depth" else None
            jobs = [(w, s, args.profile, str(args.cache), n) for w, s in _jobs(args)]
            for line in pool.map(record, jobs):
                print("recorded", line, flush=True)
            return
        variants = yaml.safe_load(args.variants.read_text())
        paths = [_path(args.cache, args.profile, w, s) for w, s in _jobs(args)]
        missing = [p for p in paths if not p.exists()]
        for p in missing:
            print(f"skipped {p}: not recorded (run `record` first)", flush=True)
        runs = []
        for run in pool.map(replay, [(p, variants) for p in paths if p not in missing]):
            print("replayed", run[0], {k: round(100 * v["found"] / max(v["objects"], 1), 1)
                                       for k, v in run[1].items()}, flush=True)  # fmt: skip
            runs.append(run)
    print(f"{len(runs)} runs replayed in {time.perf_counter() - t0:.0f} s\n")
    print("| run | variant | found % | correct % | median [m] | dup | wrong loc | wrong cls |")
    print("|---|---|---|---|---|---|---|---|")
    pooled: dict[str, dict[str, Any]] = collections.defaultdict(
        lambda: {"objects": 0, "found": 0, "artifacts": 0, "counts": collections.Counter(), "errors": []}
    )  # fmt: skip
    for run, out in [*runs, ("", {})]:
        rows = out.items() if run else [(k, v) for k, v in pooled.items()]
        for k, r in rows:
            if run:
                a = pooled[k]
                for f in ("objects", "found", "artifacts"):
                    a[f] += r[f]
                a["counts"].update(r["counts"])
                a["errors"] += r["errors"]
            c = r["counts"]
            print(
                f"| {run or '**all**'} | {k} | {100 * r['found'] / max(r['objects'], 1):.1f} "
                f"| {100 * c.get('correct', 0) / max(r['artifacts'], 1):.1f} "
                f"| {np.median(r['errors']) if r['errors'] else float('nan'):.3f} "
                f"| {c.get('duplicate', 0)} | {c.get('wrong_localization', 0)} "
                f"| {c.get('wrong_classification', 0)} |"
            )


if __name__ == "__main__":
    main()
