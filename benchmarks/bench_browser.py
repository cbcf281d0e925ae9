"""Slider-to-screen speed of the workbench in a real browser (headless Chromium), with and
without a real record loaded.

Run ``python benchmarks/bench_browser.py [--presses 12] [--viewport 1366x768] [--cases ...]``.
Each case starts the real server (``python -m app --port 0 --sessions-dir TMP --session FILE``)
and opens it in headless Chromium (software WebGL, the flags of tests/e2e/serving.py):

- ``default``: the default session (no data), Loop view: the reference every other case is
  printed beside;
- ``ntu``: the shipped NTU fit session (sessions/ntu-p885-fit.json, 8027 samples of a real
  P-885 run), in the Loop (with its residual), Inverse, Mapping and Tracking views;
- ``record14k``: the same session with its record resampled (linear interpolation) to 14,000
  samples, the size of the record of issue 22, in the same views;
- ``teaching``: the teaching example (sessions/chapter-6-1-ill-conditioned.json) in the
  Mapping (z-y) view.

Per case and view: the slider ``w_h1`` is focused and its arrow key pressed ``--presses`` times
(after 2 warm-up presses), each time waiting until the figure on show has changed in the page
and the websocket has gone quiet. Printed:

- press-to-redraw: from the browser's ``keydown`` to the first animation frame in which the
  figure's decoded data (``_fullData``) differ, ``performance.now()`` in the page (median, p90);
  a view whose figure does not depend on the slider (a message) is reported as such;
- bytes per step: websocket frames server -> client between a press and quiet (median);
- page open to first figure: navigation start to the first animation frame in which the Loop
  view's real figure (the view on show at open; not its "computing..." placeholder) is drawn;
- the load average (``os.getloadavg()``) before each case, since the machine may be shared;
- each figure beside the default session's, measured in the same run, and the server-side path
  alone (model rebuilt, loop view computed and serialised) as a second reference.

``--profile`` measures where the browser spends a press instead (``PROFILED``: the NTU Loop view
and the teaching Mapping view, and a page open of the NTU session). Each press is marked in the
page (``performance.mark`` at the ``keydown`` and one frame after ``Plotly.react`` settles) and,
inside those windows only, it prints

- ``Plotly.react``'s own time per call (wrapped in the page) and ``JSON.parse`` of the figures;
- the renderer main thread's time from a Chromium trace, by kind (script, forced and scheduled
  style and layout with their counts, paint and compositing, GC), each event's own time without
  its children;
- a V8 CPU profile's samples by what they run: Plotly's axes, defaults, traces, margins, legends
  and annotations text, the rest of ``Plotly.react``; viser's React and message handling; GC;
  native (style, layout and paint outside JavaScript).

A page open prints its timeline: the first websocket message, Plotly's script evaluated
(``window.Plotly`` assigned) and the first real figure, with the main thread's time by kind.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.browser_timeline import (  # noqa: E402
    PROBE_SERVER,
    TIMELINE_JS,
    print_open_timeline,
    print_press_timeline,
    server_events,
)
from tests.e2e.serving import CHROMIUM_ARGS, NotStarted, start_workbench, stop_workbench  # noqa: E402

SLIDER = "w_h1"
QUIET_MS = 700  # longer than the workbench's 0.3 s wait before it redraws the 3D stack
NO_CHANGE_MS = 2500  # a view whose figure has not changed this long after a press: nothing to redraw
RECORD_SAMPLES = 14_000
#: A pattern (JavaScript RegExp) of the title of the figure watched in each view; in the Tracking
#: view the live run's (a message when the model is not in um).
TITLES = {"Loop": "^Hysteresis loop", "Inverse": "^Inverses on one",
          "Mapping (z-y)": "chapter(\\s|<br>)+Fig\\. 16",  # a wrapped title breaks before "Fig."
          "Tracking": "^(Tracking: live|Live tracking)", "Loading curve": "^Initial loading"}
PLACEHOLDER = "computing..."  # the annotation of a view's figure before its first draw

FIND_JS = """(pattern) => Array.from(document.querySelectorAll('.js-plotly-plot')).find(
    d => d._fullData && d.layout && d.layout.title && new RegExp(pattern).test(d.layout.title.text || '')
         && !(d.layout.annotations || []).some(a => a.text === __PLACEHOLDER__))""".replace(
    "__PLACEHOLDER__", repr(PLACEHOLDER))

#: Installed before the page's scripts: the time of the first animation frame with a real figure.
FIRST_JS = """(() => {
    const find = __FIND__;
    const tick = () => {
        const d = find(__PATTERN__);
        if (d) { window.__firstFigure = performance.now(); return; }
        requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
})();"""

WATCH_JS = """([pattern]) => {
    const find = () => (__FIND__)(pattern);
    const sig = () => { const d = find(); if (!d) return null;
        return d._fullData.map(t => { const y = t.y || []; const n = y.length;
            return n + ':' + y[1] + ':' + y[Math.floor(n / 2)] + ':' + y[n - 2]; }).join('|'); };
    const w = window.__bench = {before: sig(), pressed: null, changed: null, last: null};
    if (!window.__benchKey) {
        window.__benchKey = true;
        document.addEventListener('keydown', () => {
            if (window.__bench && window.__bench.pressed === null)
                window.__bench.pressed = performance.now(); }, true);
    }
    const tick = () => {
        if (window.__bench !== w) return;
        const s = sig();
        if (s !== null && s !== w.before) { w.last = performance.now(); w.before = s;
            if (w.changed === null && w.pressed !== null) w.changed = w.last; }
        requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
}""".replace("__FIND__", FIND_JS)


@dataclass
class Case:
    key: str
    label: str
    session: str  # a file name in sessions/, or "record14k" (written by this script)
    views: tuple[str, ...]


@dataclass
class Measured:
    times_ms: list[float] = field(default_factory=list)
    sizes: list[int] = field(default_factory=list)
    unchanged: int = 0


CASES = (
    Case("default", "default session (no data)", "default.json", ("Loop",)),
    Case("ntu", "shipped NTU fit session (8027 samples)", "ntu-p885-fit.json",
         ("Loop", "Inverse", "Mapping (z-y)", "Tracking")),
    Case("record14k", f"NTU record resampled to {RECORD_SAMPLES} samples", "record14k",
         ("Loop", "Inverse", "Mapping (z-y)", "Tracking")),
    Case("teaching", "teaching example (chapter 6.1)", "chapter-6-1-ill-conditioned.json",
         ("Mapping (z-y)",)),
)


def record_session(folder: Path) -> Path:
    """The NTU fit session with its record linearly resampled to ``RECORD_SAMPLES`` samples
    (same duration, a shorter sample period), written (and so validated) by app.session."""
    from app import session
    from tests.e2e.helpers import resampled_session

    doc = resampled_session(session.loads((REPO / "sessions" / "ntu-p885-fit.json").read_bytes()),
                            RECORD_SAMPLES)
    d = doc["data"]
    d["x"], d["z"] = d["x"].tolist(), d["z"].tolist()
    d["name"] = f"NTU P-885 resampled to {RECORD_SAMPLES} samples"
    doc["name"] = "record14k"
    path = folder / "record14k.json"
    path.write_text(session.dumps(doc), encoding="utf-8")
    return path


def server_reference(moves: int = 40) -> float:
    """Median seconds of the server-side path of one slider step (loop view, default session)."""
    from app import session, transport, views
    from pihyst.files import modelfile

    doc = session.loads((REPO / "sessions" / "default.json").read_bytes())
    w1 = float(doc["model"]["play"]["w"][1])
    out = []
    for k in range(moves + 5):
        d = copy.deepcopy(doc)
        d["model"]["play"]["w"][1] = w1 * (1.0 + 0.001 * k)
        t0 = time.perf_counter()
        s = views.Snapshot(model=modelfile.model_from_dict(d["model"]), excitation=d["excitation"],
                           actuator=d["actuator"], mapping_c=d["mapping_c"])
        fig, _ = views.loop_view(s)
        transport.lighten(fig, aspect=0.68)
        if k >= 5:
            out.append(time.perf_counter() - t0)
    return float(np.median(out))


def _quiet(page, frames: list, ms: int) -> None:
    """Wait until no websocket frame arrived for ``ms`` milliseconds."""
    n, still = len(frames), 0
    while still < ms:
        page.wait_for_timeout(50)
        if len(frames) != n:
            n, still = len(frames), 0
        else:
            still += 50


def _show(page, frames: list, view: str) -> None:
    page.get_by_role("button", name=view, exact=True).first.click()
    page.get_by_text(f"Showing: {view}", exact=True).wait_for(timeout=30_000)
    page.wait_for_function(f"() => !!({FIND_JS})({TITLES[view]!r})", timeout=60_000)
    _quiet(page, frames, 1500)


def _presses(page, frames: list, view: str, presses: int) -> Measured:
    out = Measured()
    lab = page.locator("label").filter(has_text=re.compile(f"^{SLIDER}$"))
    slider = lab.locator("xpath=ancestor::div[.//*[@role='slider']][1]").get_by_role("slider")
    for k in range(presses + 2):
        slider.focus()
        page.evaluate(WATCH_JS, [TITLES[view]])
        n0 = len(frames)
        page.keyboard.press("ArrowRight" if k % 2 == 0 else "ArrowLeft")
        try:
            page.wait_for_function("() => window.__bench.changed !== null", timeout=NO_CHANGE_MS)
            changed = True
        except Exception:  # Playwright's TimeoutError: the figure does not depend on the slider
            changed = False
        _quiet(page, frames, QUIET_MS)
        if k < 2:  # the first presses warm up the browser's code paths
            continue
        b = page.evaluate("() => window.__bench")
        out.sizes.append(sum(frames[n0:]))
        if changed:
            out.times_ms.append(b["changed"] - b["pressed"])
        else:
            out.unchanged += 1
    return out


def run_case(browser, case: Case, session: Path, viewport: dict, presses: int) -> dict:
    """Open the case's session in a fresh server and tab; its page-open time and per-view steps."""
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "app", "--session", str(session)]
        try:
            proc, url, _log = start_workbench(tmp, command=cmd, env=dict(os.environ, PYTHONPATH=str(REPO)))
        except NotStarted as e:
            raise SystemExit(str(e)) from None
        errors: list[str] = []
        frames: list[int] = []
        try:
            ctx = browser.new_context(viewport=viewport)
            page = ctx.new_page()
            # The Loop view is the one on show when a page opens.
            page.add_init_script(FIRST_JS.replace("__FIND__", FIND_JS)
                                 .replace("__PATTERN__", repr(TITLES["Loop"])))
            page.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}")
                    if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
            page.on("websocket", lambda ws: ws.on(
                "framereceived", lambda f: frames.append(len(f) if isinstance(f, (bytes, str)) else 0)))
            page.goto(url)
            page.wait_for_function("() => window.__firstFigure !== undefined", timeout=120_000)
            first_ms = page.evaluate("() => window.__firstFigure")
            page.get_by_text("Save session").wait_for(timeout=60_000)
            _quiet(page, frames, 2000)
            per_view = {}
            print(f"  {case.key}: first figure after {first_ms / 1e3:.2f} s", file=sys.stderr)
            for view in case.views:
                print(f"  {case.key}: {view}", file=sys.stderr)
                _show(page, frames, view)
                per_view[view] = _presses(page, frames, view, presses)
            ctx.close()
        finally:
            stop_workbench(proc)
    return {"case": case, "load": load, "first_ms": first_ms, "views": per_view, "errors": errors}

