"""Output paths that never destroy (pihyst.files), and the result folders of experiments."""

import os
import socket
import stat

import pytest

from pihyst.files._outputs import OutputError, check_output, new_result_folder, write_output
from pihyst.files.modelfile import write_atomic


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield 0o027
    os.umask(old)


@pytest.fixture
def things(tmp_path):
    """A folder holding one of each kind of path an output must not destroy."""
    (tmp_path / "input.csv").write_text("1,2\n")
    (tmp_path / "kept.json").write_text("precious\n")
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "folder").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "kept.json")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    os.link(tmp_path / "input.csv", tmp_path / "hardlink.csv")
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(tmp_path / "sock"))
    yield tmp_path
    s.close()


def _listing(folder):
    return {p.name: (stat.S_IFMT(os.lstat(p).st_mode), p.read_bytes() if p.is_file() and not p.is_symlink()
                     else None) for p in folder.iterdir()}


@pytest.mark.parametrize("name, kind", [("fifo", "FIFO"), ("folder", "a folder"), ("link", "symbolic link"),
                                        ("dangling", "symbolic link"), ("sock", "socket")])
def test_not_a_regular_file_is_refused_even_with_force(things, name, kind):
    before = _listing(things)
    with pytest.raises(OutputError, match=kind):
        write_output(things / name, "new", force=True)
    assert _listing(things) == before  # nothing replaced, no temporary file left


def test_a_device_is_refused(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("making a device node needs root")
    os.mknod(tmp_path / "null", 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    with pytest.raises(OutputError, match="character device"):
        write_output(tmp_path / "null", "new", force=True)
    with pytest.raises(OutputError, match="character device"):
        write_atomic(tmp_path / "null", "new")
    assert stat.S_ISCHR(os.lstat(tmp_path / "null").st_mode)


@pytest.mark.parametrize("name", ["input.csv", "hardlink.csv", "./folder/../input.csv"])
def test_the_input_itself_is_refused_even_with_force(things, name):
    with pytest.raises(OutputError, match="reads"):
        write_output(things / name, "model", inputs=[things / "input.csv"], force=True)
    assert (things / "input.csv").read_text() == "1,2\n"


def test_the_input_through_a_symlink_is_refused(things):
    (things / "in-link").symlink_to(things / "input.csv")
    with pytest.raises(OutputError, match="reads"):
        write_output(things / "input.csv", "model", inputs=[things / "in-link"], force=True)
    assert (things / "input.csv").read_text() == "1,2\n"


def test_an_existing_regular_file_needs_force_and_keeps_its_mode(things):
    with pytest.raises(OutputError, match="--force"):
        write_output(things / "kept.json", "new")
    assert (things / "kept.json").read_text() == "precious\n"
    os.chmod(things / "kept.json", 0o600)
    write_output(things / "kept.json", "new", force=True)
    assert (things / "kept.json").read_text() == "new"
    assert stat.S_IMODE(os.stat(things / "kept.json").st_mode) == 0o600


def test_a_new_file_follows_the_umask(tmp_path, umask_027):
    write_output(tmp_path / "new.json", "x")
    assert stat.S_IMODE(os.stat(tmp_path / "new.json").st_mode) == 0o640
    write_atomic(tmp_path / "atomic.json", "x")
    assert stat.S_IMODE(os.stat(tmp_path / "atomic.json").st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["atomic.json", "new.json"]


def test_a_path_that_appears_while_writing_is_not_replaced(tmp_path, monkeypatch):
    from pihyst.files import _outputs as outputs
    real = outputs._temporary

    def and_meanwhile(path, data, mode):
        tmp = real(path, data, mode)
        path.write_text("someone else's\n")  # created between the check and the rename
        return tmp

    monkeypatch.setattr(outputs, "_temporary", and_meanwhile)
    with pytest.raises(OutputError, match="appeared"):
        write_output(tmp_path / "new.json", "mine")
    assert (tmp_path / "new.json").read_text() == "someone else's\n"
    assert [p.name for p in tmp_path.iterdir()] == ["new.json"]


def test_missing_folder_and_empty_path_are_clear(tmp_path):
    with pytest.raises(OutputError, match="existing folder"):
        check_output(tmp_path / "no" / "x.json")
    with pytest.raises(OutputError, match="empty path"):
        check_output("")
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match="existing folder"):
        check_output(tmp_path / "f" / "x.json")


def test_unencodable_text_is_a_clear_error(tmp_path):
    with pytest.raises(OutputError, match=r"\\udcff"):
        write_output(tmp_path / "x.h", "unit \udcff")
    assert list(tmp_path.iterdir()) == []


def _fill(tmp):
    (tmp / "table.csv").write_text("a\n1\n")


def test_result_folder_never_replaces_what_exists(tmp_path, umask_027):
    results = tmp_path / "results"
    (results / "thesis").mkdir(parents=True)
    (results / "thesis" / "chapter1.tex").write_text("years of work")
    (results / "notes.txt").write_text("notes")
    first = new_result_folder(results, "table1", _fill)
    second = new_result_folder(results, "table1", _fill)
    assert first.parent == results and second.parent == results and first != second
    assert first.name.startswith("table1-") and second.name.startswith("table1-")
    assert (results / "thesis" / "chapter1.tex").read_text() == "years of work"
    assert (results / "notes.txt").read_text() == "notes"
    assert sorted(p.name for p in results.iterdir()) == sorted(["thesis", "notes.txt", first.name,
                                                                second.name])
    assert (first / "table.csv").read_text() == "a\n1\n"
    assert stat.S_IMODE(os.stat(first).st_mode) == 0o750
    assert stat.S_IMODE(os.stat(first / "table.csv").st_mode) == 0o640


def test_result_folder_new_path_is_created_with_its_parents(tmp_path, umask_027):
    out = new_result_folder(tmp_path / "a" / "b", "table1", _fill)
    assert out == tmp_path / "a" / "b" and (out / "table.csv").exists()
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o750
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]


@pytest.mark.parametrize("kind", ["file", "fifo", "dangling", "file-parent"])
def test_result_folder_refuses_what_is_not_a_folder(tmp_path, kind):
    target = tmp_path / "out"
    if kind == "file":
        target.write_text("keep")
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "dangling":
        target.symlink_to(tmp_path / "nowhere")
    else:
        target.write_text("keep")
        target = target / "sub"
    before = _listing(tmp_path)
    with pytest.raises(OutputError, match=r"nothing was written|must be under a folder"):
        new_result_folder(target, "table1", _fill)
    assert _listing(tmp_path) == before


def test_a_failed_fill_leaves_nothing(tmp_path):
    (tmp_path / "keep.txt").write_text("x")

    def broken(tmp):
        (tmp / "half.csv").write_text("1")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        new_result_folder(tmp_path, "table1", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        new_result_folder(tmp_path / "new", "table1", broken)
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]
