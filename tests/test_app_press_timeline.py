"""The press timeline of ``benchmarks/bench_browser.py --profile`` (benchmarks/browser_timeline.py):
events of the page and of the probed server, on one wall clock, read back into steps per press."""

from __future__ import annotations

import json

from benchmarks import browser_timeline as tl


def _press(k0_ms: float, fig_ms: float) -> tuple[list, list]:
    """One press at ``k0_ms``: the page's events and the server's (seconds), the figure's batch
    ``fig_ms`` after the keydown."""
    page = [{"ev": "keydown", "t": k0_ms}, {"ev": "post", "t": k0_ms + 1, "kind": "GuiUpdateMessage"},
            {"ev": "batch", "t": k0_ms + 12, "kinds": ["GuiUpdateMessage:_markdown"], "fig": 0},
            {"ev": "batch", "t": k0_ms + fig_ms, "fig": 4000,
             "kinds": ["GuiUpdateMessage:_markdown", "GuiUpdateMessage:_plotly_json_str"]},
            {"ev": "react0", "t": k0_ms + fig_ms + 3}, {"ev": "react1", "t": k0_ms + fig_ms + 50},
            {"ev": "drawn", "t": k0_ms + fig_ms + 60}, {"ev": "longtask", "t": k0_ms + fig_ms, "dur": 55.0}]
    s = k0_ms / 1e3
    server = [["recv", s + 0.003, None], ["touch", s + 0.004, None], ["send", s + 0.008, 300],
              ["draw0", s + 0.005, "Loop"], ["pay0", s + 0.009, None], ["pay1", s + 0.014, 17000],
              ["msg", s + 0.0145, "GuiUpdateMessage:_plotly_json_str"],
              ["msg", s + 0.0145, "GuiUpdateMessage:_markdown"], ["draw1", s + 0.015, "Loop"],
              ["send", s + 0.020, 4500]]
    return page, server


def test_each_step_is_read_after_its_keydown_and_the_figure_frame_after_the_draw():
    page, server = [], []
    for k, fig in enumerate((30.0, 40.0, 50.0)):
        p, s = _press(1_000_000.0 + 1000.0 * k, fig)
        page += p
        server += s
    steps, kinds, other, examples = tl.press_timeline(page, server)
    assert steps["post"] == 1.0 and abs(steps["recv"] - 3.0) < 1e-3
    assert abs(steps["send_fig"] - 20.0) < 1e-3  # not the earlier frame sent before the draw ended
    assert steps["batch_fig"] == 40.0  # the median press, the batch that carries the figure
    assert steps["react1"] == 90.0 and steps["drawn"] == 100.0
    assert kinds == {"GuiUpdateMessage:_plotly_json_str": 1.0, "GuiUpdateMessage:_markdown": 1.0}
    assert other["batches"] == 2 and other["messages"] == 3 and other["frames sent"] == 2
    assert other["bytes sent"] == 4800 and other["long tasks (ms)"] == 55.0
    assert examples[0] == "30+55"


def test_the_server_events_are_read_from_its_output_even_when_two_lines_share_one():
    a = "PRESS-PROBE " + json.dumps(["recv", 1.5, None])
    b = "PRESS-PROBE " + json.dumps(["send", 1.6, 42])
    lines = ["(viser) something else\n", a + b + "\n", "PRESS-PROBE [broken\n", a + "\n"]
    assert tl.server_events(lines) == [["recv", 1.5, None], ["send", 1.6, 42], ["recv", 1.5, None]]
