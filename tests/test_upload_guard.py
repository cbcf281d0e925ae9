"""The upload guard refuses an oversized upload before viser buffers it (app/upload_guard.py).

The messages are crafted as a hostile client would send them; the handlers called are viser's
own, wrapped by the guard.
"""

from types import SimpleNamespace

from viser import _gui_api

from app import upload_guard

MB = 1024 * 1024


class _Api:
    """Just the state viser's upload handlers use, for one client's GUI."""

    def __init__(self, *uuids):
        self._current_file_upload_states = {}
        self._gui_input_handle_from_uuid = {u: object() for u in uuids}
        self.sent = []
        self.finished = []
        self._websock_interface = SimpleNamespace(queue_message=self.sent.append)

    def _finish_file_upload(self, client_id, transfer_uuid, source_component_uuid):
        state = self._current_file_upload_states.pop(transfer_uuid)
        self.finished.append((source_component_uuid, b"".join(state["parts"].values())))


def _handle(uuid):
    return SimpleNamespace(_impl=SimpleNamespace(uuid=uuid))


def _start(api, button, transfer, size, parts, client="client", name="f.csv"):
    msg = SimpleNamespace(source_component_uuid=button, transfer_uuid=transfer, filename=name,
                          size_bytes=size, mime_type="text/csv", part_count=parts)
    _gui_api.GuiApi._handle_file_transfer_start(api, client, msg)


def _part(api, button, transfer, index, content, client="client"):
    msg = SimpleNamespace(source_component_uuid=button, transfer_uuid=transfer, part_index=index,
                          content=content)
    _gui_api.GuiApi._handle_file_transfer_part(api, client, msg)


def _limited(uuid, max_bytes, refused):
    h = _handle(uuid)
    upload_guard.limit(h, max_bytes, lambda name, size: refused.append((name, size)))
    return h


def test_declared_size_over_the_limit_is_never_registered():
    refused = []
    h = _limited("button-1", 1000, refused)
    api = _Api("button-1")
    _start(api, "button-1", "t1", 5000, 5, name="big.csv")
    assert refused == [("big.csv", 5000)]
    assert api._current_file_upload_states == {}
    upload_guard.forget(h)


def test_parts_adding_up_over_the_limit_are_dropped():
    refused = []
    h = _limited("button-2", 1000, refused)
    api = _Api("button-2")
    _start(api, "button-2", "t2", 900, 3, name="liar.csv")
    _part(api, "button-2", "t2", 0, b"x" * 900)
    _part(api, "button-2", "t2", 1, b"x" * 200)
    assert refused == [("liar.csv", 1100)]
    assert "t2" not in api._current_file_upload_states
    upload_guard.forget(h)


def test_parts_over_the_declared_size_end_the_transfer():
    refused = []
    h = _limited("button-3", 10 * MB, refused)
    api = _Api("button-3")
    _start(api, "button-3", "t3", 100, 2)
    _part(api, "button-3", "t3", 0, b"x" * 5000)
    assert refused == [("f.csv", 5000)]
    assert api._current_file_upload_states == {}
    upload_guard.forget(h)


def test_a_transfer_naming_an_input_without_a_limit_is_not_buffered():
    # The probe's case: a start message naming another component (here a slider of this very
    # tab, which viser knows as an input) was registered without any limit, and 400 MB of
    # parts were then buffered under the 50 MB cap of the real upload button.
    refused = []
    h = _limited("upload", 50 * MB, refused)
    api = _Api("upload", "slider")
    _start(api, "slider", "t4", 400 * MB, 400)
    assert api._current_file_upload_states == {}
    _part(api, "slider", "t4", 0, b"x" * 1000)
    assert api.sent == [] and api.finished == []
    upload_guard.forget(h)


def test_parts_naming_another_button_than_their_transfer_end_it():
    refused = []
    h1 = _limited("small", 1000, refused)
    api = _Api("small", "slider")
    _start(api, "small", "t5", 900, 3)
    _part(api, "slider", "t5", 0, b"x" * 300)
    assert api._current_file_upload_states == {}
    assert api.finished == []
    upload_guard.forget(h1)


def test_another_clients_button_is_refused():
    refused = []
    h = _limited("theirs", 50 * MB, refused)
    api = _Api("mine")  # the sender's GUI does not hold "theirs"
    _start(api, "theirs", "t6", 1000, 1)
    assert api._current_file_upload_states == {}
    upload_guard.forget(h)


def test_parallel_transfers_of_one_client_share_the_limit():
    refused = []
    h = _limited("button-7", 1000, refused)
    api = _Api("button-7")
    _start(api, "button-7", "a", 800, 1)
    _start(api, "button-7", "b", 800, 1, name="second.csv")
    assert list(api._current_file_upload_states) == ["a"]
    assert refused == [("second.csv", 800)]
    # Another client has its own budget.
    _start(api, "button-7", "c", 800, 1, client="other")
    assert sorted(api._current_file_upload_states) == ["a", "c"]
    upload_guard.forget(h)


def test_a_wellformed_upload_within_the_limit_completes():
    refused = []
    h = _limited("button-8", 1000, refused)
    api = _Api("button-8")
    _start(api, "button-8", "t8", 6, 2)
    _part(api, "button-8", "t8", 0, b"abc")
    _part(api, "button-8", "t8", 1, b"def")
    assert refused == []
    assert api.finished == [("button-8", b"abcdef")]
    upload_guard.forget(h)


def test_a_button_whose_tab_closed_accepts_nothing():
    refused = []
    h = _limited("gone", 1000, refused)
    upload_guard.forget(h)
    api = _Api("gone")
    _start(api, "gone", "t9", 10, 1)
    assert api._current_file_upload_states == {}