# -- --profile: where a press's time goes in the browser --------------------------------------------

PROFILED = (("ntu", "Loop"), ("teaching", "Mapping (z-y)"))

#: Installed once the view is on show: marks around each press, Plotly.react and JSON.parse timed.
HOOK_JS = """() => {
    if (window.__prof) return;
    const P = window.__prof = {parse: 0, react: 0, n: 0};
    const parse = JSON.parse;
    JSON.parse = function (s, r) {
        if (typeof s !== 'string' || s.length < 5000) return parse.call(this, s, r);
        const t = performance.now();
        try { return parse.call(this, s, r); } finally { P.parse += performance.now() - t; }
    };
    document.addEventListener('keydown', () => performance.mark('bench-press'), true);
    const react = Plotly.react;
    const tl = (ev) => window.__tl && window.__tl.push({ev, t: performance.timeOrigin + performance.now()});
    Plotly.react = function (...a) {
        const t = performance.now(); P.n++; tl('react0');
        const out = react.apply(this, a);
        P.react += performance.now() - t; tl('react1');
        const drawn = () => setTimeout(() => { performance.mark('bench-drawn'); tl('drawn'); }, 0);
        Promise.resolve(out).then(() => requestAnimationFrame(drawn));
        return out;
    };
}"""

#: Installed before the page's scripts: when Plotly was defined (its script evaluated), and when
#: the control panel ("Save session") and the plot panel (its first Plotly element) were mounted.
OPEN_JS = """(() => {
    let plotly;
    Object.defineProperty(window, 'Plotly', {configurable: true, get: () => plotly,
        set: (v) => { plotly = v;
            if (window.__plotlyAt === undefined) window.__plotlyAt = performance.now(); }});
    const seen = () => {
        const text = document.body ? document.body.innerText : '';
        if (window.__controlsAt === undefined && text.includes('Save session'))
            window.__controlsAt = performance.now();
        if (window.__plotAt === undefined && document.querySelector('.js-plotly-plot'))
            window.__plotAt = performance.now();
        if (window.__controlsAt === undefined || window.__plotAt === undefined) requestAnimationFrame(seen);
    };
    requestAnimationFrame(seen);
})();"""

