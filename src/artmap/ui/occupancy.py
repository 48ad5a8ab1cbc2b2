"""Occupancy maps in the ROS ``map_server`` format (a YAML file + a PGM/PNG image).

The YAML names ``image`` (relative to the YAML's folder), ``resolution``
[m/pixel], ``origin`` ``[x, y, yaw]`` (the pose of the lower-left pixel in the
map frame) and optionally ``negate``, ``occupied_thresh``, ``free_thresh`` and
``mode`` (``trinary`` default, ``scale``, ``raw``), as map_server reads them.
:func:`load_occupancy` turns it into a PNG for the browser with Rviz's look:
occupied black, free white, unknown grey.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from artmap.errors import MapFormatError, require

_MODES = ("trinary", "scale", "raw")
FREE, OCCUPIED, UNKNOWN = 254, 0, 205


class OccupancyMapError(MapFormatError):
    """An occupancy map (map_server YAML + image) that cannot be used."""


@dataclass(frozen=True, slots=True)
class OccupancyGrid:
    """A rendered occupancy map: ``png`` bytes of ``width`` x ``height`` pixels."""

    width: int
    height: int
    resolution: float
    origin: tuple[float, float, float]
    png: bytes
    source: str

    def info(self) -> dict[str, Any]:
        return {"width": self.width, "height": self.height, "resolution": self.resolution,
                "origin": list(self.origin), "source": self.source}  # fmt: skip


def _number(data: dict, key: str, source: str, default: float | None = None) -> float:
    value = data.get(key, default)
    if value is None:
        raise OccupancyMapError(f"{source}: missing {key!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise OccupancyMapError(f"{source}: {key} must be a finite number, got {value!r}")
    return float(value)


def load_occupancy(path: str | Path) -> OccupancyGrid:
    """Read a map_server YAML and its image; raises :class:`OccupancyMapError` naming the problem."""
    from artmap.io.yamlfile import read_yaml_file

    p = Path(path).expanduser()
    source = str(p)
    data = read_yaml_file(p, OccupancyMapError, "occupancy map")
    if not isinstance(data, dict):
        raise OccupancyMapError(f"{source}: expected a map_server YAML mapping")
    image = data.get("image")
    if not isinstance(image, str) or not image:
        raise OccupancyMapError(f"{source}: missing 'image' (the PGM/PNG file name)")
    resolution = _number(data, "resolution", source)
    if resolution <= 0:
        raise OccupancyMapError(f"{source}: resolution must be > 0 m/pixel, got {resolution}")
    origin = data.get("origin")
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in origin)
    ):
        raise OccupancyMapError(f"{source}: origin must be [x, y, yaw], got {origin!r}")
    occ = _number(data, "occupied_thresh", source, 0.65)
    free = _number(data, "free_thresh", source, 0.196)
    if not 0 <= free < occ <= 1:
        raise OccupancyMapError(
            f"{source}: need 0 <= free_thresh < occupied_thresh <= 1, got {free}, {occ}"
        )
    negate = data.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise OccupancyMapError(f"{source}: negate must be 0 or 1, got {negate!r}")
    mode = data.get("mode", "trinary")
    if mode not in _MODES:
        raise OccupancyMapError(f"{source}: mode must be one of {_MODES}, got {mode!r}")
    image_path = Path(image) if Path(image).is_absolute() else p.parent / image
    if not image_path.is_file():
        raise OccupancyMapError(f"{source}: image {image!r} not found (looked for {image_path})")
    Image = require("PIL.Image", "ui")
    try:
        with Image.open(image_path) as im:  # type: ignore[attr-defined]
            im.load()
            pixels = _render(im, occ, free, bool(negate), mode)
    except OccupancyMapError:
        raise
    except Exception as exc:
        raise OccupancyMapError(f"{source}: cannot read image {image_path}: {exc}") from None
    h, w = pixels.shape
    buf = io.BytesIO()
    Image.fromarray(pixels, mode="L").save(buf, format="PNG")  # type: ignore[attr-defined]
    ox, oy, oyaw = (float(v) for v in origin)
    return OccupancyGrid(w, h, resolution, (ox, oy, oyaw), buf.getvalue(), source)


def _render(im: Any, occ: float, free: float, negate: bool, mode: str) -> np.ndarray:
    """Grey pixels (Rviz colours) from the image, as map_server interprets it."""
    rgba = np.asarray(im.convert("RGBA"), dtype=np.float64)
    if im.mode in ("L", "P", "1", "I", "I;16", "F"):
        gray = np.asarray(im.convert("L"), dtype=np.float64)
    else:
        gray = rgba[..., :3].mean(axis=2)
    alpha = rgba[..., 3]
    if mode == "raw":
        return np.clip(gray, 0, 255).astype(np.uint8)
    p = gray / 255.0 if negate else (255.0 - gray) / 255.0
    out = np.full(gray.shape, UNKNOWN, dtype=np.uint8)
    out[p > occ] = OCCUPIED
    out[p < free] = FREE
    if mode == "scale":
        mid = (p >= free) & (p <= occ)
        ratio = (p[mid] - free) / (occ - free)
        out[mid] = (FREE - ratio * (FREE - OCCUPIED)).astype(np.uint8)
    out[alpha == 0] = UNKNOWN
    return out
