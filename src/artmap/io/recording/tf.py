"""A small TF buffer: static and time-stamped transforms, looked up with interpolation.

Like tf2: every child frame has one parent; a lookup walks both frames up to
their common ancestor. Dynamic edges are interpolated in time (linear
translation, quaternion slerp); a time outside an edge's buffered span is
accepted up to ``max_extrapolation_s`` (clamped to the nearest sample), and
refused beyond. Shared by the offline mapper and the live nodes, so both use
the same semantics.
"""

from __future__ import annotations

import bisect
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from artmap.core.geometry import invert_transform
from artmap.io.recording.errors import TfLookupError
from artmap.io.recording.messages import matrix_to_quaternion, quaternion_to_matrix


def slerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (x, y, z, w), shortest arc."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly parallel: lerp + normalise
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(dot, 1.0))
    s = math.sin(theta)
    return (math.sin((1.0 - a) * theta) * q0 + math.sin(a * theta) * q1) / s


@dataclass
class _Edge:
    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)
    translations: list[np.ndarray] = field(default_factory=list)
    quaternions: list[np.ndarray] = field(default_factory=list)
    #: a static edge's transform (shared by every lookup: callers never modify it)
    matrix: np.ndarray | None = None

    def add(self, stamp: int, T: np.ndarray) -> None:
        q = np.array(matrix_to_quaternion(T[:3, :3]))
        t = np.asarray(T[:3, 3], dtype=np.float64).copy()
        if self.static:
            self.stamps, self.translations, self.quaternions = [stamp], [t], [q]
            self.matrix = _matrix(t, q)  # built once: static edges are looked up every frame
            self.matrix.setflags(write=False)
            return
        i = bisect.bisect_left(self.stamps, stamp)
        if i < len(self.stamps) and self.stamps[i] == stamp:
            self.translations[i], self.quaternions[i] = t, q
            return
        self.stamps.insert(i, stamp)
        self.translations.insert(i, t)
        self.quaternions.insert(i, q)

    def at(self, stamp: int, max_extrapolation_ns: int, child: str) -> np.ndarray:
        if self.matrix is not None:
            return self.matrix
        if self.static or len(self.stamps) == 1:
            if not self.static and abs(stamp - self.stamps[0]) > max_extrapolation_ns:
                raise TfLookupError(
                    f"{self.parent} -> {child}: only one transform at {self.stamps[0]} ns, "
                    f"asked for {stamp} ns"
                )
            return _matrix(self.translations[0], self.quaternions[0])
        i = bisect.bisect_left(self.stamps, stamp)
        if i == 0 or i == len(self.stamps):
            k = 0 if i == 0 else len(self.stamps) - 1
            if abs(stamp - self.stamps[k]) > max_extrapolation_ns:
                raise TfLookupError(
                    f"{self.parent} -> {child}: time {stamp} ns is outside the buffered "
                    f"[{self.stamps[0]}, {self.stamps[-1]}] ns"
                )
            return _matrix(self.translations[k], self.quaternions[k])
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        a = (stamp - t0) / (t1 - t0)
        t = (1.0 - a) * self.translations[i - 1] + a * self.translations[i]
        q = slerp(self.quaternions[i - 1], self.quaternions[i], a)
        return _matrix(t, q)

    def prune(self, before: int) -> None:
        if self.static:
            return
        k = max(0, bisect.bisect_left(self.stamps, before) - 1)  # keep one sample before
        if k:
            del self.stamps[:k], self.translations[:k], self.quaternions[:k]


