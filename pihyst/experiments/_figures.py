"""Plotly figures of results: the one place pihyst builds figures (CLI, saved results, workbench).

The computing modules return data only; :func:`experiment_figure` draws an
:class:`~pihyst.experiments.ExperimentResult`, :func:`tracking_figure` the trajectories and
errors of tracking runs (:func:`tracking_figure_dict`: the same as Plotly's plain figure dict,
no Plotly needed). Texts are put in as given: a caller that shows outside strings (names from a
saved session) escapes them first. Plotly is not a dependency of the core install
(``pip install pihyst``): it is imported on first use, and comes with the workbench extra
(``pip install "pihyst[workbench]"``). :func:`plotly_available` tells whether it is installed.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from ..errors import PihystError
from ._chapter_numbers import CHAPTER_TABLE1

__all__ = ["PLOTLY_HINT", "TRACKING_COLOURS", "experiment_figure", "plotly_available", "tracking_figure",
           "tracking_figure_dict"]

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


#: Line colours of the controllers of :func:`tracking_figure`, in the order of their names.
TRACKING_COLOURS = ("#d9730d", "#2e7d32", "#7b1fa2", "#c62828", "#00838f", "#6d4c41", "#ad1457",
                    "#827717", "#37474f", "#1f5fa8")


def _lines(x, y, name: str, colour: str, width: float, **kw) -> dict:
    return dict(type="scatter", x=np.asarray(x, dtype=float), y=np.asarray(y, dtype=float), name=name,
                mode="lines", line=dict(color=colour, width=width), **kw)


def tracking_figure_dict(traces, *, title: str) -> dict:
    """Desired and measured trajectories (top) and the tracking errors ``measured - desired``
    (bottom) of tracking runs on one desired trajectory, one colour per controller, as Plotly's
    figure dict ``{"data": [...], "layout": {...}}`` (no Plotly needed; :func:`tracking_figure`
    makes the figure).

    Parameters
    ----------
    traces : mapping of str to mapping
        Per controller name, its run's ``t`` (s, from the start of the scored window),
        ``desired`` and ``measured`` (um) arrays (the runner's traces of one signal and
        protocol, :attr:`ExperimentResult.traces`); the desired trajectory is drawn once,
        from the first name in sorted order.
    title : str

    Returns
    -------
    dict
        Traces: ``desired``, then per controller (sorted by name) its measured trajectory and
        its error (axes ``x2``/``y2``).
    """
    layout = dict(
        title=dict(text=title),
        xaxis=dict(title=dict(text=""), anchor="y", matches="x2", showticklabels=False),
        yaxis=dict(title=dict(text="displacement (um)"), domain=[0.4, 1.0]),
        xaxis2=dict(title=dict(text="time in the scored window (s)"), anchor="y2"),
        yaxis2=dict(title=dict(text="error (um)"), domain=[0.0, 0.32]),
    )
    data = []
    for k, (name, tr) in enumerate(sorted(traces.items())):
        t = np.asarray(tr["t"], dtype=float)
        desired = np.asarray(tr["desired"], dtype=float)
        measured = np.asarray(tr["measured"], dtype=float)
        if k == 0:
            data.append(_lines(t, desired, "desired", "#222", 2.5))
        colour = TRACKING_COLOURS[k % len(TRACKING_COLOURS)]
        data.append(_lines(t, measured, name, colour, 1.2, legendgroup=name))
        data.append(_lines(t, measured - desired, name, colour, 1.0, xaxis="x2", yaxis="y2",
                           legendgroup=name, showlegend=False))
    return {"data": data, "layout": layout}


def tracking_figure(traces, *, title: str):
    """:func:`tracking_figure_dict` as a Plotly figure.

    Returns
    -------
    plotly.graph_objects.Figure

    Raises
    ------
    PihystError
        Plotly is not installed (:data:`PLOTLY_HINT`).
    """
    return _graph_objects().Figure(tracking_figure_dict(traces, title=title))
