"""The types the tab's state, its worker, the views and the plot panel share.

:class:`Snapshot` is what a view reads; :class:`View` a figure of the plot panel and the
function that computes it; :class:`ViewDrawer` what the worker needs of the plot panel. They
live here so that :mod:`app.state` does not import :mod:`app.views` and :mod:`app.worker`
does not import a panel.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from .layout import PLOT_ASPECT


@dataclass(frozen=True, eq=False)
class Snapshot:
    """What the views read: the current model and the session's settings (read-only)."""

    model: Any
    excitation: dict
    actuator: dict
    mapping_c: float
    data: dict | None = None
    fit: dict | None = None
    arrays: dict = field(default_factory=dict)
    rate_fit: dict | None = None
    tracking: dict | None = None
    live: dict | None = None
    #: The validation record (a ``pihyst.identification.Record``) of the *Data and fit* folder, or
    #: None; kept in the tab, not in the session.
    validation: Any = None

    @property
    def units(self) -> tuple[str, str]:
        return self.model.input_unit, self.model.output_unit

    @property
    def data_units(self) -> tuple[str, str]:
        """The loaded data's units (as given on upload), else the model's."""
        if not self.data:
            return self.units
        return self.data.get("input_unit", "um"), self.data.get("output_unit", "um")


def state_key(doc: dict, keys: tuple[str, ...]) -> str:
    """A string that changes exactly when one of ``doc``'s ``keys`` does."""
    return json.dumps([doc.get(k) for k in keys], sort_keys=True, default=str)


@dataclass
class View:
    """A figure in the plot panel and the function that computes it."""

    name: str
    compute: Callable[[Snapshot], tuple[Any, str]]
    keys: tuple[str, ...]
    group: str = ""
    plot: Any = None
    note: Any = None
    box: Any = None
    aspect: float = PLOT_ASPECT
    last_key: str | None = None

    def __post_init__(self) -> None:
        self.group = self.group or self.name  # the view button that shows it


class ViewDrawer(Protocol):
    """What the worker (:mod:`app.worker`) needs of the plot panel (:mod:`app.panels.plots`)."""

    def shown_views(self) -> list[View]:
        """The views to keep up to date."""
        ...

    def draw(self, v: View, snap: Snapshot) -> None:
        """Compute view ``v`` from ``snap`` and show it."""
        ...

    def draw_stack(self, snap: Snapshot) -> None:
        """Draw the 3D rate stack when its inputs changed."""
        ...