def _matrix(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quaternion_to_matrix(*q)
    T[:3, 3] = t
    return T


class TfBuffer:
    """Transforms between frames over time (thread-safe).

    Args:
        max_extrapolation_s: how far past the first/last sample of a dynamic
            transform a lookup may be (the nearest sample is used) [s].
        cache_s: dynamic samples older than the newest one minus this are
            dropped (None: keep everything, the offline default).
    """

    def __init__(self, max_extrapolation_s: float = 0.0, cache_s: float | None = None) -> None:
        self.max_extrapolation_ns = int(max_extrapolation_s * 1e9)
        self.cache_ns = None if cache_s is None else int(cache_s * 1e9)
        self._edges: dict[str, _Edge] = {}
        self._lock = threading.Lock()
        self._newest = 0

    def set_transform(
        self, parent: str, child: str, stamp: int, T_parent_child: np.ndarray, static: bool = False
    ) -> None:
        """Add one transform ``T_parent_child`` at ``stamp`` [int ns]."""
        if parent == child:
            return
        with self._lock:
            edge = self._edges.get(child)
            if edge is None or edge.parent != parent or edge.static != static:
                edge = self._edges[child] = _Edge(parent, static)
            edge.add(int(stamp), np.asarray(T_parent_child, dtype=np.float64))
            if not static and stamp > self._newest:
                self._newest = int(stamp)
                if self.cache_ns is not None:
                    for e in self._edges.values():
                        e.prune(self._newest - self.cache_ns)

    def add_tf_message(self, msg: object, static: bool = False) -> None:
        """Add every transform of a ``tf2_msgs/TFMessage``."""
        from artmap.io.recording.messages import tf_message_entries

        for parent, child, stamp, T in tf_message_entries(msg):
            self.set_transform(parent, child, stamp, T, static)

    @property
    def frames(self) -> set[str]:
        """Every frame the buffer knows."""
        with self._lock:
            return set(self._edges) | {e.parent for e in self._edges.values()}

    def chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors, up to the root of its tree (for diagnostics)."""
        with self._lock:
            return self._chain(frame)

    def edge(self, child: str) -> tuple[str, bool, list[int]] | None:
        """``(parent, static, sample stamps [int ns])`` of the transform to ``child``, or None."""
        with self._lock:
            e = self._edges.get(child)
            return None if e is None else (e.parent, e.static, list(e.stamps))

    def _chain(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._edges:
            chain.append(self._edges[chain[-1]].parent)
            if len(chain) > 1000:
                raise TfLookupError(f"TF loop at frame {frame!r}")
        return chain

    def _to_ancestor(self, chain: list[str], ancestor: str, stamp: int) -> np.ndarray:
        T = np.eye(4)
        for child in chain:
            if child == ancestor:
                break
            edge = self._edges[child]
            T = edge.at(stamp, self.max_extrapolation_ns, child) @ T
        return T

    def lookup(self, target: str, source: str, stamp: int) -> np.ndarray:
        """``T_target_source`` at ``stamp`` [int ns]; raises :class:`TfLookupError`."""
        if target == source:
            return np.eye(4)
        with self._lock:
            known = set(self._edges) | {e.parent for e in self._edges.values()}
            for f in (target, source):
                if f not in known:
                    raise TfLookupError(f"frame {f!r} is not in the TF tree")
            cs, ct = self._chain(source), self._chain(target)
            common = next((f for f in cs if f in set(ct)), None)
            if common is None:
                raise TfLookupError(f"frames {target!r} and {source!r} are not connected")
            T_a_source = self._to_ancestor(cs, common, stamp)
            T_a_target = self._to_ancestor(ct, common, stamp)
        return invert_transform(T_a_target) @ T_a_source

    def lookup_full(
        self, target: str, target_stamp: int, source: str, source_stamp: int, fixed: str
    ) -> np.ndarray:
        """``T_target(target_stamp)_source(source_stamp)`` through the ``fixed`` frame (tf2's
        advanced lookup): how a point seen by ``source`` at its time appears from ``target``
        at its own time, assuming it is static in ``fixed``."""
        T_fixed_source = self.lookup(fixed, source, source_stamp)
        T_fixed_target = self.lookup(fixed, target, target_stamp)
        return invert_transform(T_fixed_target) @ T_fixed_source

    def can_transform(self, target: str, source: str, stamp: int) -> bool:
        """Whether :meth:`lookup` would succeed."""
        try:
            self.lookup(target, source, stamp)
        except TfLookupError:
            return False
        return True
