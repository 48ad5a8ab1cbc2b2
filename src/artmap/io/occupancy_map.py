"""Writing occupancy maps in the ROS ``map_server`` format: a YAML file and a PGM image.

The same files ``map_saver`` writes (binary PGM, trinary: free 254, occupied 0, unknown
205; YAML with ``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
``free_thresh``), so ``map_server``, Nav2 and ``artmap ui --map`` read them. Reading is
:func:`artmap.ui.occupancy.load_occupancy`.
"""

from __future__ import annotations

from pathlib import Path

from artmap.core.occupancy import FREE_THRESH, OCCUPIED_THRESH, OccupancyMap
from artmap.io.atomic import atomic_write_bytes, atomic_write_text


def pgm_bytes(grid: OccupancyMap) -> bytes:
    """The binary (P5) PGM of ``grid``'s map_saver image."""
    pixels = grid.image()
    header = f"P5\n# CREATOR: artmap {grid.resolution:.3f} m/pix\n{grid.width} {grid.height}\n255\n"
    return header.encode("ascii") + pixels.tobytes()


def occupancy_yaml(grid: OccupancyMap, image: str) -> str:
    """The map_server YAML text for ``grid`` stored in the image file ``image``."""
    x, y, yaw = (round(v, 9) for v in grid.origin)
    return (
        f"image: {image}\n"
        f"resolution: {grid.resolution!r}\n"
        f"origin: [{x!r}, {y!r}, {yaw!r}]\n"
        "negate: 0\n"
        f"occupied_thresh: {OCCUPIED_THRESH}\n"
        f"free_thresh: {FREE_THRESH}\n"
    )


def save_occupancy(grid: OccupancyMap, path: str | Path) -> Path:
    """Write ``grid`` as ``path`` (the YAML) and the PGM beside it (same stem, ``.pgm``).

    Both files are written atomically, the image first, so the YAML never names a
    missing or partial image.

    Returns:
        The YAML path.
    """
    yaml_path = Path(path)
    image = yaml_path.with_suffix(".pgm")
    atomic_write_bytes(image, pgm_bytes(grid))
    return atomic_write_text(yaml_path, occupancy_yaml(grid, image.name))
