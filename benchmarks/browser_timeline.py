"""The press and page-open timelines of ``benchmarks/bench_browser.py --profile``.

A press is followed from the browser's keydown through the server and back to the frame after
``Plotly.react``; a page open from navigation start to the first figure. The server's side
comes from the workbench started through :data:`PROBE_SERVER` (the harness's patches, printed
as lines of its output; the shipped server is unchanged), the page's side from
:data:`TIMELINE_JS` (hooks on viser's websocket worker, installed before the page's scripts).
Both are read on one wall clock (``time.time()`` on the server, ``performance.timeOrigin +
performance.now()`` in the page; one machine). The websocket itself runs in viser's worker, so
"handed to the worker" and "handed over by the worker" stand for the frames leaving and
arriving in the page; the worker's decoding and its pacing of close batches lie between the
server's send and the page's batch.
"""

from __future__ import annotations

import json

import numpy as np

#: Run instead of ``python -m app`` for the press timeline: the server prints one line per event
#: (``PRESS-PROBE`` and a JSON list ``[event, wall-clock seconds, detail]``) to its output, which
#: the harness reads: a slider message received (viser's dispatch), the state touched (the
#: callback applied it), the view's draw started, its payload (lighten and JSON) started and
#: ended, the draw ended (messages queued), each message serialised for the wire (its type and,
#: for a GUI update, the properties set) and each websocket frame sent (its bytes). Only this
#: harness patches these; the shipped server is unchanged.
PROBE_SERVER = r"""
import json, sys, time
def out(ev, detail=None):
    sys.stdout.write("PRESS-PROBE " + json.dumps([ev, time.time(), detail]) + "\n")
    sys.stdout.flush()
from viser import _messages
from viser.infra import _infra
import websockets.asyncio.server as wss
handle = _infra.WebsockMessageHandler._handle_incoming_message
async def handled(self, client_id, message):
    if isinstance(message, _messages.GuiUpdateMessage):
        out("recv")
    return await handle(self, client_id, message)
_infra.WebsockMessageHandler._handle_incoming_message = handled
serial = _messages.Message.as_serializable_dict
def serialised(self, *a, **k):
    kind = type(self).__name__
    if isinstance(self, _messages.GuiUpdateMessage):
        kind += ":" + ",".join(sorted(self.updates))
    out("msg", kind)
    return serial(self, *a, **k)
_messages.Message.as_serializable_dict = serialised
send = wss.ServerConnection.send
async def sent(self, message, *a, **k):
    r = await send(self, message, *a, **k)
    out("send", len(message))
    return r
wss.ServerConnection.send = sent
from app import state
from app.panels import plots
touch = state.TabState.touch
def touched(self):
    out("touch")
    return touch(self)
state.TabState.touch = touched
draw, payload = plots.PlotsPanel.draw, plots.PlotsPanel._payload
def drawn(self, v, snap):
    out("draw0", v.name)
    r = draw(self, v, snap)
    out("draw1", v.name)
    return r
def paid(self, fig, aspect):
    out("pay0")
    r = payload(self, fig, aspect)
    out("pay1", len(r.json))
    return r
plots.PlotsPanel.draw, plots.PlotsPanel._payload = drawn, paid
from app.__main__ import main
sys.exit(main(sys.argv[1:]))
"""

#: Installed before the page's scripts (press timeline): the page's side of each press in
#: wall-clock ms (``performance.timeOrigin + performance.now()``, the server's clock on this
#: machine): the keydown, the client's message handed to viser's websocket worker, each batch of
#: messages the worker hands back (their types, the figure's JSON length), long tasks.
TIMELINE_JS = """(() => {
    const T = window.__tl = [];
    const now = () => performance.timeOrigin + performance.now();
    const W = window.Worker;
    window.Worker = class extends W {
        constructor(...a) {
            super(...a);
            this.addEventListener('message', (e) => {
                const d = e.data;
                if (!d || d.type !== 'message_batch') return;
                const kinds = d.messages.map(m => m.type === 'GuiUpdateMessage'
                    ? 'GuiUpdateMessage:' + Object.keys(m.updates || {}).sort().join(',') : m.type);
                const fig = d.messages.reduce((s, m) => s + ((m.updates && m.updates._plotly_json_str)
                    ? m.updates._plotly_json_str.length : 0), 0);
                T.push({ev: 'batch', t: now(), kinds, fig});
            });
        }
        postMessage(m, ...r) {
            if (m && m.type === 'send') T.push({ev: 'post', t: now(), kind: m.message && m.message.type});
            return super.postMessage(m, ...r);
        }
    };
    document.addEventListener('keydown', () => T.push({ev: 'keydown', t: now()}), true);
    try {
        new PerformanceObserver(l => { for (const e of l.getEntries())
            T.push({ev: 'longtask', t: performance.timeOrigin + e.startTime, dur: e.duration}); })
            .observe({entryTypes: ['longtask']});
    } catch (e) {}
})();"""

