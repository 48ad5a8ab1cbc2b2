"""Shared test data: a short synthetic run and the recordings exported from it."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rosbags")

from artmap.config import config_from_dict
from artmap.mapper import Mapper
from artmap.sim.synthetic import example_path, example_scene

N_FRAMES = 14


@pytest.fixture(scope="session")
def rendered() -> list:
    scene = example_scene(seed=0)
    return [
        scene.render(T, stamp=10**18 + i * 100_000_000)
        for i, T in enumerate(example_path(N_FRAMES))
    ]


def inline_mapper() -> Mapper:
    return Mapper(config_from_dict({"manager": {"stabilizer": "inline"}}))


@pytest.fixture(scope="session")
def direct_artifacts(rendered: list) -> list:
    m = inline_mapper()
    for r in rendered:
        m.process(r.frame, r.detections, on_error="skip")
    return m.finalize()


@pytest.fixture(scope="session")
def ros1_bag(rendered: list, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from artmap.io.recording import write_recording

    return write_recording(tmp_path_factory.mktemp("rec") / "run.bag", rendered)


REPO = Path(__file__).resolve().parents[3]
VELODYNE_BAG = REPO.parent / "shared/data/ros2-velodyne-packets-bag/1673400471837873222"