TRACE_CATEGORIES = ["devtools.timeline", "disabled-by-default-devtools.timeline", "v8", "v8.execute",
                    "blink.user_timing", "disabled-by-default-v8.gc", "blink", "loading"]

#: Trace event names (prefixes) by kind; an event's own time is its duration less its children's.
KINDS = (("GC", ("MinorGC", "MajorGC", "V8.GC", "BlinkGC", "V8.GCScavenger")),
         ("style and layout", ("Layout", "UpdateLayoutTree", "Document::updateStyle", "Document::recalcStyle",
                               "LocalFrameView::performLayout", "Document::rebuildLayoutTree")),
         ("paint and compositing", ("Paint", "PrePaint", "Layerize", "UpdateLayer", "CompositeLayers",
                                    "Commit", "PaintArtifactCompositor",
                                    "LocalFrameView::pushPaintArtifactToCompositor")),
         ("script", ("FunctionCall", "EvaluateScript", "v8.", "V8.", "RunMicrotasks", "TimerFire",
                     "FireAnimationFrame", "EventDispatch", "HandlePostMessage", "ProfileCall")))

#: CPU-profile samples by the first of these functions on their stack (Plotly's own names in its
#: minified script, as V8 infers them), checked in this order.
SAMPLE_GROUPS = (("GC", ("(garbage collector)",)), ("JSON.parse of the figure", ("parse",)),
                 ("Plotly: axes, ticks and their labels", ("Rr.draw", "Rr.drawOne", "Rr.drawLabels")),
                 ("Plotly: supplyDefaults", ("ui.supplyDefaults",)),
                 ("Plotly: traces (calc and draw)", ("Pu.drawData", "ui.doCalcdata")),
                 ("Plotly: margins (automargin)", ("Pu.drawMarginPushers", "ui.doAutoMargin")),
                 ("Plotly: legends, annotations, titles text", ("p0.convertToTspans",)),
                 ("Plotly: the rest of Plotly.react", ("Plotly.react",)),
                 ("viser 3D scene (three.js)", ("Id.render",)))


