"""The Mapper facade: config in, atomic map + effective config out, checkpoints."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from artmap import Detection, Frame, Mapper, __version__, load_map
from artmap.config import config_from_dict


def plate_frame(K, stamp: int) -> tuple[Frame, list[Detection]]:  # type: ignore[no-untyped-def]
    depth = np.zeros(K.shape, np.float32)
    depth[200:280, 280:360] = 2.0
    frame = Frame(stamp=stamp, intrinsics=K, T_map_camera=np.eye(4), depth=depth)
    return frame, [Detection("box", 0.9, depth > 0)]


def test_save_writes_config_and_version(K, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    cfg = config_from_dict(
        {
            "sensors": "camera",
            "fusion": {"surface_offset": 0.0},  # the plate's surface centroid
            "manager": {"stabilizer": "inline", "window": 4},
        }
    )
    mapper = Mapper(cfg, frame_id="world")
    for i in range(4):
        mapper.process(*plate_frame(K, i * 100_000_000))
    mapper.finalize()
    m = load_map(mapper.save(tmp_path / "out" / "artifacts.yaml"))
    assert m.frame_id == "world" and m.generator == f"artmap {__version__}"
    assert config_from_dict(m.config) == cfg
    (a,) = m.artifacts
    np.testing.assert_allclose(a.position, [0.0, 0.0, 2.0], atol=5e-3)
    assert a.observations == 4 and a.sensors == ["camera"]


def test_checkpoint_saves_the_stable_map_periodically(K, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    mapper = Mapper(config_from_dict({"manager": {"stabilizer": "inline", "window": 2}}))
    path = tmp_path / "ckpt.yaml"
    assert mapper.checkpoint(path, every_s=3600.0) is False and not path.exists()
    mapper.process(*plate_frame(K, 0))
    assert mapper.checkpoint(path, every_s=0.0) is True
    assert len(load_map(path).artifacts) == 1  # stable after N/2 = 1 observation
    mapper.close()
