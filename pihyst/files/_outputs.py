"""Where the command line writes: output paths that never destroy what the user had.

Two kinds of output, one rule: nothing that exists is deleted, moved aside, hidden or written
through, unless the user asked for exactly that.

- An output **file** (``-o`` of ``fit``, ``apply``, ``invert``, ``export``) is written with
  :func:`write_output`. A new path is created; an existing regular file is replaced only with
  ``force=True`` (the command line's ``--force``); the input file itself (the same file through
  any name: a symbolic or hard link, a relative path) is refused even then, and so is anything
  that is not a regular file (a folder, a symbolic link, a device, a FIFO, a socket). The text is
  written to a temporary file beside the target and moved into place in one step, so a crash
  leaves the old file or the new one, and a new path is claimed without replacing a file that
  appeared meanwhile.
- An output **folder** (``experiment -o DIR``) is made with :func:`new_result_folder`: ``DIR``
  itself when it does not exist, else a new subfolder ``DIR/NAME-YYYYmmdd-HHMMSS[-n]`` of the
  existing folder; never a replacement of anything.

Files and folders get the permissions the user's umask gives (as ``touch`` and ``mkdir`` do),
not the private 0600/0700 of Python's temporary files.
"""

from __future__ import annotations

import errno
import os
import shutil
import stat
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import PihystError

__all__ = [
    "OutputError",
    "check_output",
    "file_mode",
    "folder_mode",
    "new_result_folder",
    "write_output",
]


class OutputError(PihystError):
    """An output path that would destroy or write through something the user has."""


_KIND = (
    (stat.S_ISREG, "a regular file"),
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISLNK, "a symbolic link"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)

_umask_lock = threading.Lock()


def _umask() -> int:
    """The process's umask, read without changing it where the system allows."""
    try:  # Linux: reading it here leaves it alone for other threads creating files meanwhile
        with open("/proc/self/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _umask_lock:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def file_mode() -> int:
    """Permission bits of a new file under the user's umask (0644 for the usual 022)."""
    return 0o666 & ~_umask()


def folder_mode() -> int:
    """Permission bits of a new folder under the user's umask (0755 for the usual 022)."""
    return 0o777 & ~_umask()


def _shown(path: str | os.PathLike) -> str:
    # A name from argv may carry undecodable bytes (lone surrogates): show them escaped.
    return repr(os.fspath(path)).encode("ascii", "backslashreplace").decode("ascii")


def _kind(mode: int) -> str:
    for test, name in _KIND:
        if test(mode):
            return name
    return "not a regular file"


def _what(path: str | os.PathLike) -> str:
    """What ``path`` itself is (a symbolic link is named as one, not as what it points to)."""
    return _kind(os.lstat(path).st_mode)


def _same_file(st: os.stat_result, inputs: Iterable[str | os.PathLike | None]) -> str | os.PathLike | None:
    for p in inputs:
        if p is None:
            continue
        try:
            other = os.stat(p)
        except OSError:
            continue
        if (st.st_dev, st.st_ino) == (other.st_dev, other.st_ino):
            return p
    return None


def check_output(
    path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike | None] = (), force: bool = False,
    option: str = "-o",
) -> os.stat_result | None:
    """Refuse an output path that would destroy something; returns its ``lstat`` (``None`` if new).

    Parameters
    ----------
    path : the output file.
    inputs : the files the command reads; writing over one of them is refused even with ``force``.
    force : allow replacing an existing regular file.
    option : the option that named ``path``, for the messages.

    Raises
    ------
    OutputError
        ``path`` is empty, is one of ``inputs``, is not a regular file, exists without ``force``,
        or its folder does not exist.
    """
    if not os.fspath(path):
        raise OutputError(f"`{option}` must name a file; got an empty path")
    inputs = tuple(inputs)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        folder = os.path.dirname(os.fspath(path)) or "."
        if not os.path.isdir(folder):
            raise OutputError(
                f"`{option}` must be in an existing folder; {_shown(folder)} is not one"
            ) from None
        return None
    except NotADirectoryError:
        raise OutputError(f"`{option}` must be in an existing folder; got {_shown(path)}") from None
    if stat.S_ISREG(st.st_mode):
        same = _same_file(st, inputs)
        if same is not None:
            alias = ("" if os.fspath(same) == os.fspath(path)
                     else f" (the input {_shown(same)} under another name)")
            raise OutputError(
                f"`{option}` must not be a file this command reads; got {_shown(path)}{alias}: "
                "write to another path"
            )
        if not force:
            raise OutputError(
                f"`{option}` must be a new path; {_shown(path)} exists: give --force to replace it, "
                "or another path"
            )
        return st
    raise OutputError(
        f"`{option}` must be a new path or a regular file; {_shown(path)} is {_kind(st.st_mode)}"
    )