#: The steps of a press, in order: (label, where the time is read).
TIMELINE_STEPS = (
    ("client message handed to the websocket worker", "post"),
    ("server: slider message received", "recv"),
    ("server: callback applied it (state touched)", "touch"),
    ("server: view draw started (worker woke)", "draw0"),
    ("server: view computed, payload started", "pay0"),
    ("server: payload (lighten + JSON) done", "pay1"),
    ("server: draw done (messages queued)", "draw1"),
    ("server: frame with the figure sent", "send_fig"),
    ("page: batch with the figure handed over", "batch_fig"),
    ("page: Plotly.react started", "react0"),
    ("page: Plotly.react returned", "react1"),
    ("page: frame after Plotly.react settled", "drawn"),
)


def press_timeline(page_events: list, server_events: list) -> tuple[dict, dict, dict]:
    """Per press (keydown to the next keydown) the time of each of :data:`TIMELINE_STEPS` after
    the keydown (ms; the first occurrence in the press), the server's messages by type, and the
    page's other numbers (batches, long tasks, frames): their medians over the presses, and the
    long tasks of the first three presses as text."""
    keys = sorted(e["t"] for e in page_events if e["ev"] == "keydown")
    srv = [(t * 1e3, ev, d) for ev, t, d in server_events]
    steps: dict[str, list[float]] = {k: [] for _, k in TIMELINE_STEPS}
    kinds: dict[str, list[int]] = {}
    other: dict[str, list[float]] = {"batches": [], "messages": [], "long tasks (ms)": [],
                                     "frames sent": [], "bytes sent": []}
    examples: list[str] = []
    for i, k0 in enumerate(keys):
        k1 = keys[i + 1] if i + 1 < len(keys) else float("inf")
        pe = [e for e in page_events if k0 <= e["t"] < k1]
        se = [(t, ev, d) for t, ev, d in srv if k0 - 50 <= t < k1]
        first: dict[str, float] = {}
        for e in pe:
            first.setdefault(e["ev"], e["t"] - k0)
            if e["ev"] == "batch" and e["fig"]:
                first.setdefault("batch_fig", e["t"] - k0)
        draw1 = None
        for t, ev, _d in se:
            first.setdefault(ev, t - k0)
            if ev == "draw1":
                draw1 = t
            if ev == "send" and draw1 is not None:
                first.setdefault("send_fig", t - k0)
        for _, key in TIMELINE_STEPS:
            if key in first:
                steps[key].append(first[key])
        count: dict[str, int] = {}
        for _t, ev, d in se:
            if ev == "msg":
                count[d] = count.get(d, 0) + 1
        for name in set(count) | set(kinds):
            kinds.setdefault(name, []).append(count.get(name, 0))
        batches = [e for e in pe if e["ev"] == "batch"]
        other["batches"].append(len(batches))
        other["messages"].append(sum(len(e["kinds"]) for e in batches))
        other["long tasks (ms)"].append(sum(e["dur"] for e in pe if e["ev"] == "longtask"))
        if len(examples) < 3:
            long = [e for e in pe if e["ev"] == "longtask"]
            examples.append(" ".join(f"{e['t'] - k0:.0f}+{e['dur']:.0f}" for e in long))
        other["frames sent"].append(sum(1 for _t, ev, _d in se if ev == "send"))
        other["bytes sent"].append(sum(d for _t, ev, d in se if ev == "send"))
    med = lambda v: float(np.median(v)) if v else float("nan")  # noqa: E731
    return ({k: med(v) for k, v in steps.items() if v}, {k: med(v) for k, v in kinds.items()},
            {k: med(v) for k, v in other.items()}, examples)


