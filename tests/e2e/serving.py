"""Start a workbench process and wait for the URL it prints, and the browser flags (browser
tests, benchmarks, CI).

Kept free of pytest so that benchmarks and ``.ci/wheel_check.py`` use it too.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: Debian's Chromium, headless, with nothing that reaches for the network.
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]


class NotStarted(RuntimeError):
    """The workbench printed no URL in time; the message holds what it printed."""


def start_workbench(sessions, *, command=None, cwd=REPO, timeout_s: float = 90.0, env=None):
    """Start ``command`` (default ``python -m app``) with ``--port 0 --sessions-dir sessions``.

    Returns ``(process, url, log)``; ``log`` keeps filling with the server's output lines.
    """
    cmd = [*(command or [sys.executable, "-m", "app"]), "--port", "0", "--sessions-dir", str(sessions)]
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, bufsize=1)
    log: list[str] = []
    found, url = threading.Event(), []

    def read():
        for line in proc.stdout:
            log.append(line)
            m = re.search(r"open (http://\S+)", line)
            if m and not url:
                url.append(m.group(1))
                found.set()

    threading.Thread(target=read, daemon=True).start()
    if not found.wait(timeout_s):
        proc.kill()
        raise NotStarted("the workbench did not start:\n" + "".join(log))
    return proc, url[0], log


def stop_workbench(proc, timeout_s: float = 10.0) -> None:
    """Terminate the process, killing it if it does not end in ``timeout_s``."""
    proc.terminate()
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
