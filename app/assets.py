"""Files the workbench ships in ``static/``: the folder itself and the title bar's logo."""

from __future__ import annotations

import base64
from pathlib import Path

STATIC = Path(__file__).resolve().parent.parent / "static"
_LOGO = STATIC / "logo.svg"
TITLEBAR = None if not _LOGO.exists() else {
    "buttons": None,
    "image": {"image_url_light": "data:image/svg+xml;base64,"
              + base64.b64encode(_LOGO.read_bytes()).decode(),
              "image_url_dark": None, "image_alt": "pihyst workbench", "href": None},
}
