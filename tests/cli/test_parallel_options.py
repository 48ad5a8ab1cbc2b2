"""The options of the commands that run many tasks: sizes, a bare --ray, the executor."""

from __future__ import annotations

from pathlib import Path

import pytest

from artmap.cli.parallel_options import executor_from_options, memory_bytes, ray_flag_argv
from artmap.errors import InputError


def test_memory_sizes() -> None:
    assert memory_bytes(None) is None
    assert memory_bytes("2G") == 2 * 1024**3
    assert memory_bytes("512M") == 512 * 1024**2
    assert memory_bytes("1.5GiB") == 3 * 1024**3 // 2
    assert memory_bytes("4096") == 4096
    for bad in ("2X", "", "-1G", "0"):
        with pytest.raises(InputError, match=r"--memory-per-task: .* is not a size such as 2G"):
            memory_bytes(bad)


def test_a_bare_ray_flag_is_a_local_ray(tmp_path: Path) -> None:
    rec = tmp_path / "host:1"  # a recording whose name looks like an address
    rec.write_bytes(b"")
    assert ray_flag_argv(["experiment", "--ray"]) == ["experiment", "--ray=local"]
    assert ray_flag_argv(["experiment", "--ray", "--seeds", "0"]) == [
        "experiment", "--ray=local", "--seeds", "0"]  # fmt: skip
    assert ray_flag_argv(["map", "--ray", "a.mcap", "b.mcap"]) == [
        "map", "--ray=local", "a.mcap", "b.mcap"]  # fmt: skip
    for address in ("auto", "head:6379", "ray://10.0.0.1:10001", "local"):
        assert ray_flag_argv(["map", "--ray", address, "a.mcap"]) == ["map", "--ray", address,
                                                                      "a.mcap"]  # fmt: skip
    assert ray_flag_argv(["map", "--ray", str(rec)]) == ["map", "--ray=local", str(rec)]
    assert ray_flag_argv(["map", "--ray=auto", "x"]) == ["map", "--ray=auto", "x"]


def test_the_options_give_the_executor() -> None:
    local = executor_from_options(3, None, cpus_per_task=2, retries=1)
    assert local.name == "local" and local.workers == 3  # type: ignore[attr-defined]
    assert local.resources.cpus == 2 and local.resources.retries == 1
    ray = executor_from_options(2, "local", memory_per_task="1G")
    assert ray.name == "ray" and ray.address is None  # type: ignore[attr-defined]
    assert ray.resources.memory_bytes == 2**30
    assert executor_from_options(2, "auto").address == "auto"  # type: ignore[attr-defined]
