"""The workbench's own errors.

:class:`SessionError` is a workbench notion (a session file, a session name, the sessions
folder): pihyst itself has no sessions. It is a :class:`pihyst.PihystError` (and so a
:class:`ValueError`), so a callback that catches pihyst's errors catches it too.
"""

from __future__ import annotations

from pihyst.errors import PihystError

__all__ = ["SessionError"]


class SessionError(PihystError):
    """A workbench session file or name that cannot be used; the message says what to fix."""
