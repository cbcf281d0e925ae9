"""Slider-to-screen speed of the workbench in a real browser (headless Chromium).

Run ``python benchmarks/bench_browser.py [--presses 30]``. It starts the real server
(``python -m app --port 0 --sessions-dir TMP``) on the default session, opens it in headless
Chromium (software WebGL), focuses the ``w_h1`` slider and presses its arrow key ``--presses``
times, each time waiting until the loop figure in the page has actually changed and the
websocket has gone quiet. Printed:

- press-to-redraw time: from the browser's ``keydown`` to the first animation frame in which
  the loop figure's decoded data (``_fullData``) differs, measured in the page with
  ``performance.now()`` (median, 90th percentile, max);
- bytes per slider step: websocket frames server -> client between a press and quiet
  (Playwright ``framereceived``), median, and every frame of the series divided by the presses;
- a burst of 20 presses without waiting (a keyboard drag): time from the first press to the
  last frame that changed the figure;
- page and console errors seen during the run;
- the machine's load (``os.getloadavg()``) before and after, and the number of CPUs;
- the reference: the server-side path alone for the same step (model rebuilt from the session
  document, loop view computed and serialised as viser does, ``fig.to_json()``), measured in this
  process in the same run, and the ratio browser / server.
"""

from __future__ import annotations

import argparse
import copy
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.e2e.conftest import CHROMIUM_ARGS  # noqa: E402
from tests.e2e.serving import NotStarted, start_workbench, stop_workbench  # noqa: E402

SLIDER = "w_h1"
LOOP = "Hysteresis loop"
QUIET_MS = 700  # longer than the workbench's 0.3 s wait before it redraws the 3D stack

WATCH_JS = """([prefix]) => {
    const find = () => Array.from(document.querySelectorAll('.js-plotly-plot')).find(
        d => d._fullData && d._fullData.length && d.layout && d.layout.title &&
             (d.layout.title.text || '').startsWith(prefix));
    const sig = () => { const d = find(); if (!d) return null;
        const y = d._fullData[0].y; return y.length + ':' + y[1] + ':' + y[Math.floor(y.length / 2)]
            + ':' + y[y.length - 2]; };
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
}"""


def start_server(sessions: str):
    try:
        proc, url, _log = start_workbench(sessions, env=dict(os.environ, PYTHONPATH=str(REPO)))
    except NotStarted as e:
        raise SystemExit(str(e)) from None
    return proc, url


def server_reference(moves: int = 60) -> float:
    """Median seconds of the server-side path of one slider step (loop view only)."""
    from app import session, views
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
        fig.to_json()
        if k >= 5:
            out.append(time.perf_counter() - t0)
    return float(np.median(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=30)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    load0 = os.getloadavg()
    errors: list[str] = []
    frames: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start_server(tmp)
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                page.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}")
                        if m.type == "error" else None)
                page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
                arrivals: list[tuple[float, int]] = []

                def frame(f):
                    n = len(f) if isinstance(f, (bytes, str)) else 0
                    frames.append(n)
                    arrivals.append((time.perf_counter(), n))

                page.on("websocket", lambda ws: ws.on("framereceived", frame))
                page.goto(url)
                page.get_by_text("Save session").wait_for(timeout=90_000)
                page.wait_for_function(
                    "([p]) => Array.from(document.querySelectorAll('.js-plotly-plot')).some("
                    "d => d._fullData && d._fullData.length && (d.layout.title.text || '')"
                    ".startsWith(p))", arg=[LOOP], timeout=90_000)
                _quiet(page, frames, 2000)
                lab = page.locator("label").filter(has_text=re.compile(f"^{SLIDER}$"))
                slider = lab.locator("xpath=ancestor::div[.//*[@role='slider']][1]").get_by_role("slider")
                slider.focus()
                times, sizes, replies = [], [], []
                first = None
                for k in range(args.presses + 2):
                    page.evaluate(WATCH_JS, [LOOP])
                    n0 = len(frames)
                    t_press = time.perf_counter()
                    page.keyboard.press("ArrowRight")
                    page.wait_for_function("() => window.__bench.changed !== null", timeout=30_000)
                    _quiet(page, frames, QUIET_MS)
                    b = page.evaluate("() => window.__bench")
                    if k == 2:
                        first = n0
                    if k >= 2:  # the first presses warm up the browser's code paths
                        times.append(b["changed"] - b["pressed"])
                        sizes.append(sum(frames[n0:]))
                        big = [t for t, n in arrivals[n0:] if n > 1000]
                        if big:
                            replies.append((big[0] - t_press) * 1e3)
                total = sum(frames[first:])
                # A keyboard drag: 20 presses back to back.
                page.evaluate(WATCH_JS, [LOOP])
                for _ in range(20):
                    page.keyboard.press("ArrowRight")
                _quiet(page, frames, 1000)
                b = page.evaluate("() => window.__bench")
                burst = (b["last"] - b["pressed"]) if b["last"] else float("nan")
                browser.close()
        finally:
            stop_workbench(proc)
    load1 = os.getloadavg()
    ref = server_reference()
    t = np.asarray(times)
    kb = np.asarray(sizes) / 1024
    print(f"browser benchmark: default session, slider {SLIDER}, {len(t)} presses (after 2 warm-up), "
          "headless Chromium, software WebGL")
    print(f"  press-to-redraw: median {np.median(t):.0f} ms, p90 {np.percentile(t, 90):.0f} ms, "
          f"max {t.max():.0f} ms   (targets: median <= 100, p90 <= 200)")
    print(f"  bytes per slider step (server -> client): median {np.median(kb):.1f} KB, "
          f"all frames of the series / presses {total / 1024 / len(t):.1f} KB   (target <= 30 KB)")
    if replies:
        print(f"  press (Playwright) to the figure's frame arriving: median {np.median(replies):.0f} ms "
              "(browser input throttle + server + websocket)")
    print(f"  burst of 20 presses: last figure change {burst:.0f} ms after the first press")
    print(f"  page/console errors: {len(errors)}")
    for e in sorted(set(errors))[:10]:
        print(f"    {e[:200]}")
    print(f"  machine: {os.cpu_count()} CPUs, load average before {load0[0]:.2f} {load0[1]:.2f} "
          f"{load0[2]:.2f}, after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    print(f"  reference, server-side path alone (loop view + to_json): {ref * 1e3:.1f} ms; "
          f"browser median / server = {np.median(t) / (ref * 1e3):.1f}x")


def _quiet(page, frames: list, ms: int) -> None:
    """Wait until no websocket frame arrived for ``ms`` milliseconds."""
    n, still = len(frames), 0
    while still < ms:
        page.wait_for_timeout(50)
        if len(frames) != n:
            n, still = len(frames), 0
        else:
            still += 50


if __name__ == "__main__":
    main()