def _temporary(path: Path, data: bytes, mode: int) -> str:
    """``data`` in a new temporary file beside ``path`` (``.<name>.<random>.tmp``), synced."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, mode)  # mkstemp creates 0600
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def _encoded(text: str | bytes, path: Path) -> bytes:
    if isinstance(text, bytes):
        return text
    try:
        return text.encode("utf-8")
    except UnicodeEncodeError as e:
        bad = text[e.start : e.end].encode("ascii", "backslashreplace").decode("ascii")
        raise OutputError(
            f"the text for {_shown(path)} must be valid Unicode; it holds {bad} (undecodable bytes "
            "in a name or unit given to pihyst): correct that name or unit"
        ) from None


def write_output(
    path: str | os.PathLike, text: str | bytes, *, inputs: Iterable[str | os.PathLike | None] = (),
    force: bool = False, option: str = "-o",
) -> Path:
    """Write ``text`` to a new file, or over a regular file with ``force``, never destroying.

    See :func:`check_output` for what is refused. The text goes to a temporary file in the same
    folder first. A new path is then claimed with a hard link, which fails rather than replace a
    file that appeared meanwhile; a replaced file keeps its permission bits.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    inputs = tuple(inputs)
    st = check_output(path, inputs=inputs, force=force, option=option)
    data = _encoded(text, path)
    mode = stat.S_IMODE(st.st_mode) if st is not None else file_mode()
    tmp = _temporary(path, data, mode)
    try:
        if st is None:
            _claim(tmp, path, option)
        else:
            # Checked again just before the swap, so a path changed into a link meanwhile is kept.
            check_output(path, inputs=inputs, force=True, option=option)
            os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path


def _claim(tmp: str, path: Path, option: str) -> None:
    """Give ``tmp``'s file the name ``path`` only if nothing has that name."""
    try:
        os.link(tmp, path, follow_symlinks=False)
    except FileExistsError:
        raise OutputError(
            f"`{option}` must be a new path; {_shown(path)} appeared while pihyst was writing it: "
            "nothing was replaced, run again with another path"
        ) from None
    except OSError as e:
        if e.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK, errno.ENOSYS):
            raise
        # A file system without hard links: claim the name exclusively, then swap the text in.
        try:
            os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        except FileExistsError:
            raise OutputError(
                f"`{option}` must be a new path; {_shown(path)} appeared while pihyst was writing it"
            ) from None
        os.replace(tmp, path)


def _stamp() -> str:
    return time.strftime("%Y%m%d-%H%M%S")


def check_result_folder(path: str | os.PathLike, *, option: str = "-o") -> None:
    """Refuse, before any work, a result folder path that names something other than a folder.

    A missing path is fine (it will be created, with its missing parents); so is an existing
    folder (a new subfolder is made in it) or a symbolic link to one.
    """
    if not os.fspath(path):
        raise OutputError(f"`{option}` must name a folder; got an empty path")
    p = Path(path)
    if p.is_dir():
        return
    if os.path.lexists(p):
        raise OutputError(
            f"`{option}` must be a folder or a new path; {_shown(p)} is {_what(p)}: nothing was written"
        )
    for parent in p.parents:
        if os.path.lexists(parent):
            if not parent.is_dir():
                raise OutputError(f"`{option}` must be under a folder; {_shown(parent)} is {_what(parent)}")
            break


def new_result_folder(
    path: str | os.PathLike, name: str, fill: Callable[[Path], None], *, option: str = "-o",
) -> Path:
    """Fill a new folder with results and give it a name nothing has; returns that name.

    The folder is ``path`` when ``path`` does not exist (its missing parents are created), else
    ``path/NAME-YYYYmmdd-HHMMSS`` (then ``-2``, ``-3``, ... if taken) inside the existing folder.
    ``fill(tmp)`` writes the files into a temporary folder in the same place, which is renamed
    to the new name when it is complete; a failure removes the temporary folder and leaves
    everything else as it was.
    """
    check_result_folder(path, option=option)
    base = Path(path)
    into_existing = base.is_dir()
    where = base if into_existing else base.parent
    if not into_existing:
        where.mkdir(parents=True, exist_ok=True, mode=folder_mode())
    tmp = Path(tempfile.mkdtemp(dir=where, prefix=f".{name if into_existing else base.name}.",
                                suffix=".tmp"))
    try:
        os.chmod(tmp, folder_mode())  # mkdtemp creates 0700
        fill(tmp)
        for f in tmp.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        if not into_existing and _rename_new(tmp, base):
            return base
        # DIR exists (or appeared meanwhile): a new subfolder of it.
        parent = base
        if not into_existing:
            check_result_folder(base, option=option)
            moved = base / tmp.name
            os.rename(tmp, moved)
            tmp = moved
        stamp = f"{name}-{_stamp()}"
        for n in range(1, 10_000):
            target = parent / (stamp if n == 1 else f"{stamp}-{n}")
            if _rename_new(tmp, target):
                return target
        raise OutputError(f"`{option}`: no free subfolder name {stamp}-N in {_shown(parent)}")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _rename_new(src: Path, dst: Path) -> bool:
    """Rename the folder ``src`` to ``dst`` if ``dst`` does not exist; whether it was renamed."""
    if os.path.lexists(dst):
        return False
    try:
        # rename(2) would replace an empty folder that appeared since the check; that loses
        # nothing, and a non-empty folder or a file makes it fail instead.
        os.rename(src, dst)
    except OSError as e:
        if e.errno in (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR, errno.EISDIR):
            return False
        raise
    return True
