"""Progress reports of long computations: a callback ``progress(fraction, stage)``.

Library functions that take a ``progress`` argument call it with a fraction in ``[0, 1]`` that
never decreases and a short text naming the current stage, ending with ``(1.0, "done")``. The
caller decides how to show it (the CLI draws a tqdm bar on stderr, the workbench a notification).

:class:`Progress` is the helper those functions use: it splits ``[0, 1]`` into stages, keeps the
fraction monotone and ignores a ``None`` callback.

Examples
--------
>>> seen = []
>>> p = Progress(lambda f, s: seen.append((round(f, 2), s)))
>>> with p.stage("scan", 0.5) as sub:
...     sub(0.5)
>>> p.done()
>>> seen
[(0.0, 'scan'), (0.25, 'scan'), (0.5, 'scan'), (1.0, 'done')]
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager

__all__ = ["Callback", "Progress", "tqdm_bar"]

#: ``progress(fraction, stage)``.
Callback = Callable[[float, str], None]


class Progress:
    """Monotone progress over consecutive stages, reported to ``callback`` (which may be None)."""

    __slots__ = ("_callback", "_done", "_last")

    def __init__(self, callback: Callback | None):
        if callback is not None and not callable(callback):
            from .errors import PihystError

            raise PihystError(f"`progress` must be a callable (fraction, stage) or None; got {callback!r}")
        self._callback = callback
        self._done = 0.0
        self._last = -1.0

    @property
    def fraction(self) -> float:
        """The fraction reported last (0 before any report)."""
        return max(self._last, 0.0)

    def report(self, fraction: float, stage: str) -> None:
        """Report ``fraction`` (clipped to [0, 1], never below the last report)."""
        f = min(max(float(fraction), self._last, 0.0), 1.0)
        self._last = f
        if self._callback is not None:
            self._callback(f, stage)

    @contextmanager
    def stage(self, name: str, weight: float):
        """A stage taking the next ``weight`` of the whole; yields ``sub(fraction_of_stage)``."""
        start = self._done
        end = min(start + float(weight), 1.0)
        self.report(start, name)

        def sub(f: float) -> None:
            self.report(start + (end - start) * min(max(float(f), 0.0), 1.0), name)

        try:
            yield sub
        finally:
            self._done = end
            self.report(end, name)

    def done(self) -> None:
        """Report ``(1.0, "done")``."""
        self._done = 1.0
        self.report(1.0, "done")


@contextmanager
def tqdm_bar(description: str, *, file=None, delay: float = 1.0, disable: bool | None = None):
    """A tqdm bar (on stderr) driven by a :data:`Callback`; yields the callback.

    The bar appears only once the work has run for ``delay`` seconds and, with ``disable=None``,
    only when the stream is a terminal (tqdm's own rule), so quick runs and pipes stay clean.
    """
    import sys

    from tqdm import tqdm

    bar = tqdm(total=1000, desc=description, file=file or sys.stderr, delay=delay, disable=disable,
               leave=False, bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}")

    def callback(fraction: float, stage: str) -> None:
        bar.set_description_str(f"{description}: {stage}", refresh=False)
        bar.update(max(0, round(1000 * fraction) - bar.n))

    try:
        yield callback
    finally:
        bar.close()
