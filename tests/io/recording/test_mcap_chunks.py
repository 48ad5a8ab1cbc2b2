"""MCAP chunks read once, ahead, in a reader thread: the same messages in the same order as
rosbags' own reader, damage counted, an error in the thread one clear error, no thread left."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from artmap.io.recording import RecordingError, map_recording, mcap_chunks, open_recording
from artmap.io.recording.mcap_chunks import ChunkPrefetcher
from artmap.io.recording.readers import CorruptRecordingError
from artmap.perception.instance_ids import InstanceIdSegmenter

from .conftest import N_FRAMES, inline_mapper


@pytest.fixture(scope="module")
def mcap(rendered: list, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from artmap.io.recording import write_recording

    return write_recording(tmp_path_factory.mktemp("mcap") / "run.mcap", rendered)


def _reader_threads() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith("artmap-mcap")]


def _rosbags_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message as rosbags' own MCAP reader gives it (no artmap code in between)."""
    from rosbags.rosbag2.storage_mcap import McapReader

    r = McapReader(path)
    r.open()
    try:
        return [(c.topic, t, bytes(d)) for c, t, d in r.messages(r.connections)]
    finally:
        r.close()


def test_same_messages_in_the_same_order_as_rosbags(mcap: Path) -> None:
    reference = _rosbags_messages(mcap)
    r = open_recording(mcap)
    storage = r._reader.readers[0].storage  # type: ignore[attr-defined]
    n_chunks = len(storage.chunks)
    assert n_chunks > 2  # several chunks, so their order matters
    try:
        ours = [(c.topic, t, bytes(d)) for c, t, d in storage.messages(storage.connections)]
        decoded = [(m.topic, m.log_time) for m in r.messages(list(r.topics()))]
    finally:
        r.close()
    assert ours == reference
    assert decoded == [(topic, t) for topic, t, _ in reference]
    assert r.chunk_report.chunks == n_chunks and r.chunk_report.corrupt == 0
    assert _reader_threads() == []


def test_a_topic_subset_is_read_in_order(mcap: Path) -> None:
    reference = [m for m in _rosbags_messages(mcap) if m[0] == "/camera/instance_ids"]
    r = open_recording(mcap)
    try:
        got = [(m.topic, m.log_time) for m in r.messages(["/camera/instance_ids"])]
    finally:
        r.close()
    assert got == [(topic, t) for topic, t, _ in reference] and len(got) == N_FRAMES


def test_an_error_in_the_reader_thread_is_one_error_not_a_hang(
    mcap: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = mcap_chunks.decode_chunk
    calls = []

    def failing(fh, chunk, wanted, start, stop):  # type: ignore[no-untyped-def]
        calls.append(chunk.chunk_start_offset)
        if len(calls) == 3:
            raise MemoryError("no memory for the chunk")
        return real(fh, chunk, wanted, start, stop)

    monkeypatch.setattr(mcap_chunks, "decode_chunk", failing)
    r = open_recording(mcap)
    with pytest.raises(CorruptRecordingError, match="no memory for the chunk") as err:
        for _ in r.messages(list(r.topics())):
            pass
    r.close()
    assert "\n" not in str(err.value) and _reader_threads() == []

    calls.clear()
    with pytest.raises(RecordingError, match=r"mapped \d+ frames before that"):
        map_recording(mcap, mapper=inline_mapper(), segmenter=InstanceIdSegmenter(),
                      out_map=tmp_path / "a.yaml")  # fmt: skip
    assert (tmp_path / "a.yaml").is_file() and _reader_threads() == []


def test_a_damaged_payload_is_counted_and_skipped_while_reading(mcap: Path, tmp_path: Path) -> None:
    r = open_recording(mcap)
    storage = r._reader.readers[0].storage  # type: ignore[attr-defined]
    chunk = storage.chunks[len(storage.chunks) // 2]
    n_lost = sum(chunk.channel_count.values())
    total = sum(1 for _ in r.messages(list(r.topics())))
    r.close()
    bad = tmp_path / "bad.mcap"
    data = bytearray(mcap.read_bytes())
    at = chunk.chunk_start_offset + chunk.chunk_length - 100  # inside the payload
    data[at : at + 8] = bytes(x ^ 0xFF for x in data[at : at + 8])
    bad.write_bytes(bytes(data))

    r = open_recording(bad)
    assert r.chunk_report.corrupt == 0  # the header is intact: found only when read
    got = sum(1 for _ in r.messages(list(r.topics())))
    report = r.chunk_report
    r.close()
    assert (report.corrupt, report.messages_lost) == (1, n_lost)
    assert "CRC mismatch" in report.first_error and got == total - n_lost


def test_stopping_early_leaves_no_reader_thread(mcap: Path, tmp_path: Path) -> None:
    res = map_recording(mcap, mapper=inline_mapper(), segmenter=InstanceIdSegmenter(),
                        out_map=tmp_path / "a.yaml", max_frames=2)  # fmt: skip
    assert res.progress.images == 2 and _reader_threads() == []


def test_prefetcher_gives_results_in_order_and_stays_bounded() -> None:
    started: list[int] = []
    gate = threading.Event()

    def decode(i: int) -> int:
        started.append(i)
        gate.wait(5)
        return i * i

    p = ChunkPrefetcher(list(range(10)), decode, depth=3)
    try:
        assert (len(p._ahead), len(p._todo)) == (3, 7)  # queued: the window, no more
        gate.set()
        assert [p.next() for _ in range(10)] == [i * i for i in range(10)]
    finally:
        p.close()
    assert np.array_equal(started, np.arange(10))


def test_the_reader_thread_changes_nothing_mapped(
    mcap: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def run(depth: int) -> tuple[list, list]:
        monkeypatch.setattr(mcap_chunks, "PREFETCH", depth)
        r = open_recording(mcap)
        try:
            order = [(m.topic, m.log_time) for m in r.messages(list(r.topics()))]
        finally:
            r.close()
        res = map_recording(mcap, mapper=inline_mapper(), segmenter=InstanceIdSegmenter(),
                            out_map=tmp_path / f"{depth}.yaml")  # fmt: skip
        return order, [(a.class_name, a.position.tolist(), a.radius) for a in res.artifacts]

    serial, threaded = run(0), run(3)
    assert serial == threaded and len(serial[1]) > 0
