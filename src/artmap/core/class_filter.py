"""Runtime class filter (Section III-A.1): which classes are mapped can change while running."""

from __future__ import annotations

import threading
from collections.abc import Iterable, Sequence
from typing import TypeVar

T = TypeVar("T")


class ClassFilter:
    """A thread-safe set of wanted class names; ``None`` means every class.

    Segmenters use it to drop unwanted classes before mask decoding, the mapper
    to drop them before 3D estimation. Changing it from another thread (a ROS
    service, the UI) is safe: readers take an atomic snapshot.
    """

    def __init__(self, classes: Iterable[str] | None = None) -> None:
        self._lock = threading.Lock()
        self._classes: frozenset[str] | None = None if classes is None else frozenset(classes)

    @property
    def classes(self) -> frozenset[str] | None:
        """The wanted classes, or None for all."""
        return self._classes

    def set(self, classes: Iterable[str] | None) -> None:
        """Replace the wanted classes (None: accept all)."""
        new = None if classes is None else frozenset(classes)
        with self._lock:
            self._classes = new

    def accepts(self, class_name: str) -> bool:
        """Whether ``class_name`` is wanted."""
        classes = self._classes  # one atomic read: a concurrent set() is never half seen
        return classes is None or class_name in classes

    def apply(self, items: Sequence[T], key: str = "class_name") -> list[T]:
        """Keep the items whose ``key`` attribute is a wanted class."""
        classes = self._classes
        if classes is None:
            return list(items)
        return [it for it in items if getattr(it, key) in classes]
