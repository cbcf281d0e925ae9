"""pihyst.files: regular files only, the cap on the bytes read, strict JSON with limits; and the
linear-time eq. 13 (invert_play) against the printed formula."""

from __future__ import annotations

import os
import socket
import threading

import numpy as np
import pytest

import pihyst
from pihyst.errors import DataError, ModelFileError, PihystError
from pihyst.files import _safe_read as pio
from pihyst.files._tables import check_usable, load_record, read_table
from pihyst.model._modified import invert_play


def test_regular_file_is_read(tmp_path):
    p = tmp_path / "a.txt"
    p.write_bytes(b"hello")
    assert pio.read_bytes(p, what="a", max_bytes=5) == b"hello"
    with pytest.raises(PihystError, match="a is 5 bytes; the limit is 4 bytes"):
        pio.read_bytes(p, what="a", max_bytes=4)


def test_devices_fifos_folders_and_dangling_links_are_refused(tmp_path):
    zero = tmp_path / "zero.csv"
    zero.symlink_to("/dev/zero")
    with pytest.raises(DataError, match="a character device, not a regular file"):
        read_table(zero)
    rnd = tmp_path / "random.json"
    rnd.symlink_to("/dev/urandom")
    with pytest.raises(ModelFileError, match="character device"):
        pihyst.load(rnd)
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    with pytest.raises(DataError, match="named pipe"):
        read_table(fifo)
    with pytest.raises(DataError, match="a folder"):
        read_table(tmp_path)
    dangling = tmp_path / "gone.json"
    dangling.symlink_to(tmp_path / "nothing-here")
    with pytest.raises(ModelFileError, match="a link to a missing file"):
        pihyst.load(dangling)
    with pytest.raises(DataError, match="does not exist"):
        read_table(tmp_path / "missing.csv")
    sock_path = tmp_path / "s.sock"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock_path))
    try:
        with pytest.raises(DataError, match="a socket"):
            read_table(sock_path)
    finally:
        s.close()


