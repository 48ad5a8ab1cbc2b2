"""Memory over a long steady-state run: does the mapper stay flat?

A robot loops through the example room (``artmap example``'s analytic scene,
eight objects) for many frames: the same objects are seen again and again, so
at steady state the map does not grow and neither should memory. Frames are
rendered once (one loop of ``--loop`` poses, small camera and lidar so the run
is fast) and replayed with increasing stamps through the full
:class:`artmap.mapper.Mapper` (inline stabilizer, as ``artmap map``).

Printed per block of ``--every`` frames: RSS [MiB], the tracemalloc total
[MiB] (Python allocations only, the figure that shows a leak plainly) and the
growth per 1k frames; at the end the growth per 1k frames after warm-up and
per minute at 15 frames/s, and the top tracemalloc growth sites.

``--stamps-cap 0`` turns off the cap on the co-visibility stamps kept per
artifact (``artmap.core.tracks.COVISIBILITY_STAMPS``), i.e. the behaviour
before the cap, for a before/after comparison.

``--tf``: instead, the TF buffer of ``artmap map`` over one simulated hour of
100 Hz ``odom -> base_link``, with the default 60 s cache and with it off.

``--ui``: instead, the UI server's RSS before and after one 200 MiB request
body, with the default 1 MiB body limit and with the limit off
(``--ui-limit 0``).

``--hour``: one simulated hour at the camera rate (54,000 frames at 15 frames/s, blocks of
1,000); ``--plot PNG`` draws RSS and traced memory over data time, ``--csv FILE`` writes the
samples (``docs/img/memory_hour.png``: ``--hour --plot docs/img/memory_hour.png``).

Run: ``python benchmarks/bench_memory.py`` (``--frames 20000``;
``--quick`` for a smoke run; ``--ui [--ui-limit 0]``).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import os
import sys
import time
import tracemalloc

import numpy as np

import artmap.core.tracks as tracks_module
from artmap.config import config_from_dict
from artmap.core.types import CameraIntrinsics
from artmap.mapper import Mapper
from artmap.sim.synthetic import Rig, SyntheticScene, example_path, example_scene

FPS = 15.0


def rss_mib() -> float:
    """Resident set size of this process [MiB] (Linux /proc; psutil elsewhere)."""
    try:
        with open(f"/proc/{os.getpid()}/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:  # pragma: no cover - not Linux
        import psutil

        return psutil.Process().memory_info().rss / 2**20


def frames(loop: int) -> list:
    """One loop through the room, rendered with a small rig (160 x 120 camera, 2 deg lidar)."""
    base = example_scene(seed=0)
    rig = Rig(intrinsics=CameraIntrinsics(84.25, 84.25, 79.5, 59.5, 160, 120), lidar_step_deg=2.0)
    scene = SyntheticScene(base.boxes, rig=rig, seed=0, min_pixels=20)
    return [scene.render(T, stamp=0) for T in example_path(loop)]


def plot(rows: list[tuple[int, float, float]], path: str, title: str) -> None:
    """RSS [MiB] (left axis) and traced memory [MiB] (right axis, Python objects) over data
    time [min] (frames / 15 per s) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    minutes = [r[0] / FPS / 60 for r in rows]
    fig, ax = plt.subplots(figsize=(7.5, 3.4), dpi=120)
    ax.plot(minutes, [r[1] for r in rows], "o-", ms=3, color="C0", label="RSS (left)")
    ax.set_ylim(0, max(r[1] for r in rows) * 1.2)
    ax.set_xlabel(f"data time [min] ({FPS:.0f} frames/s)")
    ax.set_ylabel("RSS [MiB]", color="C0")
    right = ax.twinx()
    right.plot(minutes, [r[2] for r in rows], "s-", ms=3, color="C1",
               label="tracemalloc: Python objects (right)")  # fmt: skip
    right.set_ylim(0, max(r[2] for r in rows) * 1.5)
    right.set_ylabel("traced [MiB]", color="C1")
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    lines = ax.get_legend_handles_labels()
    more = right.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run(
    n_frames: int, every: int, loop: int, cap: int | None, *, rows_out: list | None = None
) -> dict[str, float]:
    tracks_module.COVISIBILITY_STAMPS = cap
    rendered = frames(loop)
    mapper = Mapper(config_from_dict({"manager": {"stabilizer": "inline"}}))
    dt = int(1e9 / FPS)
    gc.collect()
    tracemalloc.start()
    rows: list[tuple[int, float, float]] = []
    snap0 = None
    t0 = time.perf_counter()
    print(f"{'frames':>8} {'RSS MiB':>9} {'traced MiB':>11} {'stable':>7} {'s':>6}")
    for i in range(1, n_frames + 1):
        r = rendered[i % loop]
        frame = dataclasses.replace(r.frame, stamp=i * dt)
        mapper.process(frame, r.detections, on_error="skip")
        if i % every == 0:
            gc.collect()
            traced = tracemalloc.get_traced_memory()[0] / 2**20
            rows.append((i, rss_mib(), traced))
            print(f"{i:>8} {rows[-1][1]:>9.1f} {traced:>11.2f} "
                  f"{len(mapper.stable_artifacts()):>7} {time.perf_counter() - t0:>6.0f}")  # fmt: skip
            if snap0 is None and len(rows) == 2:
                snap0 = tracemalloc.take_snapshot()
    snap1 = tracemalloc.take_snapshot()
    tracemalloc.stop()
    warm = rows[1:] if len(rows) > 2 else rows  # the first block builds the map
    f = np.array([r[0] for r in warm], float)
    per_k = {
        "rss_mib_per_1k": float(np.polyfit(f, [r[1] for r in warm], 1)[0] * 1000),
        "traced_mib_per_1k": float(np.polyfit(f, [r[2] for r in warm], 1)[0] * 1000),
    }
    print(f"\nafter warm-up ({warm[0][0]}..{warm[-1][0]} frames), stamps cap {cap}:")
    for k, v in per_k.items():
        print(f"  {k}: {v:+.3f}  ({v * FPS * 60 / 1000:+.3f} MiB/min at {FPS:.0f} frames/s)")
    if snap0 is not None:
        print("  top growth (tracemalloc):")
        for stat in snap1.compare_to(snap0, "lineno")[:5]:
            print(f"    {stat.size_diff / 2**20:+.3f} MiB  {stat.traceback}")
    merged = mapper.finalize()
    print(f"  final map: {len(merged)} artifacts")
    if rows_out is not None:
        rows_out.extend(rows)
    return per_k


