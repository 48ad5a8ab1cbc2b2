"""The recording read in a second process (``artmap.io.recording.prefetch``): the same map as
in one process, errors as one line, SIGTERM and Ctrl-C save the map, nothing left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from artmap.io.map_yaml import load_map
from artmap.io.recording import RecordingError, map_recording, write_recording
from artmap.io.recording import assemble as assemble_mod
from artmap.io.recording.prefetch import ProcessSource, RemoteTraceback
from artmap.perception.instance_ids import InstanceIdSegmenter
from tests._kill import artmap_process

from .conftest import N_FRAMES, inline_mapper

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux (fork)")


@pytest.fixture(scope="module")
def mcap(rendered: list, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_recording(tmp_path_factory.mktemp("prefetch") / "run.mcap", rendered)


def _without_stamps(path: Path) -> list[str]:
    """The map file but its ``created`` / ``session`` stamps (the run's wall-clock time)."""
    text = path.read_text(encoding="utf-8").splitlines()
    return [line for line in text if not line.lstrip().startswith(("created:", "session:"))]


def _map(rec: Path, out: Path, prefetch: bool, **kw):  # type: ignore[no-untyped-def]
    return map_recording(rec, mapper=inline_mapper(), segmenter=InstanceIdSegmenter(),
                         out_map=out, prefetch_process=prefetch, **kw)  # fmt: skip


def _running_children() -> set[int]:
    """This process' children that still run (not zombies)."""
    me = os.getpid()
    path = Path(f"/proc/{me}/task/{me}/children")
    if not path.exists():
        return set()
    alive = set()
    for pid in path.read_text().split():
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(int(pid))
    return alive


_BEFORE: set[int] = set()


@pytest.fixture(autouse=True)
def _children_before() -> None:
    """The children other tests left running (a pool, a server): not this test's."""
    _BEFORE.clear()
    _BEFORE.update(_running_children())


def _children_alive() -> list[int]:
    """Children started since the test began that still run (a producer left behind)."""
    return sorted(_running_children() - _BEFORE)


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_two_processes_give_the_same_map_as_one(
    fmt: str, mcap: Path, ros1_bag: Path, tmp_path: Path
) -> None:
    rec = mcap if fmt == "mcap" else ros1_bag
    one = _map(rec, tmp_path / "one.yaml", prefetch=False)
    two = _map(rec, tmp_path / "two.yaml", prefetch=True)
    assert _without_stamps(tmp_path / "one.yaml") == _without_stamps(tmp_path / "two.yaml")
    assert len(two.artifacts) == len(one.artifacts) > 0
    assert (two.progress.images, two.progress.processed) == (N_FRAMES, one.progress.processed)
    assert two.progress.skipped == one.progress.skipped and two.progress.notes == one.progress.notes
    assert vars(two.chunk_report) == vars(one.chunk_report)
    assert one.reader_process_cpu_s is None and two.reader_process_cpu_s > 0
    assert _children_alive() == []


def test_max_frames_and_progress_as_in_one_process(mcap: Path, tmp_path: Path) -> None:
    seen: dict[bool, list[tuple[int, int]]] = {True: [], False: []}
    for prefetch in (False, True):
        _map(mcap, tmp_path / f"{prefetch}.yaml", prefetch, max_frames=5,
             progress=lambda p, k=prefetch: seen[k].append((p.processed, p.total_images)))  # fmt: skip
    assert seen[True] == seen[False] and [p for p, _ in seen[True]] == [1, 2, 3, 4, 5]
    assert _without_stamps(tmp_path / "True.yaml") == _without_stamps(tmp_path / "False.yaml")


def test_an_image_segmenter_runs_in_the_main_process(rendered: list, tmp_path: Path) -> None:
    import dataclasses

    import numpy as np

    with_rgb = [
        dataclasses.replace(r, frame=dataclasses.replace(
            r.frame, rgb=np.full((*r.frame.intrinsics.shape, 3), 7, np.uint8)))
        for r in rendered[:4]
    ]  # fmt: skip
    rec = write_recording(tmp_path / "rgb.mcap", with_rgb)
    calls = []

    class Nothing:  # any segmenter but instance-ids: it gets the colour image, here
        def segment(self, image):  # type: ignore[no-untyped-def]
            calls.append(image.shape)
            return []

    res = map_recording(rec, mapper=inline_mapper(), segmenter=Nothing(),
                        out_map=tmp_path / "a.yaml", prefetch_process=True)  # fmt: skip
    assert len(calls) == res.progress.processed == 4 and res.artifacts == []


def _at_frame(monkeypatch: pytest.MonkeyPatch, n: int, action) -> None:  # type: ignore[no-untyped-def]
    """``action()`` when the ``n``-th frame is built (in the producer)."""
    real = assemble_mod.FrameBuilder.build
    built = []

    def build(self, parts):  # type: ignore[no-untyped-def]
        built.append(1)
        if len(built) == n:
            action()
        return real(self, parts)

    monkeypatch.setattr(assemble_mod.FrameBuilder, "build", build)


def test_an_error_in_the_producer_is_raised_here_and_the_map_saved(
    mcap: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def bad_message() -> None:
        raise RecordingError("bad message in frame 6")

    _at_frame(monkeypatch, 6, bad_message)
    out = tmp_path / "a.yaml"
    with pytest.raises(RecordingError, match=r"^bad message in frame 6$") as err:
        _map(mcap, out, prefetch=True)
    assert isinstance(err.value.__cause__, RemoteTraceback)
    assert "bad message in frame 6" in str(err.value.__cause__)  # the producer's traceback
    assert load_map(out).artifacts is not None and _children_alive() == []

    def bug(self, parts):  # type: ignore[no-untyped-def]
        raise ValueError("x")

    monkeypatch.setattr(assemble_mod.FrameBuilder, "build", bug)  # a bug keeps its type
    with pytest.raises(ValueError, match=r"^x$"):
        _map(mcap, tmp_path / "b.yaml", prefetch=True)
    assert _children_alive() == []


def test_a_killed_producer_is_one_error_not_a_hang(
    mcap: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _at_frame(monkeypatch, 4, lambda: os.kill(os.getpid(), signal.SIGKILL))  # the producer
    out = tmp_path / "a.yaml"
    with pytest.raises(RecordingError, match="ended unexpectedly \\(killed by signal 9\\)") as err:
        _map(mcap, out, prefetch=True)
    assert "\n" not in str(err.value) and out.is_file() and _children_alive() == []


def test_producer_logs_reach_this_process(
    mcap: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    import logging

    real = assemble_mod.FrameBuilder.build

    def build(self, parts):  # type: ignore[no-untyped-def]
        logging.getLogger("artmap.io.recording.assemble").warning("frame at %d", parts.stamp)
        return real(self, parts)

    monkeypatch.setattr(assemble_mod.FrameBuilder, "build", build)
    with caplog.at_level(logging.WARNING):
        _map(mcap, tmp_path / "a.yaml", prefetch=True)
    got = [r for r in caplog.records if r.getMessage().startswith("frame at ")]
    assert len(got) == N_FRAMES and got[0].name == "artmap.io.recording.assemble"


@pytest.mark.parametrize("ring", [{"slots": 2, "slot_bytes": 1024}, {"slots": 1}])
def test_items_larger_than_a_slot_and_a_one_slot_ring(
    ring: dict, mcap: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    kw = {**ProcessSource.__init__.__kwdefaults__, **ring}  # type: ignore[dict-item]
    monkeypatch.setattr(ProcessSource.__init__, "__kwdefaults__", kw)
    _map(mcap, tmp_path / "small.yaml", prefetch=True)
    _map(mcap, tmp_path / "one.yaml", prefetch=False)
    assert _without_stamps(tmp_path / "small.yaml") == _without_stamps(tmp_path / "one.yaml")


_SLOW_RUN = """
import os, signal, sys, time
# Ctrl-C as in a terminal, whatever this test was started from (a shell's background job
# ignores SIGINT, and its children inherit that: the run would never see the interrupt)
signal.signal(signal.SIGINT, signal.default_int_handler)
import artmap.mapper
from artmap.config import config_from_dict
from artmap.io.recording import RecordingConfig, map_recording
from artmap.perception.instance_ids import InstanceIdSegmenter
process = artmap.mapper.Mapper.process
def slow(self, *a, **k):
    time.sleep(0.2)
    return process(self, *a, **k)
artmap.mapper.Mapper.process = slow
def ready(p):
    if p.processed == 3:
        print("ready", flush=True)
try:
    map_recording(sys.argv[1], mapper=artmap.mapper.Mapper(config_from_dict(
        {"manager": {"stabilizer": "inline"}})), segmenter=InstanceIdSegmenter(),
        out_map=sys.argv[2], progress=ready, prefetch_process=True,
        recording=RecordingConfig(checkpoint_every_s=1e9, checkpoint_every_frames=1000))
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_sigterm_and_ctrl_c_stop_both_processes_and_save_the_map(
    sig: int, mcap: Path, tmp_path: Path
) -> None:
    out = tmp_path / "a.yaml"
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(_SLOW_RUN), str(mcap), str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,  # a process group of its own: SIGINT to it as Ctrl-C does
    )  # fmt: skip
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        kids = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
        assert len(kids) == 1  # the producer
        assert not out.exists()  # no checkpoint yet: what is there is the final save
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)  # the whole group, as a terminal's Ctrl-C
        else:
            proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if sig == signal.SIGKILL:  # nothing saved; the producer ends at its next hand-over
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 130 and "interrupted" in stdout
        assert "Traceback" not in stderr, stderr
        assert load_map(out).artifacts is not None  # a whole map file, saved by the run
    deadline = time.monotonic() + 5
    while Path(f"/proc/{kids[0]}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # reaped by the run; a zombie only until its parent has gone
    stat = Path(f"/proc/{kids[0]}/stat")
    assert not stat.exists() or stat.read_text().rsplit(")", 1)[1].split()[0] == "Z"


def test_cli_chunk_damage_found_by_the_producer_is_one_line(mcap: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    data = bytearray(mcap.read_bytes())
    at = len(data) // 2  # inside a chunk's payload: found by the producer while reading
    data[at : at + 64] = bytes(x ^ 0xFF for x in data[at : at + 64])
    bad.write_bytes(bytes(data))
    proc = artmap_process("map", str(bad), "--segmenter", "instance-ids", "--no-markers",
                          "--prefetch-process", "--strict", "-o", str(tmp_path / "out"))  # fmt: skip
    _, stderr = proc.communicate(timeout=300)
    lines = [line for line in stderr.decode().splitlines() if line.strip()]
    # the producer's chunk warning (logged here, as in one process), then the error line
    assert [line for line in lines if line.startswith("error:")] == lines[-1:]
    assert "chunks corrupt" in lines[-1] and "was saved" in lines[-1]
    assert not any("Traceback" in line for line in lines)
    assert (tmp_path / "out" / "artifacts.yaml").is_file()


def test_the_default_is_two_processes_unless_a_thread_runs(mcap: Path, tmp_path: Path) -> None:
    import threading

    from artmap.io.recording.prefetch import prefetch_process_available

    if not prefetch_process_available():
        pytest.skip("one core, not Linux, or another thread runs: one process by default")
    res = map_recording(mcap, mapper=inline_mapper(), segmenter=InstanceIdSegmenter(),
                        out_map=tmp_path / "a.yaml")  # fmt: skip
    assert res.reader_process_cpu_s is not None
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not prefetch_process_available()
        res = map_recording(mcap, mapper=inline_mapper(), segmenter=InstanceIdSegmenter(),
                            out_map=tmp_path / "b.yaml")  # fmt: skip
        assert res.reader_process_cpu_s is None
    finally:
        stop.set()
        other.join()


def test_a_failed_fork_falls_back_to_one_process(
    mcap: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    def no_fork() -> int:
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    res = _map(mcap, tmp_path / "a.yaml", prefetch=True)
    assert res.reader_process_cpu_s is None and res.progress.processed == N_FRAMES
    assert any("cannot start the reading process" in r.getMessage() for r in caplog.records)


def test_a_mapper_that_keeps_frames_sees_them_unchanged(mcap: Path, tmp_path: Path) -> None:
    import numpy as np

    kept: dict[bool, list] = {True: [], False: []}
    for prefetch in (False, True):
        mapper = inline_mapper()
        process = mapper.process

        def keep(frame, dets, *, on_error, k=prefetch, process=process):  # type: ignore[no-untyped-def]
            kept[k].append((frame.depth, frame.lidar_points, [d.mask for d in dets]))
            return process(frame, dets, on_error=on_error)

        mapper.process = keep  # type: ignore[method-assign]
        map_recording(mcap, mapper=mapper, segmenter=InstanceIdSegmenter(),
                      out_map=tmp_path / f"{prefetch}.yaml", prefetch_process=prefetch)  # fmt: skip
    assert len(kept[True]) == len(kept[False]) == N_FRAMES  # more frames than ring slots
    for (d1, p1, m1), (d2, p2, m2) in zip(kept[True], kept[False], strict=True):
        assert np.array_equal(d1, d2, equal_nan=True) and np.array_equal(p1, p2)
        assert all(np.array_equal(a, b) for a, b in zip(m1, m2, strict=True))