def _windows(events: list) -> list[tuple[float, float]]:
    marks = sorted((e["ts"], e["name"]) for e in events if e.get("name") in ("bench-press", "bench-drawn"))
    out, start = [], None
    for ts, name in marks:
        if name == "bench-press":
            start = ts
        elif start is not None:
            out.append((start, ts))
            start = None
    return out


def _main_thread(events: list) -> list:
    names = {(e["pid"], e["tid"]): e["args"]["name"] for e in events
             if e.get("ph") == "M" and e.get("name") == "thread_name"}
    busy = {}
    for e in events:
        key = (e.get("pid"), e.get("tid"))
        if names.get(key) == "CrRendererMain":
            busy[key] = busy.get(key, 0) + 1
    main = max(busy, key=busy.get) if busy else None
    mine = (e for e in events if (e.get("pid"), e.get("tid")) == main and e.get("ph") == "X" and "dur" in e)
    return sorted(mine, key=lambda e: (e["ts"], -e["dur"]))


def _own_times(events: list) -> list:
    """The main thread's trace events with their own time: ``(event, [us])`` pairs, each
    event's duration less that of the events nested in it (the lists are filled in as the
    nested events are read, so read them after the whole list is built)."""
    stack: list = []
    own: list = []
    for e in _main_thread(events):
        while stack and stack[-1][0] <= e["ts"]:
            stack.pop()
        if stack:
            stack[-1][1][0] -= min(e["dur"], stack[-1][0] - e["ts"])
        rec = [e["dur"]]
        stack.append((e["ts"] + e["dur"], rec))
        own.append((e, rec))
    return own


