"""``artmap map`` of several recordings (a list, a folder, a glob): one task per recording,
each into OUT/<name>/, the maps equal to mapping each recording alone; reruns skip them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from artmap.cli.map_batch import expand_recordings, output_folders
from artmap.errors import InputError
from tests._ray import local_ray  # noqa: F401 (a fixture of the last test)


def _touch(p: Path) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(b"")
    return p


def test_a_folder_a_glob_and_a_list_of_recordings(tmp_path: Path) -> None:
    a, b = _touch(tmp_path / "r" / "a.mcap"), _touch(tmp_path / "r" / "b.bag")
    bag2 = tmp_path / "r" / "c"
    _touch(bag2 / "metadata.yaml")
    _touch(tmp_path / "r" / "notes.txt")
    assert expand_recordings([a]) == ([a], False)  # one recording named alone
    assert expand_recordings([bag2]) == ([bag2], False)  # a ROS 2 bag folder is one recording
    assert expand_recordings([tmp_path / "r"]) == ([a, b, bag2], True)
    assert expand_recordings([tmp_path / "r" / "*.mcap"]) == ([a], True)
    assert expand_recordings([b, a, b]) == ([b, a], True)
    with pytest.raises(InputError, match=r"x\*.mcap: no file or folder matches"):
        expand_recordings([tmp_path / "x*.mcap"])
    _touch(tmp_path / "empty" / "notes.txt")
    with pytest.raises(InputError, match="a folder with no recordings in it"):
        expand_recordings([tmp_path / "empty"])
    b2 = _touch(tmp_path / "s" / "b.mcap")
    assert output_folders([a, b, b2], tmp_path / "o") == [
        tmp_path / "o" / "a", tmp_path / "o" / "b.bag", tmp_path / "o" / "b.mcap"
    ]  # fmt: skip


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short simulated recordings (the tiny world, seeds 0 and 1, 25 frames) in a folder."""
    pytest.importorskip("rosbags")
    from artmap.io.recording import write_recording
    from artmap.sim.floorplan import world_occupancy
    from artmap.sim.profile import profile_from_dict
    from artmap.sim.run import simulate
    from artmap.sim.world_spec import world_from_dict
    from tests.sim.conftest import TINY, small_profile  # skips without the simulator

    folder = tmp_path_factory.mktemp("recordings")
    spec = world_from_dict(TINY)
    for seed in (0, 1):
        frames: list[tuple[Any, list[Any]]] = []
        simulate(spec, profile_from_dict(small_profile("ideal")), seed=seed, setups=("fusion",),
                 max_frames=25, nthreads=1, on_frame_data=lambda f, d, k=frames: k.append((f, d)))  # fmt: skip
        write_recording(folder / f"s{seed}.mcap", frames, overwrite=True,
                        occupancy=world_occupancy(spec))  # fmt: skip
    return folder


def _map(*args: str) -> Any:
    from artmap.cli.main import app

    res = CliRunner().invoke(app, ["map", *args, "--segmenter", "instance-ids", "--no-markers"])
    assert res.exit_code == 0, res.output
    return res


def _artifacts(path: Path) -> list[tuple[Any, ...]]:
    from artmap.io.map_yaml import load_map

    return [(a.class_name, a.position.tolist(), a.radius, a.observations)
            for a in load_map(path).artifacts]  # fmt: skip


def test_a_folder_maps_each_recording_as_alone_and_a_rerun_skips_them(
    recordings: Path, tmp_path: Path
) -> None:
    for seed in (0, 1):
        _map(str(recordings / f"s{seed}.mcap"), "--out", str(tmp_path / "alone" / f"s{seed}"))
    res = _map(str(recordings), "--out", str(tmp_path / "all"), "--workers", "2")
    for seed in (0, 1):
        got = _artifacts(tmp_path / "all" / f"s{seed}" / "artifacts.yaml")
        assert got == _artifacts(tmp_path / "alone" / f"s{seed}" / "artifacts.yaml")
        assert len(got) >= 2
        assert (tmp_path / "all" / f"s{seed}" / "occupancy.pgm").exists()
    assert "2 recordings mapped" in res.output
    run_json = tmp_path / "all" / "s0" / "run.json"
    before = run_json.stat().st_mtime_ns
    (tmp_path / "all" / "s1" / "run.json").unlink()  # s1 was killed before it finished
    res = _map(str(recordings / "*.mcap"), "--out", str(tmp_path / "all"), "--workers", "1")
    assert run_json.stat().st_mtime_ns == before  # s0: not mapped again
    assert (tmp_path / "all" / "s1" / "run.json").exists()
    assert res.output.count("done before") == 1


@pytest.mark.usefixtures("local_ray")
def test_on_ray_the_maps_are_the_same(recordings: Path, tmp_path: Path) -> None:
    _map(str(recordings), "--out", str(tmp_path / "local"), "--workers", "1")
    _map(str(recordings / "s0.mcap"), str(recordings / "s1.mcap"), "--ray", "local",
         "--out", str(tmp_path / "ray"))  # fmt: skip
    for seed in (0, 1):
        name = Path(f"s{seed}") / "artifacts.yaml"
        assert _artifacts(tmp_path / "ray" / name) == _artifacts(tmp_path / "local" / name)
