"""Writing occupancy maps in the ROS ``map_server`` format: a YAML file and a PGM image.

The same files ``map_saver`` writes (binary PGM, trinary: free 254, occupied 0, unknown
205; YAML with ``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
``free_thresh``), so ``map_server``, Nav2 and ``artmap ui --map`` read them. Reading is
:func:`read_occupancy` (the grid, for the mapper's static map) and
:func:`artmap.ui.occupancy.load_occupancy` (a picture for the browser).
"""

from __future__ import annotations

from pathlib import Path

from artmap.core.occupancy import FREE_THRESH, OCCUPIED_THRESH, OccupancyMap
from artmap.errors import ArtmapError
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


def _sha256(meta: dict[str, object], image: bytes) -> str:
    """The identity hash: SHA-256 of a fixed tag, the geometry metadata as canonical JSON
    (sorted keys, floats) and the image file's bytes."""
    import hashlib
    import json

    h = hashlib.sha256(b"artmap occupancy map 1\n")
    h.update(json.dumps(meta, sort_keys=True).encode("ascii") + b"\n")
    h.update(image)
    return h.hexdigest()


def _meta(resolution: float, origin: object, negate: object, occ: float, free: float) -> dict:
    x, y, yaw = (float(v) for v in origin)  # type: ignore[attr-defined]
    return {
        "resolution": float(resolution),
        "origin": [x, y, yaw],
        "negate": int(bool(negate)),
        "occupied_thresh": float(occ),
        "free_thresh": float(free),
    }


def grid_sha256(grid: OccupancyMap) -> str:
    """:func:`occupancy_sha256` of the files :func:`save_occupancy` writes for ``grid``,
    without writing them."""
    x, y, yaw = (round(v, 9) for v in grid.origin)
    meta = _meta(grid.resolution, (x, y, yaw), 0, OCCUPIED_THRESH, FREE_THRESH)
    return _sha256(meta, pgm_bytes(grid))


def occupancy_sha256(path: str | Path) -> str:
    """The hex SHA-256 identifying a map_server map: its image file's bytes and the YAML's
    geometry (``resolution``, ``origin``, ``negate``, ``occupied_thresh``, ``free_thresh``;
    not the image's file name, so a renamed copy keeps its identity).

    Raises:
        MapFormatError: the YAML or its image cannot be read (one line naming the file).
    """
    from artmap.errors import MapFormatError
    from artmap.io.yamlfile import read_yaml_file

    p = Path(path).expanduser()
    data = read_yaml_file(p, MapFormatError, "occupancy map")
    image = data.get("image") if isinstance(data, dict) else None
    if not isinstance(image, str) or not image:
        raise MapFormatError(f"{p}: not a map_server YAML (no 'image')")
    image_path = Path(image) if Path(image).is_absolute() else p.parent / image
    try:
        pixels = image_path.read_bytes()
        meta = _meta(
            data["resolution"], data["origin"], data.get("negate", 0),
            data.get("occupied_thresh", OCCUPIED_THRESH), data.get("free_thresh", FREE_THRESH),
        )  # fmt: skip
    except OSError as exc:
        raise MapFormatError(f"{p}: cannot read image {image_path}: {exc.strerror}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise MapFormatError(f"{p}: bad map_server geometry ({exc!r})") from None
    return _sha256(meta, pixels)


def read_occupancy(path: str | Path) -> OccupancyMap:
    """A map_server map (YAML + PGM/PNG image) as an :class:`OccupancyMap` in frame ``map``.

    map_server's reading (trinary mode): a pixel's occupancy is ``p = (255 - v) / 255``
    (``v / 255`` with ``negate: 1``); ``p > occupied_thresh`` is occupied (100), ``p <
    free_thresh`` free (0), the rest unknown (-1). The image's top row is the highest y.

    Raises:
        MapFormatError: the YAML or its image cannot be read or is not a map (one line
            naming the file and the problem).
    """
    import numpy as np

    from artmap.errors import MapFormatError, require
    from artmap.io.yamlfile import read_yaml_file

    p = Path(path).expanduser()
    data = read_yaml_file(p, MapFormatError, "occupancy map")
    image = data.get("image") if isinstance(data, dict) else None
    if not isinstance(image, str) or not image:
        raise MapFormatError(f"{p}: not a map_server YAML (no 'image')")
    if data.get("mode", "trinary") != "trinary":
        raise MapFormatError(f"{p}: mode {data.get('mode')!r}: only trinary maps are read")
    try:
        res = float(data["resolution"])
        ox, oy, oyaw = (float(v) for v in data["origin"])
        occ = float(data.get("occupied_thresh", OCCUPIED_THRESH))
        free = float(data.get("free_thresh", FREE_THRESH))
        negate = bool(data.get("negate", 0))
    except (KeyError, TypeError, ValueError) as exc:
        raise MapFormatError(f"{p}: bad map_server geometry ({exc!r})") from None
    image_path = Path(image) if Path(image).is_absolute() else p.parent / image
    Image = require("PIL.Image", "bags")
    try:
        with Image.open(image_path) as im:  # type: ignore[attr-defined]
            gray = np.asarray(im.convert("L"), dtype=np.float64)
    except OSError as exc:
        raise MapFormatError(f"{p}: cannot read image {image_path}: {exc}") from None
    occupancy = gray / 255.0 if negate else (255.0 - gray) / 255.0
    cells = np.full(gray.shape, -1, dtype=np.int8)
    cells[occupancy > occ] = 100
    cells[occupancy < free] = 0
    try:
        return OccupancyMap(cells[::-1].copy(), res, (ox, oy, oyaw))
    except ArtmapError as exc:
        raise MapFormatError(f"{p}: {exc}") from None