def tf_hour(cache_s: float | None, hz: float = 100.0, hours: float = 1.0) -> None:
    """Traced memory of a TfBuffer fed ``hours`` of one ``hz`` transform, sampled each 10 min."""
    from artmap.io.recording.tf import TfBuffer

    tf = TfBuffer(max_extrapolation_s=0.05, cache_s=cache_s)
    T = np.eye(4)
    n = int(hours * 3600 * hz)
    step = int(600 * hz)
    tracemalloc.start()
    marks = []
    for i in range(n):
        T[0, 3] = i * 1e-3
        tf.set_transform("odom", "base_link", int(i * 1e9 / hz), T)
        if (i + 1) % step == 0:
            marks.append(tracemalloc.get_traced_memory()[0] / 2**20)
    tracemalloc.stop()
    print(f"TF cache {cache_s} s, {hz:.0f} Hz: MiB every 10 min: "
          + ", ".join(f"{m:.1f}" for m in marks))  # fmt: skip


def ui_body(limit: int, mib: int = 200, port: int = 8799) -> None:
    """RSS of an ``artmap ui`` server (a subprocess) before and after a ``mib`` MiB body."""
    import subprocess
    import tempfile
    from pathlib import Path

    import httpx
    import psutil

    from artmap.core.artifact_map import ArtifactMap
    from artmap.io.map_yaml import save_map

    path = Path(tempfile.mkdtemp()) / "artifacts.yaml"
    save_map(ArtifactMap.create([], frame_id="map"), path)
    code = (
        "import uvicorn\nfrom artmap.editing import MapEditor\nfrom artmap.io.map_store import MapFile\n"
        "from artmap.ui.server import create_app\n"
        f"app = create_app(MapEditor(MapFile({str(path)!r})), max_body_bytes={limit or 1 << 62})\n"
        f"uvicorn.run(app, host='127.0.0.1', port={port}, log_level='critical')\n"
    )
    server = subprocess.Popen([sys.executable, "-c", code])
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(300):
            try:
                httpx.get(f"{url}/api/state")
                break
            except httpx.TransportError:
                time.sleep(0.1)
        proc = psutil.Process(server.pid)
        before = proc.memory_info().rss / 2**20
        body = b'{"by": "' + b"a" * (mib << 20) + b'"}'
        try:
            status: object = httpx.post(f"{url}/api/save", content=body, timeout=300,
                                        headers={"Content-Type": "application/json"}).status_code  # fmt: skip
        except httpx.TransportError as exc:
            status = type(exc).__name__
        time.sleep(0.5)
        after = proc.memory_info().rss / 2**20
        print(f"body limit {limit or 'off'}: a {mib} MiB body got {status}; "
              f"server RSS {before:.0f} -> {after:.0f} MiB")  # fmt: skip
    finally:
        server.terminate()
        server.wait()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--every", type=int, default=1000)
    ap.add_argument("--loop", type=int, default=60, help="poses per loop through the room")
    ap.add_argument("--stamps-cap", type=int, default=None,
                    help="co-visibility stamps kept per artifact (0: no cap; default: artmap's)")  # fmt: skip
    ap.add_argument("--quick", action="store_true", help="2000 frames, blocks of 250")
    ap.add_argument("--hour", action="store_true", help="54000 frames (1 h at 15 frames/s)")
    ap.add_argument("--plot", help="write the memory-over-time picture here (PNG)")
    ap.add_argument("--csv", help="write the samples here (frames, RSS MiB, traced MiB)")
    ap.add_argument("--ui", action="store_true", help="the UI server and a 200 MiB body")
    ap.add_argument("--tf", action="store_true", help="the TF buffer over one hour")
    ap.add_argument("--ui-limit", type=int, default=1 << 20, help="body limit [bytes]; 0: off")
    args = ap.parse_args(argv)
    if args.ui:
        ui_body(args.ui_limit)
        return 0
    if args.tf:
        from artmap.io.recording.config import SyncConfig

        tf_hour(SyncConfig().tf_cache_s)
        tf_hour(None)
        return 0
    if args.quick:
        args.frames, args.every = 2000, 250
    if args.hour:
        args.frames, args.every = int(3600 * FPS), 1000
    cap = tracks_module.COVISIBILITY_STAMPS if args.stamps_cap is None else args.stamps_cap or None
    rows: list[tuple[int, float, float]] = []
    t0 = time.process_time()
    run(args.frames, args.every, args.loop, cap, rows_out=rows)
    print(f"  {time.process_time() - t0:.0f} s CPU")
    if args.csv:
        with open(args.csv, "w") as fh:
            fh.write("frames,rss_mib,traced_mib\n")
            fh.writelines(f"{f},{r:.2f},{t:.3f}\n" for f, r, t in rows)
    if args.plot:
        title = (
            f"artmap mapper, {args.frames:,} frames of the example room "
            f"({args.frames / FPS / 60:.0f} min at {FPS:.0f} frames/s), stamps cap {cap}"
        )
        plot(rows, args.plot, title)
        print(f"  picture: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
