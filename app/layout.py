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
MAX_PLOT_WIDTH, MIN_PLOT_WIDTH = 1600, 520
#: viser's docks keep about 124 px of the 3D canvas between the panels docked left and right
#: (measured in Chromium: asking for more squeezes both panels, the controls too).
CANVAS_MIN_PX = 128
#: Fonts in presentation mode, times the normal ones (14 px tick labels become 20 px).
PRESENTATION_SCALE = 1.45
#: What the page shows above a figure in the plot panel: the title bar, the panel's tab, the
#: view buttons and the presentation checkbox, and about three lines of the view's note.
ABOVE_FIGURE_PX = 250


#: The view laid out to fit the window whole (its six plots on screen without scrolling): its
#: caption sits under the figure, and its plot panel takes the notifications' room too.
FITS_SCREEN = "Mapping (z-y)"
#: What the page shows above the figure of :data:`FITS_SCREEN` (measured in Chromium): the
#: title bar, the panel's tab, the view buttons and the presentation checkbox; and the room
#: kept under it.
GRID_ABOVE_PX, GRID_BELOW_PX = 200, 8


def plot_width(viewport_px: float, *, wide: bool = False) -> int:
    """Width of the plot panel for a browser viewport ``viewport_px`` wide (at least 1272 px
    keeps the notifications clear of the controls); ``wide``: the window less the control
    panel and the least of the 3D canvas viser keeps between them (notifications then open over
    the controls' left side while they show)."""
    room = viewport_px - CONTROL_WIDTH - (CANVAS_MIN_PX if wide else NOTIFICATIONS_PX)
    return int(min(MAX_PLOT_WIDTH, max(MIN_PLOT_WIDTH, room)))


#: What a window keeps beside the plot panel when the control panel is minimized: its rail
#: and the least of the 3D canvas (measured in Chromium at 1366 and 1920 px: a panel asked
#: wider is shown 163 px short of the window, and a figure laid out for more is squeezed).
MINIMIZED_RESERVE_PX = 163


def presentation_width(viewport_px: float) -> int:
    """Width of the plot panel in presentation mode: the window less the minimized control
    panel's rail and the least of the 3D canvas."""
    return int(max(MIN_PLOT_WIDTH, viewport_px - MINIMIZED_RESERVE_PX))


def grid_height(viewport_height_px: float) -> float:
    """Height (px) of the figure of :data:`FITS_SCREEN` in a window ``viewport_height_px``
    tall: all the window leaves under the panel's header (the same in presentation mode)."""
    return float(max(viewport_height_px - GRID_ABOVE_PX - GRID_BELOW_PX, 200.0))


def figure_height(width_px: float, viewport_height_px: float, *, tall: bool = False,
                  presenting: bool = False) -> float:
    """Height (px) of a figure ``width_px`` wide in a window ``viewport_height_px`` tall: what
    the window leaves below the panel's header, at most ``PLOT_ASPECT`` of the width (a tall
    figure, the teaching grid, may take the whole room) and at least 40 % of the width."""
    room = viewport_height_px - (ABOVE_FIGURE_PX - (90 if presenting else 0))
    if not tall:
        room = min(room, PLOT_ASPECT * width_px)
    return float(max(room, 0.4 * width_px))
