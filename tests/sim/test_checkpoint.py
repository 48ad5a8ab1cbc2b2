"""``simulate`` checkpoints the map while it runs: a killed run keeps it, no leftovers."""

from __future__ import annotations

from pathlib import Path

import pytest

import artmap.mapper
from artmap.io.map_yaml import load_map
from artmap.sim.profile import load_profile
from artmap.sim.run import simulate
from artmap.sim.world_spec import load_world
from tests._kill import artmap_process, kill_9_when


def test_simulate_checkpoints_every_n_frames(
    tiny_world_file: Path, small_profile_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(artmap.mapper, "CHECKPOINT_MAX_SHARE", 0.0)  # exactly by frames
    path = tmp_path / "artifacts.yaml"
    seen: dict[int, int] = {}

    def on_frame(i: int, n: int) -> None:  # after frame i's checkpoint (if due)
        seen[i] = len(load_map(path).artifacts) if path.exists() else -1

    run = simulate(load_world(tiny_world_file), load_profile(small_profile_file), seed=1,
                   max_frames=30, nthreads=1, on_frame=on_frame, checkpoints={"fusion": path},
                   checkpoint_every_s=1e9, checkpoint_every_frames=10)  # fmt: skip
    assert [seen[i] for i in (1, 9)] == [-1, -1]  # nothing before frame 10
    assert seen[10] >= 0 and seen[29] == seen[20]  # written at 10, 20 (and 30), not between
    # the last checkpoint is the stable buffer; the final merge can only join artifacts of it
    assert seen[30] >= len(run.setups["fusion"].map_data.artifacts) > 0
    # the map knows its world: the world's name and its floor plan's hash (issue 14)
    from artmap.io.occupancy_map import grid_sha256
    from artmap.sim.floorplan import world_occupancy

    env = run.setups["fusion"].map_data.environment
    world = load_world(tiny_world_file)
    assert env is not None and env.name == world.name
    assert env.map_sha256 == grid_sha256(world_occupancy(world))
    assert load_map(path).environment == env


def test_kill_9_during_simulate_keeps_the_map(
    tiny_world_data: dict, small_profile_file: Path, tmp_path: Path
) -> None:
    import yaml

    tiny_world_data["path"]["waypoints"] *= 10  # ten laps: checkpoints long before the end
    tiny_world_file = tmp_path / "long.yaml"
    tiny_world_file.write_text(yaml.safe_dump(tiny_world_data, sort_keys=False))
    out = tmp_path / "sim"
    path = out / "artifacts.yaml"

    def checkpointed() -> bool:
        try:
            return len(load_map(path).artifacts) > 0
        except Exception:
            return False

    proc = artmap_process("simulate", "--world", str(tiny_world_file), "--profile",
                          str(small_profile_file), "--seed", "1", "-o", str(out), "--threads", "1")  # fmt: skip
    kill_9_when(proc, checkpointed)
    assert not (out / "evaluation.json").exists()  # killed before the run's own outputs
    assert len(load_map(path).artifacts) > 0
    assert list(out.glob(".*")) == []  # atomic writes leave no temporaries