def trace_split(events: list, windows: list) -> tuple[dict, int]:
    """Own time (us) of the main thread's trace events by kind inside ``windows`` (all if empty),
    and the number of forced style-and-layout updates (geometry read by JavaScript)."""
    out: dict = {}
    forced = 0
    for e, rec in _own_times(events):
        if windows and not any(a <= e["ts"] < b for a, b in windows):
            continue
        forced += e["name"] == "Blink.ForcedStyleAndLayout.UpdateTime"
        kind = next((k for k, names in KINDS if e["name"].startswith(names)), "other (browser tasks)")
        out[kind] = out.get(kind, 0) + max(rec[0], 0)
    return out, forced


def sample_split(profile: dict, windows: list) -> dict:
    """Microseconds of CPU-profile samples inside ``windows`` by :data:`SAMPLE_GROUPS`."""
    nodes = {n["id"]: n for n in profile["nodes"]}
    parent = {c: n["id"] for n in profile["nodes"] for c in n.get("children", [])}
    t, out = profile["startTime"], {}
    for sample, dt in zip(profile["samples"], profile["timeDeltas"], strict=True):
        t += dt
        if not any(a <= t < b for a, b in windows):
            continue
        chain, k = [], sample
        while k is not None:
            chain.append(nodes[k]["callFrame"]["functionName"])
            k = parent.get(k)
        if chain[0] in ("(idle)", "(program)"):
            group = "idle" if chain[0] == "(idle)" else "native (style, layout, paint outside JS)"
        else:
            group = next((g for g, names in SAMPLE_GROUPS if any(f in names for f in chain)),
                         "other JS (viser's React, message decoding)")
        out[group] = out.get(group, 0) + dt
    return out


def _print_split(title: str, split: dict, n: int) -> None:
    print(f"    {title}:")
    for k, v in sorted(split.items(), key=lambda kv: -kv[1]):
        print(f"      {k:46s} {v / 1e3 / n:7.1f} ms")


@contextlib.contextmanager
def _served_page(browser, session: Path, viewport: dict, *, probed: bool = False, log: list | None = None):
    """``(context, page, url)``: a fresh page of its own browser context beside a workbench server
    started on ``session`` (``probed``: with :data:`PROBE_SERVER`'s patches); the server's output
    lines go to ``log``; the context and the server are closed afterwards."""
    start = [sys.executable, "-c", PROBE_SERVER] if probed else [sys.executable, "-m", "app"]
    with tempfile.TemporaryDirectory() as tmp:
        proc, url, lines = start_workbench(tmp, command=[*start, "--session", str(session)],
                                           env=dict(os.environ, PYTHONPATH=str(REPO)))
        if log is not None:
            log.append(lines)
        try:
            ctx = browser.new_context(viewport=viewport)
            try:
                yield ctx, ctx.new_page(), url
            finally:
                ctx.close()
        finally:
            stop_workbench(proc)


