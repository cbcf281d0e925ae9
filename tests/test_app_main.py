"""``python -m app``: bad options end with one line and exit code 2; SIGTERM stops it cleanly
(app/__main__.py)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import pytest
import viser
from websockets.sync.client import connect

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def _run(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "app", *args], cwd=REPO, env=ENV, capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize("args", [
    ["--port", "99999"], ["--port", "-1"], ["--port", "65536"], ["--port", "eighty"],
    ["--host", "256.1.1.1"], ["--host", "evil.invalid"], ["--host", "8.8.8.8"],
    ["--allow-origin", "javascript:alert(1)"], ["--allow-origin", "https://x.org/admin"],
    ["--port", "0", "--sessions-dir", "{file}"],
])
def test_a_bad_option_is_one_line_and_exit_code_2(args, tmp_path):
    plain = tmp_path / "a-file"
    plain.write_text("not a folder")
    r = _run(*[a.format(file=plain) for a in args])
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pihyst-workbench: "), r.stderr
    assert "Traceback" not in r.stdout + r.stderr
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
