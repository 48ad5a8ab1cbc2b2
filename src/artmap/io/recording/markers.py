"""Artifacts as ``visualization_msgs/MarkerArray`` content (spheres of the radius, labels).

The markers are plain values (:class:`MarkerSpec`, :func:`marker_values`), so
the MCAP/bag writer and the live ROS nodes share one definition.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from artmap.core.types import Artifact

SPHERE, TEXT_VIEW_FACING = 2, 9
ADD, DELETEALL = 0, 3

_PALETTE = [
    (0.90, 0.10, 0.29), (0.24, 0.71, 0.29), (1.00, 0.88, 0.10), (0.00, 0.51, 0.78),
    (0.96, 0.51, 0.19), (0.57, 0.12, 0.71), (0.27, 0.94, 0.94), (0.94, 0.20, 0.90),
    (0.82, 0.96, 0.24), (0.98, 0.75, 0.83), (0.00, 0.50, 0.50), (0.67, 0.43, 0.16),
]  # fmt: skip


def class_color(class_name: str) -> tuple[float, float, float]:
    """A colour per class, the same in every run (any str: a lone surrogate cannot make it fail)."""
    return _PALETTE[zlib.crc32(class_name.encode("utf-8", "surrogatepass")) % len(_PALETTE)]


@dataclass(frozen=True, slots=True)
class MarkerSpec:
    """One marker: ``type`` SPHERE / TEXT_VIEW_FACING, ``action`` ADD / DELETEALL."""

    ns: str
    id: int
    type: int
    action: int = ADD
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    text: str = ""


def artifact_markers(
    stable: Sequence[Artifact],
    temporary: Sequence[Artifact] = (),
    *,
    text_height: float = 0.25,
    clear: bool = True,
) -> list[MarkerSpec]:
    """Markers for the stable (opaque, labelled) and temporary (faint) artifacts.

    Namespaces: ``stable``, ``stable_labels``, ``temporary``. With ``clear`` the
    list starts with a DELETEALL, so each array replaces the previous one.
    """
    out = [MarkerSpec("", 0, SPHERE, DELETEALL)] if clear else []
    for group, alpha, labelled in ((stable, 0.6, True), (temporary, 0.25, False)):
        ns = "stable" if labelled else "temporary"
        for a in group:
            p = tuple(float(v) for v in np.asarray(a.position).reshape(3))
            d = max(2.0 * float(a.radius), 1e-3)
            r, g, b = class_color(a.class_name)
            out.append(MarkerSpec(ns, int(a.id), SPHERE, ADD, p, (d, d, d), (r, g, b, alpha)))  # type: ignore[arg-type]
            if labelled:
                top = (p[0], p[1], p[2] + float(a.radius) + 0.5 * text_height)
                out.append(
                    MarkerSpec(
                        "stable_labels", int(a.id), TEXT_VIEW_FACING, ADD, top,
                        (text_height, text_height, text_height), (1.0, 1.0, 1.0, 1.0),
                        f"{a.class_name} #{a.id}",
                    )
                )  # fmt: skip
    return out


def marker_values(spec: MarkerSpec, frame_id: str, stamp: int) -> dict[str, Any]:
    """Plain values of a ``visualization_msgs/Marker`` (field names as in ROS 1 and ROS 2)."""
    sec, nsec = divmod(int(stamp), 1_000_000_000)
    x, y, z = spec.position
    return {
        "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame_id},
        "ns": spec.ns,
        "id": spec.id,
        "type": spec.type,
        "action": spec.action,
        "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"w": 1.0}},
        "scale": dict(zip("xyz", spec.scale, strict=True)),
        "color": dict(zip("rgba", spec.color, strict=True)),
        "text": spec.text,
    }
