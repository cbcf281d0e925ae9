"""The upload guard refuses an oversized upload before viser buffers it (app/upload_guard.py)."""

from types import SimpleNamespace

from viser import _gui_api

from app import upload_guard


class _Api:
    """Just the state viser's upload handlers use."""

    def __init__(self):
        self._current_file_upload_states = {}


def _handle(uuid):
    return SimpleNamespace(_impl=SimpleNamespace(uuid=uuid))


def test_declared_size_over_the_limit_is_never_registered(monkeypatch):
    upload_guard.install()
    refused = []
    h = _handle("button-1")
    upload_guard.limit(h, 1000, lambda name, size: refused.append((name, size)))
    api = _Api()
    msg = SimpleNamespace(source_component_uuid="button-1", transfer_uuid="t1", filename="big.csv",
                          size_bytes=5000, mime_type="text/csv", part_count=5)
    _gui_api.GuiApi._handle_file_transfer_start(api, "client", msg)
    assert refused == [("big.csv", 5000)]
    assert api._current_file_upload_states == {}
    upload_guard.forget(h)


def test_parts_adding_up_over_the_limit_are_dropped():
    upload_guard.install()
    refused = []
    h = _handle("button-2")
    upload_guard.limit(h, 1000, lambda name, size: refused.append((name, size)))
    api = _Api()
    api._current_file_upload_states["t2"] = {"filename": "liar.csv", "transferred_bytes": 900,
                                             "parts": {}, "part_count": 3}
    part = SimpleNamespace(source_component_uuid="button-2", transfer_uuid="t2", part_index=1,
                           content=b"x" * 200)
    _gui_api.GuiApi._handle_file_transfer_part(api, "client", part)
    assert refused == [("liar.csv", 1100)]
    assert "t2" not in api._current_file_upload_states
    upload_guard.forget(h)
