"""``python -m app``: bad options end with one line and exit code 2; SIGTERM stops it cleanly
(app/__main__.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import viser
from websockets.sync.client import connect

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


BAD_OPTIONS = [
    ["--port", "99999"], ["--port", "-1"], ["--port", "65536"], ["--port", "eighty"],
    ["--host", "256.1.1.1"], ["--host", "evil.invalid"], ["--host", "8.8.8.8"],
    ["--allow-origin", "javascript:alert(1)"], ["--allow-origin", "https://x.org/admin"],
    ["--autosave-seconds", "0"], ["--autosave-seconds", "soon"], ["--autosave-seconds", "nan"],
    ["--port", "0", "--sessions-dir", "{file}"],
]

#: One process for every case: each but the last through ``app.__main__.main`` with its output
#: captured, reported as a JSON line; the last as ``python -m app`` runs it, its exit the
#: process's own. A case that raised anything but SystemExit ends the process in a traceback.
BAD_OPTION_RUNNER = """
import contextlib, io, json, sys
from app.__main__ import main
cases = json.loads(sys.argv[1])
for argv in cases[:-1]:
    with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.redirect_stderr(io.StringIO()) as err:
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
    print(json.dumps({"argv": argv, "code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}),
          flush=True)
sys.exit(main(cases[-1]))
"""


def _one_line_refusal(code, stdout, stderr):
    assert code == 2, (stdout, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pihyst-workbench: "), stderr
    assert "Traceback" not in stdout + stderr


def test_a_bad_option_is_one_line_and_exit_code_2(tmp_path):
    plain = tmp_path / "a-file"
    plain.write_text("not a folder")
    cases = [[a.format(file=plain) for a in args] for args in BAD_OPTIONS]
    r = subprocess.run([sys.executable, "-c", BAD_OPTION_RUNNER, json.dumps(cases)], cwd=REPO, env=ENV,
                       capture_output=True, text=True, timeout=120)
    reports = [json.loads(line) for line in r.stdout.splitlines()]
    assert [c["argv"] for c in reports] == cases[:-1], (r.stdout, r.stderr)
    for case in reports:
        _one_line_refusal(case["code"], case["stdout"], case["stderr"])
    _one_line_refusal(r.returncode, "", r.stderr)  # the last case, the process's own exit and stderr
    assert plain.read_text() == "not a folder"


def test_sigterm_stops_the_server_and_its_tabs(tmp_path):
    sessions = tmp_path / "sessions"
    proc = subprocess.Popen([sys.executable, "-m", "app", "--port", "0", "--sessions-dir", str(sessions)],
                            cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url = None
        for line in proc.stdout:
            if "open http://" in line:
                url = line.split("open ", 1)[1].strip()
                break
        assert url is not None
        port = int(url.rsplit(":", 1)[1].strip("/"))
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                     origin=f"http://127.0.0.1:{port}", max_size=None, open_timeout=30) as ws:
            ws.recv(timeout=30)
            ws.send(msgspec.msgpack.encode({
                "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 3.0],
                "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
                "look_at": [0.0, 0.0, 0.0], "up_direction": [0.0, 0.0, 1.0]}))
            ws.recv(timeout=30)  # the tab is being built and sends its GUI
            time.sleep(1.0)  # lets the tab's threads start; the stop below must end them
            proc.send_signal(signal.SIGTERM)
            rest = proc.communicate(timeout=30)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, rest
    assert "pihyst workbench: stopped" in rest
    assert "Traceback" not in rest
    assert not [p for p in sessions.rglob("*.tmp")]


def test_a_tab_autosaves_every_3_s_unless_the_server_is_told_otherwise(tmp_path):
    """The default period (app/worker.py ``AUTOSAVE_S``): a change is autosaved no sooner than 3 s
    after the loop starts, then once; ``--autosave-seconds`` is what the browser tests' server
    takes (0.5 s, tests/e2e/conftest.py), the default is kept for everyone else."""
    import threading
    from types import SimpleNamespace

    from app import worker

    assert worker.AUTOSAVE_S == 3.0
    saved, lines = [], []
    done = threading.Event()

    def autosave(name, tab, doc):
        saved.append((time.monotonic(), name, tab))
        done.set()
        return tmp_path / f"{name}.{tab}.json"

    state = SimpleNamespace(
        closed=threading.Event(), version=1, saved_version=0, client=SimpleNamespace(client_id=7),
        current_doc=lambda: {"name": "work"}, store=SimpleNamespace(autosave=autosave),
        status=SimpleNamespace(set=lambda key, template, **values: lines.append((key, template))))
    t0 = time.monotonic()
    threads = worker.TabWorker(state, plots=None)
    threads.autosaver.start()
    try:
        assert done.wait(60.0), "no autosave within 60 s"
        assert saved[0][0] - t0 >= 2.99, saved  # not before the first period is over
        assert saved[0][1:] == ("work", "tab7") and state.saved_version == 1
        assert lines == [("autosave", "Autosaved at {at} (autosave/{file}).")]
    finally:
        state.closed.set()
        threads.autosaver.join(10.0)
    assert len(saved) == 1  # nothing changed since: nothing saved again
