"""Exceptions raised by pihyst.

Every error a user can cause is a :class:`PihystError`, which is also a
:class:`ValueError`, and its message says what was wrong and how to fix it.
"""

from __future__ import annotations


class PihystError(ValueError):
    """Base class of every error pihyst raises for bad input or bad parameters."""


class ModelValidationError(PihystError):
    """A model's parameters are inconsistent (lengths, ordering, non-finite numbers)."""


class IllConditionedError(PihystError):
    """The analytic inverse (chapter eq. 13) is not a true inverse for this model.

    Raised when a cumulative slope of the play part or of the saturation part is
    zero or negative. ``slopes`` holds the offending cumulative slopes and
    ``indices`` their positions.
    """

    def __init__(self, message: str, *, part: str = "play", indices=(), slopes=()):
        super().__init__(message)
        self.part = part
        self.indices = tuple(int(i) for i in indices)
        self.slopes = tuple(float(s) for s in slopes)


class ModelFileError(PihystError):
    """A model file is malformed, of another format, or of an unknown version."""


class DataError(PihystError):
    """Measured data cannot be used as given (missing columns, NaNs, too short)."""
