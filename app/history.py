"""Undo and redo of a tab's model: a bounded history of parameter states.

An entry is a JSON-like snapshot (the model document, the mapping constant and the model's
origin). :meth:`History.commit` records the state after every change; consecutive changes of
one widget within :attr:`History.coalesce_s` seconds (a slider drag) make one step.
"""

from __future__ import annotations

import copy
import time
from collections import deque
from typing import Any


class History:
    """Undo and redo stacks over snapshots, at most ``limit`` undo steps.

    Parameters
    ----------
    current : the state to start from.
    limit : undo steps kept (the oldest are dropped).
    coalesce_s : changes of the same key closer than this make one step.
    """

    def __init__(self, current: Any, *, limit: int = 100, coalesce_s: float = 2.0):
        self.current = copy.deepcopy(current)
        self.undo_stack: deque = deque(maxlen=limit)
        self.redo_stack: list = []
        self.coalesce_s = coalesce_s
        self._key: Any = None
        self._t = -float("inf")

    def reset(self, current: Any) -> None:
        """Start over from ``current`` (a session was loaded): nothing to undo or redo."""
        self.current = copy.deepcopy(current)
        self.undo_stack.clear()
        self.redo_stack.clear()
        self._key = None

    def commit(self, state: Any, *, key: Any = None, now: float | None = None) -> bool:
        """Record ``state`` as the newest; False when it equals the current one."""
        if state == self.current:
            return False
        now = time.monotonic() if now is None else now
        same_gesture = key is not None and key == self._key and now - self._t < self.coalesce_s
        if not same_gesture:
            self.undo_stack.append(self.current)
        self.current = copy.deepcopy(state)
        self.redo_stack.clear()
        self._key, self._t = key, now
        return True

    def undo(self) -> Any | None:
        """The state before the current one (None when there is nothing to undo)."""
        if not self.undo_stack:
            return None
        self.redo_stack.append(self.current)
        self.current = self.undo_stack.pop()
        self._key = None
        return copy.deepcopy(self.current)

    def redo(self) -> Any | None:
        """The state undone last (None when there is nothing to redo)."""
        if not self.redo_stack:
            return None
        self.undo_stack.append(self.current)
        self.current = self.redo_stack.pop()
        self._key = None
        return copy.deepcopy(self.current)

    @property
    def can_undo(self) -> bool:
        return bool(self.undo_stack)

    @property
    def can_redo(self) -> bool:
        return bool(self.redo_stack)