def profile_presses(browser, case: Case, session: Path, view: str, viewport: dict, presses: int) -> None:
    """Print where the browser spends a press in ``view`` of ``case`` (see the module docstring)."""
    import json

    logs: list = []
    with _served_page(browser, session, viewport, probed=True, log=logs) as (ctx, page, url):
        frames: list[int] = []
        page.on("websocket", lambda ws: ws.on(
            "framereceived", lambda f: frames.append(len(f) if isinstance(f, (bytes, str)) else 0)))
        page.add_init_script(TIMELINE_JS)
        page.goto(url)
        page.get_by_text("Save session").wait_for(timeout=120_000)
        _quiet(page, frames, 2000)
        _show(page, frames, view)
        page.evaluate(HOOK_JS)
        _presses(page, frames, view, 0)  # two warm-up presses
        # The press timeline first, without the trace and the CPU profile (they slow the page).
        n_log = len(logs[0])
        page.evaluate("() => { window.__tl.length = 0; }")
        timed = _presses(page, frames, view, presses)
        page_events = page.evaluate("() => window.__tl")
        srv = server_events(logs[0][n_log:])
        page.evaluate("() => { for (const k in window.__prof) window.__prof[k] = 0; }")
        cdp = ctx.new_cdp_session(page)
        cdp.send("Profiler.enable")
        cdp.send("Profiler.setSamplingInterval", {"interval": 250})
        cdp.send("Profiler.start")
        browser.start_tracing(page=page, categories=TRACE_CATEGORIES)
        m = _presses(page, frames, view, presses)
        trace = json.loads(browser.stop_tracing())
        profile = cdp.send("Profiler.stop")["profile"]
        pr = page.evaluate("() => window.__prof")
        traced_events = page.evaluate("() => window.__tl")[len(page_events):]
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    wins = _windows(events)
    early = _before_figure(wins, traced_events)
    n, calls = max(len(wins), 1), max(pr["n"], 1)
    split, forced = trace_split(events, wins)
    la = os.getloadavg()
    print(f"- {case.label}, {view}  [load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}]")
    print(f"    press-to-redraw {_fmt(timed)} (untraced); {_fmt(m)} (traced and profiled)")
    print_press_timeline(page_events, srv)
    print(f"    {len(wins)} press windows (keydown to a frame after Plotly.react settled), mean "
          f"{np.mean([b - a for a, b in wins]) / 1e3 if wins else float('nan'):.1f} ms; "
          f"{pr['n']} Plotly.react calls: {pr['react'] / calls:.1f} ms each, JSON.parse "
          f"{pr['parse'] / calls:.1f} ms each; forced style-and-layout updates per press {forced / n:.0f}")
    _print_split("main thread per press, Chromium trace (own time)", split, n)
    _print_split("main thread per press, V8 CPU profile samples", sample_split(profile, wins), n)
    if early:
        _print_split(f"of which between the keydown and the figure's batch ({len(early)} presses, "
                     f"mean {np.mean([b - a for a, b in early]) / 1e3:.1f} ms), V8 CPU profile samples",
                     sample_split(profile, early), len(early))
        _print_split("and by Chromium trace event (own time, the 8 largest)",
                     dict(sorted(_by_name(events, early).items(), key=lambda kv: -kv[1])[:8]), len(early))


def _by_name(events: list, windows: list) -> dict:
    """Own time (us) of the main thread's trace events inside ``windows``, by event name."""
    out: dict = {}
    for e, rec in _own_times(events):
        if any(a <= e["ts"] < b for a, b in windows):
            out.setdefault(e["name"], []).append(rec)
    return {k: sum(max(r[0], 0) for r in v) for k, v in out.items()}


def _before_figure(windows: list, page_events: list) -> list[tuple[float, float]]:
    """The part of each press window (trace clock, us) from the keydown to the page's batch with
    the figure (:data:`benchmarks.browser_timeline.TIMELINE_JS`, wall clock, ms), matched in
    order; the two clocks are tied by each keydown's mark."""
    keys = [e["t"] for e in page_events if e["ev"] == "keydown"]
    out = []
    for (a, _b), k0, k1 in zip(windows, keys, [*keys[1:], float("inf")], strict=False):
        fig = next((e["t"] for e in page_events if e["ev"] == "batch" and e["fig"] and k0 <= e["t"] < k1),
                   None)
        if fig is not None:
            out.append((a, a + (fig - k0) * 1e3))
    return out


def profile_open(browser, case: Case, session: Path, viewport: dict) -> None:
    """Print the page-open timeline of ``case`` and the main thread's time by kind until its first figure."""
    import json

    logs: list = []
    with _served_page(browser, session, viewport, probed=True, log=logs) as (_ctx, page, url):
        page.add_init_script(TIMELINE_JS)
        page.add_init_script(OPEN_JS)
        page.add_init_script(FIRST_JS.replace("__FIND__", FIND_JS)
                             .replace("__PATTERN__", repr(TITLES["Loop"])))
        browser.start_tracing(page=page, categories=TRACE_CATEGORIES)
        page.goto(url)
        page.wait_for_function("() => window.__firstFigure !== undefined", timeout=120_000)
        trace = json.loads(browser.stop_tracing())
        at = page.evaluate("() => [window.__plotlyAt, window.__controlsAt, window.__plotAt, "
                           "window.__firstFigure]")
        page_events, origin = page.evaluate("() => [window.__tl, performance.timeOrigin]")
        srv = server_events(logs[0])
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    split, forced = trace_split(events, [])
    la = os.getloadavg()
    fmt = [f"{v / 1e3:.2f} s" if v is not None else "-" for v in at]
    print(f"- page open, {case.label}  [load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}]")
    print(f"    from navigation start: Plotly's script evaluated {fmt[0]}, control panel mounted {fmt[1]}, "
          f"plot panel mounted {fmt[2]}, first figure {fmt[3]}; forced style-and-layout updates {forced}")
    print_open_timeline(origin, at, page_events, srv)
    _print_split("main thread until the first figure, Chromium trace (own time)", split, 1)


