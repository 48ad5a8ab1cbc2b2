"""A killed experiment rerun into the same folder: finished tasks are read back, not redone."""

from __future__ import annotations

import os
from pathlib import Path

from artmap.sim.experiment import RESULT_FILE, load_done, make_tasks, run_experiment


def _tasks(out: Path, world: Path, profile: Path):  # type: ignore[no-untyped-def]
    return make_tasks(out, worlds=[str(world)], seeds=[0, 1], profiles=[str(profile)],
                      setups=("lidar",), workers=1, pictures=False, max_frames=20)  # fmt: skip


def test_a_rerun_skips_finished_tasks_and_redoes_a_broken_one(
    tmp_path: Path, tiny_world_file: Path, small_profile_file: Path
) -> None:
    out = tmp_path / "exp"
    first = run_experiment(_tasks(out, tiny_world_file, small_profile_file), workers=1)
    a, b = (Path(r.task.out) for r in first.results)
    mtimes = {p: p.stat().st_mtime_ns for p in (a / RESULT_FILE, a / "lidar" / "artifacts.yaml")}
    # task b was killed while its result file was being written (a torn file)
    data = (b / RESULT_FILE).read_bytes()
    (b / RESULT_FILE).write_bytes(data[: len(data) // 2])
    b_mtime = (b / "lidar" / "artifacts.yaml").stat().st_mtime_ns
    os.utime(b / "lidar" / "artifacts.yaml", ns=(b_mtime - 10**9, b_mtime - 10**9))

    again = run_experiment(_tasks(out, tiny_world_file, small_profile_file), workers=1)
    assert [r.resumed for r in again.results] == [True, False]
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes  # a: not recomputed
    assert (b / "lidar" / "artifacts.yaml").stat().st_mtime_ns > b_mtime - 10**9  # b: redone
    for r1, r2 in zip(first.results, again.results, strict=True):
        assert r2.evaluations["lidar"].to_dict() == r1.evaluations["lidar"].to_dict()
    assert (
        again.aggregates["small"]["lidar"].to_dict() == first.aggregates["small"]["lidar"].to_dict()
    )


def test_a_result_of_another_task_is_not_taken(
    tmp_path: Path, tiny_world_file: Path, small_profile_file: Path
) -> None:
    """Same folder, other settings (more frames): the old result does not count."""
    out = tmp_path / "exp"
    tasks = _tasks(out, tiny_world_file, small_profile_file)[:1]
    run_experiment(tasks, workers=1)
    assert load_done(tasks[0]) is not None
    import dataclasses

    assert load_done(dataclasses.replace(tasks[0], max_frames=21)) is None
    assert load_done(dataclasses.replace(tasks[0], nthreads=3)) is not None  # threads: same result
    (Path(tasks[0].out) / "lidar" / "evaluation.json").unlink()
    assert load_done(tasks[0]) is None  # an output missing: redone
