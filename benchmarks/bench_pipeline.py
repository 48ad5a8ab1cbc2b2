"""``artmap map`` end to end on a recording, and ``Mapper.process`` at large map sizes (issue 16).

Prints, for a recording made by ``artmap simulate --bag`` (the ``instance-ids``
segmenter, so no network is timed):

1. end to end: ``artmap map REC --segmenter instance-ids --no-markers -o TMP`` run as a
   subprocess ``--repeat`` times, interleaved, with the recording read in a second process
   (``--prefetch-process``), without (``--no-prefetch-process``) and, with ``--against
   SRC``, another tree's ``src`` as it runs by default: wall time, CPU time (user + sys of
   the child, all its threads and its reading process), each process' own CPU (the
   reader's from ``run.json``), the critical path (the larger of the two: what bounds the
   wall time on 2 idle cores), peak RSS, x realtime (robot time / wall time, and / the
   critical path), the load average before each run (the wall figures mean something only
   when it is low), and whether the maps are the same;
2. start-up: the same command until its first frame is mapped (a wrapper exits the child
   right after the first ``RunLoop.step``), the whole ``--max-frames 1`` command, and
   ``artmap --help``, each as medians of ``--repeat`` runs (warm numba cache);
3. where the time goes: the run in this process, in one process (``prefetch_process=False``)
   with every stage wrapped (main-thread
   CPU time per stage; the reader thread's own work shows as process CPU beyond the
   main thread's): reading (the MCAP reader, CDR deserialisation separately), frame
   assembly (TF lookups, depth / lidar / id image decoding), the segmenter, estimation
   (scan projection + ground, camera and lidar centroids) and the manager;
4. ``Mapper.process`` overhead beyond estimation with 100, 10k and 100k artifacts in the
   map (``--sizes``): the recording's first ``--frames`` frames mapped again and again by
   a mapper whose manager already holds N artifacts (random, 1 km x 1 km, half stable);
   per frame, the time in ``process`` minus the time in the estimation kernels, CPU-time
   medians (the manager's share printed beside it, and the ground returns' removal,
   ``LidarProjection.without_ground``: per-point work that counts as overhead here); with
   ``--against SRC`` this part runs ``--repeat`` times for this tree and for ``SRC``,
   alternating, each run a fresh process, and prints the medians of both side by side.

Run: ``python benchmarks/bench_pipeline.py office.mcap`` (``--skip-e2e`` for the in-process
parts only, ``--only-e2e`` for the end-to-end runs and start-up only, ``--sizes 100,10000`` for
fewer sizes, ``--against /tmp/before/src`` to compare with another tree).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ARTMAP = [sys.executable, "-m", "artmap.cli.main"]
FIRST_FRAME = (
    "import os, sys\n"
    "from artmap.run import RunLoop\n"
    "step = RunLoop.step\n"
    "def first(self, item):\n"
    "    step(self, item)\n"
    "    os._exit(0)\n"
    "RunLoop.step = first\n"
    "from artmap.cli.main import main\n"
    "main(sys.argv[1:])\n"
)


def child(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, float]:
    """Run ``cmd``: (wall [s], CPU user + sys [s], peak RSS [MB]) of that child (its CPU
    includes the processes it started and waited for: the recording's reading process)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed with exit code {proc.returncode}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def recording_facts(path: Path) -> tuple[int, float]:
    """(instance-id images, robot time [s] from the first to the last message)."""
    from artmap.io.recording import open_recording

    r = open_recording(path)
    try:
        images = max(t.count for name, t in r.topics().items() if "instance_ids" in name)
        inner = r._reader  # type: ignore[attr-defined]
        return images, (inner.end_time - inner.start_time) / 1e9
    finally:
        r.close()


def variants(against: str | None) -> dict[str, tuple[list[str], dict[str, str] | None]]:
    """The runs compared: this tree with the reading process and without it, and
    ``--against SRC`` (another tree's ``src``, on PYTHONPATH) as it runs by default."""
    out: dict[str, tuple[list[str], dict[str, str] | None]] = {
        "two processes": (["--prefetch-process"], None),
        "one process": (["--no-prefetch-process"], None),
    }
    if against:
        out[f"against {against}"] = ([], {**os.environ, "PYTHONPATH": against})
    return out


def _reader_cpu(out: str) -> float:
    """The reading process' CPU time [s] from ``run.json`` (0: read in the main process)."""
    try:
        info = json.loads(Path(out, "run.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return 0.0
    return float(info.get("reader_process_cpu_s") or 0.0)


def end_to_end(path: Path, repeat: int, against: str | None = None) -> None:
    images, robot_s = recording_facts(path)
    print(f"\n## end to end: {path} ({images} images, {robot_s:.1f} s of robot time, "
          f"{path.stat().st_size / 1e9:.2f} GB)")  # fmt: skip
    print("CPU: user + sys of the command and its reading process; main / reader: each "
          "process' own (the reader's from run.json); critical path: the larger of the two, "
          "what bounds the wall time on 2 idle cores")  # fmt: skip
    runs = variants(against)
    rows: dict[str, list[tuple[float, float, float, float]]] = defaultdict(list)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [*ARTMAP, "map", str(path), "--segmenter", "instance-ids", "--no-markers"]
        for flags, env in runs.values():  # numba cache warm for every tree
            child([*cmd, *flags, "-o", f"{tmp}/warm", "--max-frames", "2"], env)
        for k in range(repeat):  # interleaved
            for v, (name, (flags, env)) in enumerate(runs.items()):
                load = os.getloadavg()[0]
                out = f"{tmp}/run{k}-{v}"
                wall, cpu, rss = child([*cmd, *flags, "-o", out], env)
                reader = _reader_cpu(out)
                rows[name].append((wall, cpu, rss, reader))
                print(f"run {k} {name:>16s}: wall {wall:.2f} s, CPU {cpu:.2f} s (main "
                      f"{cpu - reader:.2f}, reader {reader:.2f}), peak RSS {rss:.0f} MB "
                      f"(load before: {load:.2f})")  # fmt: skip
            same = {_map_text(f"{tmp}/run{k}-{v}") for v in range(2)}  # this tree's two
            print(
                f"run {k}: two and one process: {'the same map' if len(same) == 1 else 'DIFFERENT maps'}"
            )
        for name, got in rows.items():
            wall = statistics.median(r[0] for r in got)
            cpu = statistics.median(r[1] for r in got)
            main = statistics.median(r[1] - r[3] for r in got)
            reader = statistics.median(r[3] for r in got)
            crit = max(main, reader)
            print(f"median {name:>16s}: wall {wall:.2f} s = {robot_s / wall:.1f}x realtime; CPU "
                  f"{cpu:.2f} s, main {main:.2f} s, reader {reader:.2f} s; critical path "
                  f"{crit:.2f} s = {robot_s / crit:.1f}x realtime; peak RSS "
                  f"{max(r[2] for r in got):.0f} MB")  # fmt: skip
        best = min(statistics.median(r[0] for r in got) for got in rows.values())
        print(f"target >= 50x realtime on 2 cores (wall <= {robot_s / 50:.2f} s): "
              f"{'met' if robot_s / best >= 50 else 'missed'} (wall, at this load)")  # fmt: skip
        startup(path, tmp, repeat)


def _map_text(out: str) -> str:
    """The map file but its wall-clock stamps."""
    text = Path(out, "artifacts.yaml").read_text(encoding="utf-8").splitlines()
    return "\n".join(t for t in text if not t.lstrip().startswith(("created:", "session:")))


def startup(path: Path, tmp: str, repeat: int) -> None:
    cmd = ["map", str(path), "--segmenter", "instance-ids", "--no-markers"]
    cases: dict[str, Callable[[int], list[str]]] = {
        "start-up to the first frame mapped": lambda k: [
            sys.executable, "-c", FIRST_FRAME, *cmd, "-o", f"{tmp}/first{k}"],
        "whole command with --max-frames 1": lambda k: [
            *ARTMAP, *cmd, "-o", f"{tmp}/one{k}", "--max-frames", "1"],
        "artmap --help": lambda k: [*ARTMAP, "--help"],
        "python -c pass": lambda k: [sys.executable, "-c", "pass"],
    }  # fmt: skip
    print("\n## start-up (warm numba cache), medians")
    got: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    for k in range(repeat):  # interleaved
        for name, make in cases.items():
            got[name].append(child(make(k)))
    for name, rows in got.items():
        wall = statistics.median(r[0] for r in rows)
        cpu = statistics.median(r[1] for r in rows)
        print(f"{name:36s} wall {wall:.2f} s, CPU {cpu:.2f} s")
    first = statistics.median(r[0] for r in got["start-up to the first frame mapped"])
    print(f"target start-up <= 1 s: {'met' if first <= 1.0 else 'missed'}")


class Stages:
    """CPU time per stage in the main thread (``time.thread_time``: the figures hold under
    load too): methods wrapped, nesting subtracted."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = defaultdict(float)
        self._stack: list[str] = []

    def wrap(self, owner: Any, name: str, stage: str) -> None:
        fn = getattr(owner, name)

        def timed(*a: Any, **k: Any) -> Any:
            return self.timed(stage, fn, *a, **k)

        setattr(owner, name, timed)

    def wrap_generator(self, owner: Any, name: str, stage: str) -> None:
        fn = getattr(owner, name)

        def timed(*a: Any, **k: Any) -> Any:
            it = iter(self.timed(stage, fn, *a, **k))
            while True:
                try:
                    item = self.timed(stage, next, it)
                except StopIteration:
                    return
                yield item

        setattr(owner, name, timed)

    def timed(self, stage: str, fn: Callable[..., Any], *a: Any, **k: Any) -> Any:
        self._stack.append(stage)
        t0 = time.thread_time()
        try:
            return fn(*a, **k)
        finally:
            dt = time.thread_time() - t0
            self._stack.pop()
            self.wall[stage] += dt
            if self._stack:
                self.wall[self._stack[-1]] -= dt  # the outer stage's own time only


def stage_split(path: Path, two: bool = False) -> None:
    """The run in this process, every stage wrapped; prints the split. ``two``: with the
    reading process (the split is then this, the mapping, process's; the reader's CPU
    beside it)."""
    import threading

    from rosbags.highlevel import AnyReader

    import artmap.core.pipeline as pipeline
    from artmap.core.manager import ArtifactsManager
    from artmap.io.recording import map_recording
    from artmap.io.recording.assemble import FrameBuilder
    from artmap.io.recording.prefetch import ProcessSource
    from artmap.io.recording.readers import RosbagsReader
    from artmap.perception.instance_ids import InstanceIdSegmenter

    s = Stages()
    s.wrap_generator(ProcessSource, "__iter__", "hand-over from the reading process")
    s.wrap_generator(RosbagsReader, "messages", "reading (MCAP, main thread)")
    s.wrap(AnyReader, "deserialize", "CDR deserialisation")
    s.wrap(FrameBuilder, "build", "frame assembly (TF, decoding)")
    s.wrap(InstanceIdSegmenter, "segment", "instance-ids segmenter")
    s.wrap(pipeline.ArtifactsMapper, "process", "Mapper.process (the rest)")
    _wrap_estimation(s, pipeline)
    s.wrap(ArtifactsManager, "update", "manager")
    s.wrap(ArtifactsManager, "stabilize", "manager")
    mapper = _mapper()
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
        res = map_recording(path, mapper=mapper, segmenter=InstanceIdSegmenter(),
                            out_map=Path(tmp) / "a.yaml", prefetch_process=two)  # fmt: skip
        total, cpu, main = (
            time.perf_counter() - t0,
            time.process_time() - c0,
            time.thread_time() - m0,
        )
    how = "the mapping process of a two-process run" if two else "one run in this process"
    print(f"\n## where the time goes ({how}, {res.progress.processed} frames, "
          f"{len(res.artifacts)} artifacts)")  # fmt: skip
    if two:
        print(f"the reading process: {res.reader_process_cpu_s:.2f} s CPU")
    for stage, wall in sorted(s.wall.items(), key=lambda kv: -kv[1]):
        print(f"{stage:40s} {wall:6.2f} s  {1e3 * wall / res.progress.processed:6.2f} ms/frame")
    print(f"{'the rest (run loop, sinks, checkpoints)':40s} {main - sum(s.wall.values()):6.2f} s")
    print(f"wall {total:.2f} s; CPU {cpu:.2f} s, of which the main thread {main:.2f} s (the "
          f"reader thread and others: {cpu - main:.2f} s); threads now: "
          f"{threading.active_count()}")  # fmt: skip


def _wrap_estimation(s: Stages, pipeline: Any) -> None:
    for name in ("camera_centroid", "lidar_centroid", "exclusive_lidar_points"):
        s.wrap(pipeline, name, "estimation")
    proj = pipeline.LidarProjection
    from_scan = proj.from_scan

    def timed(*a: Any, **k: Any) -> Any:
        return s.timed("estimation", from_scan, *a, **k)

    proj.from_scan = staticmethod(timed)  # from_scan was bound to the class already


def _mapper() -> Any:
    from artmap.config import config_from_dict
    from artmap.mapper import Mapper

    return Mapper(config_from_dict({"manager": {"stabilizer": "inline"}}))


def frames_of(path: Path, n: int) -> list[tuple[Any, list[Any]]]:
    """The recording's first ``n`` mapped frames with their detections (prebuilt)."""
    from artmap.io.recording import RecordingConfig
    from artmap.io.recording.mapping import RecordingSource, resolve_topics
    from artmap.io.recording.readers import open_recording
    from artmap.perception.instance_ids import InstanceIdSegmenter

    seg = InstanceIdSegmenter()
    r = open_recording(path)
    cfg = RecordingConfig()
    topics = r.topics()
    resolved = resolve_topics(topics, cfg.topics, want_ids=True)
    out = []
    try:
        for item in RecordingSource(r, topics, resolved, cfg, segmenter=seg, want_ids=True):
            if item.frame is not None:
                out.append((item.frame, seg.segment(item.image)))
            if len(out) >= n:
                break
    finally:
        r.close()
    return out


def process_overhead(
    path: Path, sizes: list[int], n_frames: int, rounds: int, as_json: bool = False
) -> None:
    """``Mapper.process`` minus its estimation kernels, per frame, at each map size
    (``as_json``: also one last line ``{size: [overhead, manager, without_ground]}`` [ms])."""
    import artmap.core.pipeline as pipeline

    here = Path(__file__).resolve().parent
    sys.path.insert(0, str(here))
    import bench_manager as bm

    frames = frames_of(path, n_frames)
    print(f"\n## Mapper.process overhead beyond estimation ({len(frames)} frames, "
          f"{sum(len(d) for _, d in frames)} detections, {rounds} rounds, CPU-time medians)")  # fmt: skip
    est = {"t": 0.0}
    clock = time.thread_time

    def counted(fn: Callable[..., Any], acc: dict[str, float] = est) -> Callable[..., Any]:
        def run(*a: Any, **k: Any) -> Any:
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                acc["t"] += clock() - t0

        return run

    for name in ("camera_centroid", "lidar_centroid", "exclusive_lidar_points"):
        setattr(pipeline, name, counted(getattr(pipeline, name)))
    pipeline.LidarProjection.from_scan = staticmethod(counted(pipeline.LidarProjection.from_scan))  # type: ignore[method-assign]
    ground = {"t": 0.0}  # without_ground: inside the overhead, shown beside it
    proj = pipeline.LidarProjection
    proj.without_ground = counted(proj.without_ground, ground)  # type: ignore[method-assign]
    got: dict[Any, Any] = {}
    digest = hashlib.sha256()
    for size in sizes:
        rng = np.random.default_rng(0)
        pos = rng.random((size, 3)) * bm.EXTENT + np.array([200.0, 200.0, 0.0])
        cls = rng.integers(0, len(bm.CLASSES), size)
        rad = rng.uniform(0.3, 0.8, size)
        truth = [(bm.CLASSES[c], p, r) for c, p, r in zip(cls, pos, rad, strict=True)]
        mapper = _mapper()
        mapper.manager = bm.build_from(truth, rng)  # N artifacts, half stable (not timed)
        mgr = {"t": 0.0}
        mapper.manager.update = counted(mapper.manager.update, mgr)  # type: ignore[method-assign]
        per: list[float] = []
        per_mgr: list[float] = []
        per_ground: list[float] = []
        for k in range(rounds + 1):
            for frame, dets in frames:
                est["t"] = mgr["t"] = ground["t"] = 0.0
                t0 = clock()
                obs = mapper.process(frame, dets, on_error="skip")
                total = clock() - t0
                digest.update(_fingerprint(obs))
                if k:  # the first round warms up
                    per.append(1e3 * (total - est["t"]))
                    per_mgr.append(1e3 * mgr["t"])
                    per_ground.append(1e3 * ground["t"])
        over = statistics.median(per)
        got[size] = [over, statistics.median(per_mgr), statistics.median(per_ground)]
        print(f"{size:>7d} artifacts ({len(mapper.manager)} after): overhead "
              f"{over:.3f} ms/frame (manager {got[size][1]:.3f} ms, without_ground "
              f"{got[size][2]:.3f} ms); target <= 0.5 ms: "
              f"{'met' if over <= 0.5 else 'missed'}")  # fmt: skip
        digest.update(_fingerprint(mapper.finalize()))
    got["outputs"] = digest.hexdigest()[:16]
    print(f"the observations and maps, sha256: {got['outputs']}")
    if as_json:
        print(json.dumps(got))


def _fingerprint(items: list[Any]) -> bytes:
    """The exact bytes of observations or artifacts: every field, floats as hex."""

    def one(v: Any) -> str:
        if isinstance(v, np.ndarray):
            return v.dtype.str + v.tobytes().hex()
        if isinstance(v, float):
            return v.hex()
        if isinstance(v, (frozenset, set)):
            return repr(sorted(map(str, v)))
        if isinstance(v, dict):  # sensor_counts: its key order follows string hashes
            return repr(sorted(v.items()))
        return repr(v)

    return "".join(one(getattr(x, f)) + "|" for x in items for f in x.__dataclass_fields__).encode()


def overhead_against(args: argparse.Namespace, sizes: list[int]) -> None:
    """The overhead part for this tree and ``args.against``, alternating, ``args.repeat``
    fresh processes each; medians over the runs of each run's medians."""
    cmd = [sys.executable, __file__, str(args.recording), "--only", "overhead", "--json",
           "--sizes", args.sizes, "--frames", str(args.frames), "--rounds", str(args.rounds)]  # fmt: skip
    trees = {
        "this tree": None,
        f"against {args.against}": {**os.environ, "PYTHONPATH": args.against},
    }
    runs: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for k in range(args.repeat):
        for name, env in trees.items():
            load = os.getloadavg()[0]
            out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
            runs[name].append(json.loads(out.strip().splitlines()[-1]))
            row = ", ".join(f"{n}: {v[0]:.3f} (manager {v[1]:.3f})"
                            for n, v in runs[name][-1].items() if n != "outputs")  # fmt: skip
            print(f"run {k} {name}: overhead [ms/frame] {row} (load before: {load:.2f})")
    print("\nmedians over the runs, ms per frame: overhead / manager / without_ground")
    for size in sizes:
        cells = []
        for name in trees:
            v = [statistics.median(r[str(size)][i] for r in runs[name]) for i in range(3)]
            cells.append(f"{name} {v[0]:.3f} / {v[1]:.3f} / {v[2]:.3f}")
        print(f"{size:>7d} artifacts: " + "; ".join(cells))
    outputs = {r["outputs"] for rs in runs.values() for r in rs}
    print("the observations and maps of every run: " +
          ("the same" if len(outputs) == 1 else f"DIFFERENT ({sorted(outputs)})"))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("recording", type=Path)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", default="100,10000,100000")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--skip-e2e", action="store_true", help="only the in-process parts")
    ap.add_argument("--against", metavar="SRC", help="also run another tree's src (PYTHONPATH)")
    ap.add_argument("--only-e2e", action="store_true", help="only the end-to-end runs")
    ap.add_argument("--only", choices=("stages", "stages-two", "overhead"), help=argparse.SUPPRESS)
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.only in ("stages", "stages-two"):
        return stage_split(args.recording, two=args.only == "stages-two")
    if args.only == "overhead":
        sizes = [int(s) for s in args.sizes.split(",")]
        if args.against and not args.json:
            return overhead_against(args, sizes)
        return process_overhead(args.recording, sizes, args.frames, args.rounds, args.json)
    print(f"{os.cpu_count()} CPUs; load average now {os.getloadavg()[0]:.2f}")
    if not args.skip_e2e:
        end_to_end(args.recording, args.repeat, args.against)
    if args.only_e2e:
        return
    for part in ("stages", "stages-two", "overhead"):  # each in a fresh process
        subprocess.run([sys.executable, __file__, *sys.argv[1:], "--only", part], check=True)


if __name__ == "__main__":
    main()
