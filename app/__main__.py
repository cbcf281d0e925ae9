"""``python -m app`` / ``pihyst-workbench``: start the workbench and print its URL.

Bad options end with one line on stderr and exit code 2 (argparse's convention); SIGTERM, SIGHUP
and Ctrl-C stop the server, let the tabs' threads finish what they are writing, and exit 0.
"""

from __future__ import annotations

import argparse
import signal
import socket
import sys
import threading

from pihyst.errors import PihystError

from .origin import is_loopback


def _range_refusal(text: str, option: str, parse, low: float, high: float, what: str) -> str | None:
    """Why ``text`` is not a value of ``option`` (``parse`` of it from ``low`` to ``high``), or None."""
    try:
        value = parse(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        return f"`{option}` must be {what} from {low:g} to {high:g}; got {text!r}"
    return None


def _port_refusal(text: str) -> str | None:
    return _range_refusal(text, "--port", int, 0, 65535, "an integer")


def _autosave_refusal(text: str) -> str | None:
    return _range_refusal(text, "--autosave-seconds", float, 0.1, 3600.0, "a number of seconds")


def _check_host(host: str) -> str | None:
    """Why the server cannot listen on ``host``, or None.

    viser retries a failing bind on the next port, 1000 times, and then waits forever: a host
    that names no interface of this machine must be refused before it starts.
    """
    try:
        infos = socket.getaddrinfo(host or None, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, ValueError) as e:
        reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        return f"`--host` must name an interface of this machine; got {host!r} ({reason})"
    for family, kind, proto, _, address in infos:
        try:
            with socket.socket(family, kind, proto) as s:
                s.bind(address)
            return None
        except OSError as e:
            error = e
    return f"`--host` must name an interface of this machine; got {host!r} ({error.strerror})"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="pihyst-workbench",
        description="Interactive Prandtl-Ishlinskii hysteresis workbench (viser, in the browser).",
    )
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to listen on (default 127.0.0.1, this machine only; any other "
                        "requires the token printed in the URL at start)")
    p.add_argument("--port", default="8080",
                   help="port (default 8080; 0 lets the system choose; a busy port tries the next)")
    p.add_argument("--session", metavar="FILE",
                   help="session file every new tab opens (default: the example session 'default')")
    p.add_argument("--sessions-dir", metavar="DIR",
                   help="folder where sessions are saved (default: sessions/ in a checkout, else the "
                        "per-user data folder, e.g. ~/.local/share/pihyst/sessions)")
    p.add_argument("--allow-origin", metavar="URL", action="append", default=[],
                   help="also accept pages from this origin, e.g. https://bench.example.org behind a "
                        "reverse proxy (repeatable)")
    p.add_argument("--autosave-seconds", default="3", metavar="S",
                   help="how often each tab saves what changed to its autosave file (default 3)")
    args = p.parse_args(argv)
    why = _port_refusal(args.port) or _autosave_refusal(args.autosave_seconds) or _check_host(args.host)
    if why is not None:
        p.exit(2, f"pihyst-workbench: {why}\n")

    # Imported here, not at the top: argument errors answer at once, without loading viser.
    from . import worker
    from .server import WorkbenchServer

    worker.AUTOSAVE_S = float(args.autosave_seconds)  # read by every tab's autosave loop
    try:
        wb = WorkbenchServer(args.host, int(args.port), session=args.session,
                             sessions_dir=args.sessions_dir, allow_origins=tuple(args.allow_origin))
    except PihystError as e:
        p.exit(2, f"pihyst-workbench: {e}\n")
    except OSError as e:  # a folder or file the system refuses: name it
        where = f": {e.filename}" if e.filename else ""
        p.exit(2, f"pihyst-workbench: {e.strerror or e}{where}\n")
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            signal.signal(sig, on_signal)
    print(f"pihyst workbench: sessions are saved in {wb.store.folder}", flush=True)
    if not is_loopback(args.host):
        print(f"pihyst workbench: listening on {args.host}; every request needs the token of the "
              "URL below (anyone with it can use the workbench and its sessions folder)", flush=True)
    print(f"pihyst workbench: open {wb.url}", flush=True)
    try:
        while not stop.wait(1.0):  # short waits: a signal is seen within a second on any platform
            pass
    except KeyboardInterrupt:
        pass
    wb.stop()
    print("pihyst workbench: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
