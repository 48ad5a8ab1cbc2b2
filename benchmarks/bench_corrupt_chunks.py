"""Corrupt chunks: how often 1 MiB of random bytes mid-file is caught, and what the checks cost.

The 60-frame ``artmap example`` run is written as ``.mcap`` (artmap's writer
stores chunk CRCs) and ROS 1 ``.bag``; then, per trial, 1 MiB of random bytes
overwrites a random offset (seeded) and the recording is opened: a trial
counts as caught when the chunk checks report a corrupt chunk (or the file no
longer opens). Also printed: the time of the chunk checks on the clean file
(median of 5 opens, minus the median open time of ``rosbags`` alone).

Run: ``python benchmarks/bench_corrupt_chunks.py`` (``--trials 20``).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from artmap.io.recording import open_recording, write_recording
from artmap.io.recording.errors import RecordingError
from artmap.sim.synthetic import example_path, example_scene

MIB = 1 << 20


def _open_s(path: Path, verify: bool) -> float:
    import artmap.io.recording.readers as readers

    original = readers.RosbagsReader._verify
    if not verify:
        readers.RosbagsReader._verify = lambda self, damaged: None  # type: ignore[method-assign]
    try:
        times = []
        for _ in range(5):
            t = time.perf_counter()
            open_recording(path).close()
            times.append(time.perf_counter() - t)
        return statistics.median(times)
    finally:
        readers.RosbagsReader._verify = original  # type: ignore[method-assign]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="artmap-corrupt-"))
    scene = example_scene(seed=0)
    frames = [scene.render(T, stamp=10**18 + i * 100_000_000) for i, T in enumerate(example_path())]
    for suffix in (".mcap", ".bag"):
        clean = write_recording(folder / f"run{suffix}", frames)
        size = clean.stat().st_size
        r = open_recording(clean)
        chunks = r.chunk_report.chunks  # type: ignore[attr-defined]
        r.close()
        check_s = _open_s(clean, True) - _open_s(clean, False)
        rng = np.random.default_rng(args.seed)
        caught = lost = 0
        bad = folder / f"bad{suffix}"
        for _ in range(args.trials):
            shutil.copy(clean, bad)
            with open(bad, "r+b") as fh:
                fh.seek(int(rng.integers(0, size - MIB)))
                fh.write(rng.bytes(MIB))
            try:
                r = open_recording(bad)
            except RecordingError:
                caught += 1
                continue
            report = r.chunk_report  # type: ignore[attr-defined]
            r.close()
            caught += report.corrupt > 0
            lost += report.messages_lost
        print(f"{suffix}: {size / MIB:.0f} MiB, {chunks} chunks; 1 MiB random at a random offset "
              f"caught in {caught} of {args.trials} trials ({lost} messages reported lost); "
              f"chunk checks {check_s * 1000:.0f} ms ({size / MIB / max(check_s, 1e-9):.0f} MiB/s)")  # fmt: skip
    shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
