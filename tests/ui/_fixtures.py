"""A small hand-made artifacts map and occupancy map for the UI tests (goals computed by hand)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

ARTIFACTS_YAML = """\
# artmap artifacts map; schema: docs/map_format.md
artmap_map: 1
frame_id: map
created: '2026-01-10T09:00:00Z'
generator: artmap test
config: null
artifacts:
- id: 1
  class: chair
  position: [2.0, 1.0, 0.4]
  radius: 0.3
  view_angle: 0.0
  variance: 0.001
  observations: 12
  first_seen: 1700000000000000000
  last_seen: 1700000009000000000
  sensors: {camera: 10, lidar: 12}
- id: 2
  class: plant
  position: [4.0, 3.0, 0.5]
  radius: 0.25
  view_angle: 1.5707963267948966
  variance: 0.002
  observations: 8
  first_seen: 1700000001000000000
  last_seen: 1700000008000000000
  sensors: {camera: 8}
- id: 3
  class: person
  position: [1.0, 4.0, 0.9]
  radius: 0.35
  view_angle: 3.141592653589793
  variance: 0.003
  observations: 20
  first_seen: 1700000002000000000
  last_seen: 1700000007000000000
  sensors: {camera: 20, lidar: 5}
tombstones:
- id: 9
  class: couch
  position: [3.0, 0.5, 0.4]
  radius: 0.6
  deleted_at: '2026-01-09T10:00:00Z'
  deleted_by: ops
  reason: false positive
"""

STANDOFF = 0.5
# goal = position - (radius + standoff) * (cos φ, sin φ), yaw = φ  (by hand)
EXPECTED_GOALS = {
    1: (2.0 - 0.8, 1.0, 0.0),  # seen along +x: stand 0.8 m to its -x side
    2: (4.0, 3.0 - 0.75, math.pi / 2),  # seen along +y: 0.75 m below it
    3: (1.0 + 0.85, 4.0, math.pi),  # seen along -x: 0.85 m to its +x side
}

RESOLUTION = 0.05
ORIGIN = (-0.5, -0.5, 0.0)


def write_artifacts(folder: Path, text: str = ARTIFACTS_YAML) -> Path:
    p = folder / "artifacts.yaml"
    p.write_text(text, encoding="utf-8")
    return p


def write_occupancy(folder: Path, image: str = "room.pgm", *, write_image: bool = True) -> Path:
    """A 6 m x 5 m room (120 x 100 px at 0.05 m/px): walls, free floor, an unknown corner."""
    from PIL import Image

    h, w = 100, 120
    px = np.full((h, w), 254, dtype=np.uint8)  # free
    px[:3, :] = px[-3:, :] = 0
    px[:, :3] = px[:, -3:] = 0
    px[3:30, 80:117] = 205  # unknown (upper right)
    px[60:64, 20:70] = 0  # an inner wall
    if write_image:
        Image.fromarray(px, mode="L").save(folder / image)
    y = folder / "room.yaml"
    y.write_text(
        f"image: {image}\nresolution: {RESOLUTION}\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        encoding="utf-8",
    )
    return y
