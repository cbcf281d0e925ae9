"""``python -m app`` / ``pihyst-workbench``: start the workbench and print its URL."""

from __future__ import annotations

import argparse
import sys
import time

from .server import LOOPBACK, WorkbenchServer
from .session import SessionError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="pihyst-workbench",
        description="Interactive Prandtl-Ishlinskii hysteresis workbench (viser, in the browser).",
    )
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to listen on (default 127.0.0.1, this machine only)")
    p.add_argument("--port", type=int, default=8080,
                   help="port (default 8080; 0 lets the system choose; a busy port tries the next)")
    p.add_argument("--session", metavar="FILE",
                   help="session file every new tab opens (default: the example session 'default')")
    p.add_argument("--sessions-dir", metavar="DIR",
                   help="folder where sessions are saved (default: sessions/ in a checkout, else the "
                        "per-user data folder, e.g. ~/.local/share/pihyst/sessions)")
    args = p.parse_args(argv)
    if args.host not in LOOPBACK:
        print(f"WARNING: listening on {args.host}: the workbench has no authentication; anyone "
              "who can reach this port can use it and read and write its sessions folder.",
              file=sys.stderr)
    try:
        wb = WorkbenchServer(args.host, args.port, session=args.session,
                             sessions_dir=args.sessions_dir)
    except SessionError as e:
        print(f"pihyst-workbench: {e}", file=sys.stderr)
        return 2
    print(f"pihyst workbench: sessions are saved in {wb.store.folder}", flush=True)
    print(f"pihyst workbench: open {wb.url}", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        wb.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