def _fmt(m: Measured) -> str:
    kb = np.median(m.sizes) / 1024 if m.sizes else float("nan")
    if not m.times_ms:
        return f"figure unchanged by the slider (nothing to redraw), {kb:.1f} KB per step"
    t = np.asarray(m.times_ms)
    extra = f", {m.unchanged} presses without a change" if m.unchanged else ""
    return (f"median {np.median(t):4.0f} ms, p90 {np.percentile(t, 90):4.0f} ms "
            f"({t.size} presses{extra}), {kb:.1f} KB per step")


def report(results: list[dict], ref_s: float, viewport: dict) -> None:
    print(f"browser benchmark: slider {SLIDER}, headless Chromium (software WebGL), "
          f"{viewport['width']}x{viewport['height']}, {os.cpu_count()} CPUs")
    ref = next((r for r in results if r["case"].key == "default"), None)
    ref_t = np.median(ref["views"]["Loop"].times_ms) if ref and ref["views"]["Loop"].times_ms else None
    for r in results:
        c = r["case"]
        la = r["load"]
        ratio = (f" ({r['first_ms'] / ref['first_ms']:.2f}x the default session's)"
                 if ref is not None and r is not ref else "")
        print(f"- {c.label}  [load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}]")
        print(f"    page open to first figure: {r['first_ms'] / 1e3:.2f} s{ratio}   (target <= 3 s)")
        for view, m in r["views"].items():
            vs = (f"   = {np.median(m.times_ms) / ref_t:.2f}x the default session's"
                  if ref_t and m.times_ms and r is not ref else "")
            print(f"    {view:14s} press-to-redraw {_fmt(m)}{vs}")
        if r["errors"]:
            print(f"    page/console errors: {len(r['errors'])}")
            for e in sorted(set(r["errors"]))[:5]:
                print(f"      {e[:200]}")
    print(f"  targets: press-to-redraw median <= 100 ms on an idle machine; reference, the server-side "
          f"path alone (default session, loop view + serialisation): {ref_s * 1e3:.1f} ms")
    la = os.getloadavg()
    print(f"  load average at the end: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=12)
    ap.add_argument("--viewport", default="1366x768", help="browser window, WIDTHxHEIGHT")
    ap.add_argument("--cases", nargs="*", default=[c.key for c in CASES],
                    choices=[c.key for c in CASES])
    ap.add_argument("--profile", action="store_true",
                    help="where the browser spends a press and a page open, instead of the timings")
    args = ap.parse_args()
    w, h = (int(v) for v in args.viewport.lower().split("x"))
    viewport = {"width": w, "height": h}
    from playwright.sync_api import sync_playwright

    results = []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        if args.profile:
            by_key = {c.key: c for c in CASES}
            ntu = REPO / "sessions" / by_key["ntu"].session
            profile_open(browser, by_key["ntu"], ntu, viewport)
            for key, view in PROFILED:
                profile_presses(browser, by_key[key], REPO / "sessions" / by_key[key].session, view, viewport,
                                args.presses)
            browser.close()
            return
        cases = [c for c in CASES if c.key in args.cases]
        paths = [record_session(Path(tmp)) if c.session == "record14k" else REPO / "sessions" / c.session
                 for c in cases]
        for case, path in zip(cases, paths, strict=True):
            results.append(run_case(browser, case, path, viewport, args.presses))
            print(f"  {case.key}: {results[-1]['first_ms'] / 1e3:.2f} s to the first figure; "
                  + "; ".join(f"{v}: {_fmt(m)}" for v, m in results[-1]["views"].items()), file=sys.stderr)
        browser.close()
    report(results, server_reference(), viewport)


if __name__ == "__main__":
    main()
