"""Where the workbench finds its files: shipped assets, example sessions, user sessions.

Installed from a wheel, the logo and the example sessions are package data of
``pihyst_workbench`` (setuptools maps the top-level ``static/`` and ``sessions/`` folders
there); in a checkout they are read from those folders directly. User sessions are saved in
``sessions/`` of a checkout, and in the platform's per-user data folder when installed.
"""

from __future__ import annotations

import base64
import importlib.resources
import os
import sys
from pathlib import Path

_HERE = Path(__file__).resolve().parent
_CHECKOUT = _HERE.parent


def _packaged(name: str) -> Path | None:
    d = importlib.resources.files(__package__) / name
    return Path(str(d)) if d.is_dir() else None


def in_checkout() -> bool:
    """True when running from a source checkout (``app/`` beside ``pyproject.toml``)."""
    return _packaged("example_sessions") is None and (_CHECKOUT / "pyproject.toml").is_file()


def examples_dir() -> Path:
    """The read-only folder of shipped example sessions."""
    return _packaged("example_sessions") or _CHECKOUT / "sessions"


def logo() -> Path:
    """The workbench logo (SVG)."""
    return (_packaged("assets") or _CHECKOUT / "static") / "logo.svg"


def user_data_dir() -> Path:
    """The platform's per-user data folder for pihyst (XDG on Linux, Application Support on
    macOS, %APPDATA% on Windows)."""
    if sys.platform == "win32":
        base = Path(os.environ.get("APPDATA") or Path.home() / "AppData" / "Roaming")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Application Support"
    else:
        base = Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share")
    return base / "pihyst"


def default_sessions_dir() -> Path:
    """Where user sessions are saved unless ``--sessions-dir`` says otherwise: ``sessions/``
    in a checkout, ``<user data folder>/sessions`` when installed."""
    return _CHECKOUT / "sessions" if in_checkout() else user_data_dir() / "sessions"


def titlebar() -> dict:
    """viser's title-bar content: the logo, inlined as a data URL (no network at run time)."""
    svg = base64.b64encode(logo().read_bytes()).decode()
    return {
        "buttons": None,
        "image": {"image_url_light": f"data:image/svg+xml;base64,{svg}", "image_url_dark": None,
                  "image_alt": "pihyst workbench", "href": None},
    }
