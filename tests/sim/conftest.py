"""Fixtures: a tiny world and a small, fast sensor profile."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

try:  # any import failure skips, with its cause (a wheel can be installed yet unloadable)
    import embreex  # noqa: F401
except Exception as exc:  # pragma: no cover - depends on the environment
    pytest.skip(
        f"the simulator's ray caster (embreex) cannot be imported: {type(exc).__name__}: {exc}; "
        "install it with: pip install -e '.[sim]'",
        allow_module_level=True,
    )

TINY = {
    "name": "tiny",
    "floor": {"min": [0, 0], "max": [10, 6]},
    "walls": [
        {"from": [0, 0], "to": [10, 0]},
        {"from": [10, 0], "to": [10, 6]},
        {"from": [10, 6], "to": [0, 6]},
        {"from": [0, 6], "to": [0, 0]},
    ],
    "objects": [
        {"class": "couch", "position": [5.0, 5.2], "yaw": 1.5708},
        {"class": "person", "position": [8.5, 1.0], "yaw": 2.5},
        {"class": "plant", "position": [8.5, 5.0]},
        {"class": "person", "position": [2.0, 1.2]},
    ],
    "random_objects": {"counts": {"vase": 1, "plant": 1}},
    "path": {"waypoints": [[1.0, 3.0], [9.0, 3.0], [1.0, 3.0]], "speed": 1.0, "turn_rate": 1.5},
}


def small_profile(base: str = "ideal") -> dict:
    """A built-in profile at a quarter of the pixels (424 x 240), for fast tests."""
    from artmap.sim.profile import load_profile

    data = load_profile(base).model_dump(mode="json")
    data["name"] = f"{base}-small"
    data["camera"].update(width=424, height=240)
    data["detector"].update(area_50_px=data["detector"]["area_50_px"] / 4, min_area_px=10)
    return data


@pytest.fixture
def tiny_world_data() -> dict:
    import copy

    return copy.deepcopy(TINY)


@pytest.fixture
def tiny_world_file(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(TINY, sort_keys=False))
    return p


@pytest.fixture
def small_profile_file(tmp_path: Path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(yaml.safe_dump(small_profile("ideal"), sort_keys=False))
    return p
