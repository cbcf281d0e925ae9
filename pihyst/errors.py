"""Every exception pihyst raises, in one place.

Every error a user can cause is a :class:`PihystError`, which is also a
:class:`ValueError`, and its message says what was wrong and how to fix it. A cancelled
experiment is not an error in its input: :class:`ExperimentCancelled` derives from
:class:`PihystException` only, so ``except ValueError`` never swallows a cancel.
"""

from __future__ import annotations


class PihystException(Exception):
    """Root of every exception pihyst raises on purpose."""


class PihystError(PihystException, ValueError):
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


class ActuatorError(PihystError):
    """The actuator's parameters or its command signal are not usable."""


class ControllerError(PihystError):
    """A controller cannot be built or cannot command this trajectory."""


class ExperimentError(PihystError):
    """An experiment specification is invalid, or an experiment cannot run."""


class InputError(PihystError):
    """A value sent by a user interface (a workbench widget) outside what it accepts."""


class ExperimentCancelled(PihystException):
    """The experiment was cancelled before it finished; nothing was saved."""
