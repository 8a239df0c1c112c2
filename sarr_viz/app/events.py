"""Callback lists: how a session tells its listeners (the panel, tests) what changed.

The session never imports the GUI: the GUI subscribes to the session's signals, as
viser's handles keep callback lists (``handle.on_update(cb)``).  A failing listener is
reported and skipped, so one broken panel cannot stop the session.
"""

from __future__ import annotations

import threading
import traceback
from typing import Callable, Generic, TypeVar

__all__ = ["Signal"]

T = TypeVar("T")


class Signal(Generic[T]):
    """A list of callbacks taking one value; :meth:`emit` calls each in order.

    Example::

        changed: Signal[str] = Signal("changed")
        changed.connect(lambda what: print("changed:", what))
        changed.emit("colours")
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._callbacks: list[Callable[[T], None]] = []
        self._lock = threading.Lock()

    def connect(self, callback: Callable[[T], None]) -> Callable[[T], None]:
        """Add a listener (also usable as a decorator); returns it."""
        with self._lock:
            self._callbacks.append(callback)
        return callback

    def disconnect(self, callback: Callable[[T], None]) -> None:
        with self._lock:
            if callback in self._callbacks:
                self._callbacks.remove(callback)

    def emit(self, value: T) -> None:
        with self._lock:
            callbacks = list(self._callbacks)
        for cb in callbacks:
            try:
                cb(value)
            except Exception:  # a broken listener must not take the session down
                traceback.print_exc()

    def __len__(self) -> int:
        return len(self._callbacks)