def print_press_timeline(page_events: list, server_events: list) -> None:
    steps, kinds, other, examples = press_timeline(page_events, server_events)
    print("    press timeline (median ms after the keydown; server and page on one wall clock):")
    prev = 0.0
    for label, key in TIMELINE_STEPS:
        if key in steps:
            print(f"      {label:50s} {steps[key]:7.1f}  (+{steps[key] - prev:5.1f})")
            prev = steps[key]
    print("    server messages per press (median count): "
          + "; ".join(f"{k} {v:g}" for k, v in sorted(kinds.items(), key=lambda kv: -kv[1]) if v))
    print("    page per press (median): " + "; ".join(f"{k} {v:g}" for k, v in other.items()))
    print("    long tasks of the first presses (start+duration, ms after the keydown): "
          + " | ".join(examples))


def server_events(lines: list[str]) -> list:
    """The probed server's events ``[event, wall-clock s, detail]`` among its output ``lines``."""
    tag, out = "PRESS-PROBE ", []
    decode = json.JSONDecoder().raw_decode
    for line in lines:
        for part in line.split(tag)[1:]:  # two threads' lines may share one line of output
            try:
                out.append(decode(part.strip())[0])
            except ValueError:
                continue
    return out


def print_open_timeline(origin_ms: float, at: list, page_events: list, server: list) -> None:
    """Print a page open from navigation start (``origin_ms``, wall clock): the server's first
    message, Plotly's script serialised and sent (bytes), the first figure's message, the page's
    first batch, the batch with Plotly's script, its evaluation, the batch with the first figure
    and its draw; and the messages and bytes sent before the first figure. ``at`` holds the
    page's marks (ms after navigation): Plotly evaluated, control panel and plot panel mounted,
    first figure."""
    rel = lambda t_ms: f"{(t_ms - origin_ms) / 1e3:6.2f} s"  # noqa: E731
    msgs = [(t * 1e3, d) for ev, t, d in server if ev == "msg"]
    sends = [(t * 1e3, d) for ev, t, d in server if ev == "send"]
    rows: list[tuple[float, str]] = []
    if msgs:
        rows.append((msgs[0][0], "server: first message serialised (the tab connected)"))
    js = next((t for t, d in msgs if d == "RunJavascriptMessage"), None)
    if js is not None:
        rows.append((js, "server: Plotly's script (RunJavascriptMessage) serialised"))
        sent = next(((t, n) for t, n in sends if t >= js), None)
        if sent:
            rows.append((sent[0], f"server: its frame sent ({sent[1] / 1e6:.2f} MB after zstd)"))
    fig = next((t for t, d in msgs if d.startswith("GuiUpdateMessage:") and "_plotly_json_str" in d), None)
    if fig is not None:
        rows.append((fig, "server: the first figure's update serialised"))
    batches = [e for e in page_events if e["ev"] == "batch"]
    if batches:
        rows.append((batches[0]["t"], f"page: first batch ({len(batches[0]['kinds'])} messages)"))
    b_js = next((e for e in batches if "RunJavascriptMessage" in e["kinds"]), None)
    if b_js:
        rows.append((b_js["t"], "page: the batch with Plotly's script handed over"))
    b_fig = next((e for e in batches if e["fig"]), None)
    if b_fig:
        rows.append((b_fig["t"], "page: the batch with the first figure handed over"))
    for label, v in zip(("page: Plotly's script evaluated", "page: control panel mounted",
                         "page: plot panel mounted", "page: first figure drawn"), at, strict=True):
        if v is not None:
            rows.append((origin_ms + v, label))
    print("    page-open timeline (from navigation start, one wall clock):")
    for t, label in sorted(rows):
        print(f"      {rel(t)}  {label}")
    if fig is not None:
        before = [d for t, d in msgs if t < fig]
        kinds: dict[str, int] = {}
        for d in before:
            kinds[d.split(":")[0]] = kinds.get(d.split(":")[0], 0) + 1
        nbytes = sum(n for t, n in sends if t <= fig)
        print(f"    before the first figure's update: {len(before)} messages serialised ("
              + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items(), key=lambda kv: -kv[1])[:6])
              + f"), {sum(1 for t, _ in sends if t <= fig)} frames, {nbytes / 1e6:.2f} MB sent")
    tasks = [e for e in page_events if e["ev"] == "longtask"]
    if tasks:
        top = sorted(tasks, key=lambda e: -e["dur"])[:4]
        print("    longest main-thread tasks: " + "; ".join(
            f"{e['dur']:.0f} ms at {rel(e['t'])}" for e in sorted(top, key=lambda e: e["t"])))
