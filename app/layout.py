"""Sizes of the workbench's page that several parts share: the plot panel's and the control panel's.

viser 1.1.1 sizes a Plotly element as height = width * aspect (its docstring says width /
height); :data:`PLOT_ASPECT` gives a 600 px tall figure in the 900 px plot panel.
"""

from __future__ import annotations

PLOT_ASPECT = 0.68
TALL_ASPECT = 1.15
CONTROL_WIDTH = 400
# viser opens notifications (20em = 320 px wide) 1em right of the panel docked left: the plot
# panel leaves room for them left of the control panel docked right, so they never cover it.
NOTIFICATIONS_PX = 320 + 2 * 16
MAX_PLOT_WIDTH, MIN_PLOT_WIDTH = 900, 520


def plot_width(viewport_px: float) -> int:
    """Width of the plot panel for a browser viewport ``viewport_px`` wide (at least 1272 px
    keeps the notifications clear of the controls)."""
    room = viewport_px - CONTROL_WIDTH - NOTIFICATIONS_PX
    return int(min(MAX_PLOT_WIDTH, max(MIN_PLOT_WIDTH, room)))
