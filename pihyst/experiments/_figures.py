"""Plotly figures of results: the one place pihyst builds figures (CLI, saved results, workbench).

The computing modules return data only; :func:`experiment_figure` draws an
:class:`~pihyst.experiments.ExperimentResult`. Plotly is not a dependency of the core install
(``pip install pihyst``): it is imported on first use, and comes with the workbench extra
(``pip install "pihyst[workbench]"``). :func:`plotly_available` tells whether it is installed.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from ..errors import PihystError
from ._chapter_numbers import CHAPTER_TABLE1

__all__ = ["PLOTLY_HINT", "experiment_figure", "plotly_available"]

PLOTLY_HINT = 'Plotly is not installed; install it with: python -m pip install "pihyst[workbench]"'


def plotly_available() -> bool:
    """Whether Plotly can be imported (without importing it)."""
    return importlib.util.find_spec("plotly") is not None


def _graph_objects():
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise PihystError(f"drawing a result figure needs Plotly. {PLOTLY_HINT}") from None
    return go

_COLOURS = {
    "no-model": "#7f7f7f",
    "rate-independent": "#1f77b4",
    "rate-dependent": "#d62728",
    # the delay-aware controllers: the same hue, darker
    "rate-independent + delay": "#0b3d66",
    "rate-dependent + delay": "#7a1213",
}


def experiment_figure(result):
    """The main result of an experiment as a Plotly figure.

    Identification: the measured and identified loop (chapter Fig. 10); rate identification:
    the slopes against rate with their lines (Fig. 11, eq. 17); tracking over several
    frequencies: rmse against frequency (Table 1, beside the chapter's); otherwise the
    desired trajectory and each controller's tracking error.

    Parameters
    ----------
    result : ExperimentResult

    Returns
    -------
    plotly.graph_objects.Figure

    Raises
    ------
    PihystError
        Plotly is not installed (it comes with ``pihyst[workbench]``).
    """
    go = _graph_objects()

    spec = result.spec
    fig = go.Figure()
    if spec.kind == "identification":
        tr = result.traces["identification"]
        fig.add_scatter(x=tr["x_um"], y=tr["measured"], mode="lines", name="measured")
        fig.add_scatter(x=tr["x_um"], y=tr["fitted"], mode="lines", name="model", line={"dash": "dash"})
        fig.update_layout(
            title=f"{spec.name}: measured and identified loop (chapter Fig. 10)",
            xaxis_title="input x = volts * nominal gain (um)",
            yaxis_title="displacement (um)",
        )
    elif spec.kind == "rate-identification":
        info = result.info["rate_identification"]
        rates = np.asarray(info["rates"])
        slopes = np.asarray(info["slopes_per_rate"])
        line_v = np.linspace(0.0, rates.max(), 50)
        for j in range(slopes.shape[1]):
            colour = f"hsl({int(300 * j / max(1, slopes.shape[1] - 1))},70%,45%)"
            fig.add_scatter(
                x=rates,
                y=slopes[:, j],
                mode="markers",
                name=f"W_h{j}",
                marker={"color": colour},
                legendgroup=str(j),
            )
            fig.add_scatter(
                x=line_v,
                y=info["intercepts"][j] + info["coefficients"][j] * line_v,
                mode="lines",
                line={"color": colour},
                showlegend=False,
                legendgroup=str(j),
                hovertext=f"R^2 = {info['r_squared'][j]:.3f}",
            )
        fig.update_layout(
            title=f"{spec.name}: slopes against rate (chapter Fig. 11)",
            xaxis_title="actuation rate (um/s)",
            yaxis_title="slope W_hi",
        )
    elif "frequency_hz" in result.table and len(spec.signals) > 1:
        for (ctrl, prot), g in result.table.groupby(["controller", "protocol"], sort=False):
            fig.add_scatter(
                x=g["frequency_hz"],
                y=g["rmse_um"],
                name=f"{ctrl} ({prot})",
                mode="lines+markers",
                error_y={"type": "data", "array": g["rmse_um_std"]},
                line={"color": _COLOURS.get(ctrl), "dash": "solid" if prot == "steady" else "dot"},
            )
        if spec.name == "table1":
            for ctrl, ref in CHAPTER_TABLE1.items():
                fig.add_scatter(
                    x=list(ref),
                    y=[v[0] for v in ref.values()],
                    mode="markers",
                    name=f"{ctrl} (chapter)",
                    marker={"symbol": "x", "color": _COLOURS.get(ctrl)},
                )
        fig.update_layout(
            title=f"{spec.name}: tracking rmse against frequency",
            xaxis_title="frequency (Hz)",
            yaxis_title="rmse (um)",
        )
    else:
        first = True
        for (_, ctrl, prot), tr in result.traces.items():
            if prot != "steady" and "steady" in spec.protocols:
                continue
            if first:
                fig.add_scatter(
                    x=tr["t"], y=tr["desired"], name="desired", mode="lines", line={"color": "black"}
                )
                first = False
            fig.add_scatter(
                x=tr["t"],
                y=tr["measured"] - tr["desired"],
                mode="lines",
                name=f"error, {ctrl}",
                line={"color": _COLOURS.get(ctrl)},
                yaxis="y2",
            )
        fig.update_layout(
            title=f"{spec.name}: desired trajectory and tracking errors",
            xaxis_title="time in scored window (s)",
            yaxis_title="desired (um)",
            yaxis2={"title": "error (um)", "overlaying": "y", "side": "right"},
        )
    return fig