def test_a_fifo_never_blocks_even_when_it_appears_after_the_stat(tmp_path, monkeypatch):
    """The path is checked again on the opened descriptor (O_NONBLOCK: opening cannot block)."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    real_stat = os.stat

    class Regular:
        st_mode = 0o100644
        st_size = 10

    monkeypatch.setattr(pio.os, "stat", lambda p, *a, **k: Regular() if str(p) == str(fifo)
                        else real_stat(p, *a, **k))
    done = threading.Event()
    err = []

    def read():
        try:
            pio.read_bytes(fifo, what="f", max_bytes=100)
        except PihystError as e:
            err.append(str(e))
        done.set()

    threading.Thread(target=read, daemon=True).start()
    assert done.wait(10), "reading a FIFO blocked"
    assert err and "named pipe" in err[0]


def test_cap_is_on_the_bytes_read_not_on_stat(tmp_path, monkeypatch):
    p = tmp_path / "grows.txt"
    p.write_bytes(b"x" * 1000)
    real_fstat = os.fstat

    class Small:
        def __init__(self, st):
            self.st_mode, self.st_size = st.st_mode, 1

    monkeypatch.setattr(pio.os, "stat", lambda q, *a, **k: Small(real_fstat(os.open(q, os.O_RDONLY))))
    with pytest.raises(PihystError, match="over the limit of 100 bytes"):
        pio.read_bytes(p, what="g", max_bytes=100)


def test_parse_json_limits():
    assert pio.parse_json('{"a": ["[", "}"]}', what="d") == {"a": ["[", "}"]}
    assert pio.nesting_depth('["\\"[[[", {"x": []}]') == 3
    with pytest.raises(PihystError, match="nested 100 levels deep; at most 64"):
        pio.parse_json("[" * 100 + "]" * 100, what="d")
    with pytest.raises(PihystError, match="nested 100000 levels"):
        pio.parse_json('{"a":' * 100000 + "1" + "}" * 100000, what="d")
    with pytest.raises(PihystError, match="an integer of 5000 digits; at most 300"):
        pio.parse_json("[" + "7" * 5000 + "]", what="d")
    with pytest.raises(PihystError, match="NaN, which is not JSON"):
        pio.parse_json("[NaN]", what="d")
    with pytest.raises(PihystError, match="Infinity"):
        pio.parse_json('{"a": -Infinity}', what="d")
    with pytest.raises(PihystError, match="not valid JSON"):
        pio.parse_json('{"a": ', what="d")
    with pytest.raises(PihystError, match="not a text file"):
        pio.parse_json(b"\xff\xfe", what="d")
    assert pio.parse_json("[1e400]", what="d") == [float("inf")]  # finite checks are the schema's


def test_model_file_abuse_is_a_model_file_error(tmp_path):
    p = tmp_path / "m.json"
    good = pihyst.files.modelfile.model_to_dict(pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5]))
    for bad in ('{"a":' * 50000 + "1" + "}" * 50000,
                '{"format": "pihyst-model", "version": ' + "9" * 5000 + "}",
                '{"format": "pihyst-model", "version": 1, "kind": ["modified-pi"]}',
                '{"format": "pihyst-model", "version": 1, "kind": {"a": 1}}'):
        p.write_text(bad)
        with pytest.raises(ModelFileError):
            pihyst.load(p)
    import json
    doc = dict(good, kind=["modified-pi"])
    with pytest.raises(ModelFileError, match='unknown model "kind"'):
        pihyst.files.modelfile.loads(json.dumps(doc))


def test_save_refuses_what_load_refuses(tmp_path, monkeypatch):
    from pihyst.files.modelfile import files
    monkeypatch.setattr(files, "MAX_FILE_BYTES", 2000)
    n = 60
    m = pihyst.ModifiedPI(r=np.linspace(0, 10, n), w=np.full(n, 0.1))
    with pytest.raises(ModelFileError, match="over the 2000 byte limit"):
        pihyst.save(m, tmp_path / "big.json")
    assert not (tmp_path / "big.json").exists()
    small = pihyst.ModifiedPI(r=[0, 1], w=[1.0, 0.5])
    pihyst.save(small, tmp_path / "ok.json")
    assert pihyst.load(tmp_path / "ok.json").r.tolist() == [0.0, 1.0]


def test_check_usable_refuses_overflowing_and_subnormal_scale_values(tmp_path):
    assert check_usable([0.0, 0.0], "x").tolist() == [0.0, 0.0]
    assert check_usable([1.0, 1.0], "x").tolist() == [1.0, 1.0]
    with pytest.raises(DataError, match=r"magnitude 1e\+31 .*over 1e\+30"):
        check_usable([0.0, 1e31], "input column 'u'")
    with pytest.raises(DataError, match="below 1e-200: rescale"):
        check_usable([7.385e-310, 1e-300], "output column 'y'")
    with pytest.raises(DataError, match="non-finite"):
        check_usable([0.0, np.nan], "x")
    csv = tmp_path / "tiny.csv"
    csv.write_text("u,y\n" + "\n".join(f"{i % 7},{(i % 5) * 1e-300}" for i in range(200)))
    with pytest.raises(DataError, match="output column 'y' has values of magnitude"):
        load_record(csv, input_col="u", output_col="y")
    csv.write_text("u,y\n" + "\n".join(f"{i % 7 * 1e300},{i % 5}" for i in range(200)))
    with pytest.raises(DataError, match="input column 'u'"):
        load_record(csv, input_col="u", output_col="y")


def test_row_cap(tmp_path, monkeypatch):
    from pihyst.files import _tables as data
    monkeypatch.setattr(data, "MAX_SAMPLES", 100)
    csv = tmp_path / "long.csv"
    csv.write_text("\n".join(f"{i},{i}" for i in range(101)))
    with pytest.raises(DataError, match="more than 100 data rows; the limit is 100"):
        read_table(csv)


def _invert_play_as_printed(r, w, y0):
    """Eq. 13 term by term (the quadratic form the linear one replaced)."""
    r, w, y0 = (np.asarray(a, dtype=float) for a in (r, w, y0))
    rp = np.array([np.sum(w[: i + 1] * (r[i] - r[: i + 1])) for i in range(r.size)])
    y0p = np.array([np.sum(w[: i + 1]) * y0[i] + np.sum(w[i + 1:] * y0[i + 1:]) for i in range(r.size)])
    return rp, y0p


@pytest.mark.parametrize("n", [1, 2, 3, 7, 40, 300])
def test_invert_play_linear_form_equals_the_printed_formula(n):
    rng = np.random.default_rng(n)
    for signed in (False, True):
        r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 2.0, n - 1))])
        w = rng.uniform(0.01, 1.0, n) * (rng.choice([-1, 1], n) if signed else 1)
        w[0] = 1.5
        y0 = rng.normal(size=n)
        rp, wp, y0p = invert_play(r, w, y0)
        ref_rp, ref_y0p = _invert_play_as_printed(r, w, y0)
        W = np.cumsum(w)
        scale_r = np.max(np.abs(W * r)) + np.max(np.abs(np.cumsum(np.abs(w * r))))
        scale_y = np.max(np.abs(w)) * np.max(np.abs(y0)) * n + 1e-300
        np.testing.assert_allclose(rp, ref_rp, rtol=1e-12, atol=1e-12 * scale_r)
        np.testing.assert_allclose(y0p, ref_y0p, rtol=1e-12, atol=1e-12 * scale_y)
        assert rp[0] == 0.0
        np.testing.assert_array_equal(wp[1:], -w[1:] / (W[1:] * W[:-1]))


def test_invert_play_chapter_example_exactly():
    rp, _wp, y0p = invert_play([0, 1, 2, 3, 4, 5], [-0.2, 0.1, 0.2, 0.2, 0.2, 0.2], [0] * 6)
    ref_rp, ref_y0p = _invert_play_as_printed([0, 1, 2, 3, 4, 5], [-0.2, 0.1, 0.2, 0.2, 0.2, 0.2], [0] * 6)
    np.testing.assert_allclose(rp, ref_rp, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(y0p, ref_y0p)
