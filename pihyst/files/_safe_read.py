"""Reading the files pihyst opens: regular files only, a size cap on the bytes read, safe JSON.

Every file the project reads (data tables, model files, workbench sessions) goes through
:func:`read_bytes`, and every JSON document through :func:`parse_json`, so a bad input is a
one-line :class:`~pihyst.errors.PihystError` (of the caller's subclass), never a hang, a
memory blow-up or a traceback:

- devices (``/dev/zero``, ``/dev/urandom``), FIFOs, sockets, folders and dangling links are
  refused before reading; the file is opened with ``O_NONBLOCK`` so a FIFO can never block,
  and the opened descriptor is checked again (the path may change between the two checks);
- at most ``max_bytes + 1`` bytes are ever read, so the cap holds whatever ``stat`` said;
- JSON nested deeper than ``max_depth`` and integers longer than ``max_number_digits`` digits
  are refused with a message (no ``RecursionError``, no "Exceeds the limit (4300 digits)"),
  and so are the non-JSON constants ``NaN`` and ``Infinity``;
- a key that appears twice in one object is refused with its name and the object's path
  (``json`` would keep the last one silently, so a document could say two things at once).
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path
from typing import Any

from ..errors import PihystError

MAX_DEPTH = 64
MAX_NUMBER_DIGITS = 300  # 10**300 still converts to a float (the limit is about 1.8e308)

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISSOCK, "a socket"),
)
# A JSON string (with its escapes) or one bracket: the only tokens that matter for nesting.
_TOKENS = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"|[\[\]{}]', re.DOTALL)  # unrolled: fast on long strings


def _not_regular(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _mb(n: int) -> str:
    if n % 2**20 == 0:
        return f"{n // 2**20} MB"
    return f"{n / 2**20:.1f} MB" if n >= 2**20 else f"{n} bytes"


def check_size(data: bytes, *, what: str, max_bytes: int, error: type[PihystError] = PihystError,
               hint: str = "") -> bytes:
    """``data`` if it is at most ``max_bytes`` long, else ``error`` naming the size and the limit."""
    if len(data) > max_bytes:
        raise error(f"{what} is {_mb(len(data))}; the limit is {_mb(max_bytes)}{hint}")
    return data


def read_bytes(path: str | os.PathLike, *, what: str, max_bytes: int,
               error: type[PihystError] = PihystError, hint: str = "") -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Parameters
    ----------
    path : the file.
    what : how messages name the file (e.g. ``"model file m.json"``).
    max_bytes : the size cap; a file with more bytes than this is refused (its bytes are
        counted while reading, so a file that grows or lies about its size is refused too).
    error : the :class:`~pihyst.errors.PihystError` subclass to raise.
    hint : appended to the over-the-cap message (e.g. ``". Decimate or trim the record"``).

    Raises
    ------
    error
        The path is missing, a dangling link, a folder, a device, a FIFO or a socket,
        unreadable, or over the cap.
    """
    path = Path(path)
    try:
        st = os.stat(path)  # follows links: what would actually be read
    except FileNotFoundError:
        if os.path.lexists(path):
            raise error(f"cannot read {what}: {path} is a link to a missing file") from None
        raise error(f"cannot read {what}: {path} does not exist") from None
    except OSError as e:
        raise error(f"cannot read {what}: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"cannot read {what}: {path} is {_not_regular(st.st_mode)}, not a regular file")
    if st.st_size > max_bytes:
        raise error(f"{what} is {_mb(st.st_size)}; the limit is {_mb(max_bytes)}{hint}")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) \
        | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        raise error(f"cannot read {what}: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # replaced between the stat and the open
            raise error(f"cannot read {what}: {path} is {_not_regular(st.st_mode)}, not a regular file")
        chunks, total = [], 0
        while total <= max_bytes:
            try:
                chunk = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            except OSError as e:
                raise error(f"cannot read {what}: {e.strerror or e}") from None
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    finally:
        os.close(fd)
    if total > max_bytes:
        raise error(f"{what} is over the limit of {_mb(max_bytes)}{hint}")
    return b"".join(chunks)


def decode_text(data: bytes | str, *, what: str, error: type[PihystError] = PihystError) -> str:
    """UTF-8 text (a leading byte-order mark is dropped); ``error`` for anything else."""
    if isinstance(data, str):
        return data
    try:
        return bytes(data).decode("utf-8-sig")
    except UnicodeDecodeError:
        raise error(f"{what} is not a text file (it is not valid UTF-8)") from None


def read_text(path: str | os.PathLike, *, what: str, max_bytes: int,
              error: type[PihystError] = PihystError, hint: str = "") -> str:
    """:func:`read_bytes` decoded as UTF-8."""
    return decode_text(read_bytes(path, what=what, max_bytes=max_bytes, error=error, hint=hint),
                       what=what, error=error)


def nesting_depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON text, found without recursion.

    Brackets inside strings do not count. Malformed text gets a depth too (it is refused by
    the parser afterwards).
    """
    depth = deepest = 0
    for m in _TOKENS.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
        elif c in "]}":
            depth -= 1
    return deepest


class _DuplicateKey(Exception):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    d = dict(pairs)
    if len(d) != len(pairs):
        seen = set()
        for k, _ in pairs:
            if k in seen:
                raise _DuplicateKey(k)
            seen.add(k)
    return d


class _Pairs(list):
    """An object's (key, value) pairs as parsed, repeats kept (to find where a key repeats)."""


def _find_duplicate(text: str) -> tuple[str, str] | None:
    """The path of the first object (in document order) with a repeated key, and that key.

    Only called once a repeat is known: the text is parsed again keeping every pair and the
    tree is walked without recursion.
    """
    tree = json.loads(text, object_pairs_hook=_Pairs, parse_constant=float, parse_int=float)
    stack: list[tuple[str, Any]] = [("", tree)]
    while stack:
        path, node = stack.pop()
        children = []
        if isinstance(node, _Pairs):
            seen = set()
            for k, v in node:
                if k in seen:
                    return path, k
                seen.add(k)
                step = k if _PLAIN_KEY.match(k) else f"[{_show(k)}]"
                children.append((f"{path}.{step}" if path and step[0] != "[" else path + step, v))
        elif isinstance(node, list):
            children = [(f"{path}[{i}]", v) for i, v in enumerate(node) if isinstance(v, list)]
        stack.extend(reversed(children))
    return None


_PLAIN_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,39}\Z")


def _show(key: str) -> str:
    """A key for a one-line message: quoted, escaped (no newline gets through), at most 40 characters."""
    shown = json.dumps(key[:40])
    return shown if len(key) <= 40 else shown[:-1] + '..."'


def parse_json(text: str | bytes, *, what: str, error: type[PihystError] = PihystError,
               max_depth: int = MAX_DEPTH, max_number_digits: int = MAX_NUMBER_DIGITS) -> Any:
    """Parse strict JSON, answering every malformed or abusive document with ``error``.

    Parameters
    ----------
    text : the document (bytes are decoded as UTF-8).
    what : how messages name the document.
    error : the :class:`~pihyst.errors.PihystError` subclass to raise.
    max_depth : deepest nesting of arrays and objects accepted.
    max_number_digits : longest integer accepted (in digits); longer ones are refused
        instead of reaching Python's 4300-digit conversion limit.

    Examples
    --------
    >>> parse_json('{"a": [1, 2]}', what="doc")
    {'a': [1, 2]}
    >>> parse_json("[" * 100 + "]" * 100, what="doc")
    Traceback (most recent call last):
    ...
    pihyst.errors.PihystError: doc is nested 100 levels deep; at most 64 are allowed
    """
    text = decode_text(text, what=what, error=error)
    depth = nesting_depth(text)
    if depth > max_depth:
        raise error(f"{what} is nested {depth} levels deep; at most {max_depth} are allowed")

    def parse_int(s: str) -> int:
        if len(s.lstrip("-")) > max_number_digits:
            raise error(f"{what} holds an integer of {len(s.lstrip('-'))} digits; at most "
                        f"{max_number_digits} are allowed")
        return int(s)

    def parse_constant(s: str):
        raise error(f"{what} holds {s}, which is not JSON: write a finite number or null")

    try:
        return json.loads(text, parse_int=parse_int, parse_constant=parse_constant,
                          object_pairs_hook=_unique_keys)
    except _DuplicateKey as e:
        path, key = _find_duplicate(text) or ("", e.key)
        where = f"in {path}" if path else "at the top level"
        raise error(f"{what} has the key {_show(key)} twice {where}; each key may appear once") from None
    except json.JSONDecodeError as e:
        raise error(f"{what} is not valid JSON (line {e.lineno}, column {e.colno}): {e.msg}") from None
    except RecursionError:
        raise error(f"{what} is nested too deeply to read") from None
    except PihystError:
        raise
    except ValueError as e:  # e.g. a number Python cannot convert
        raise error(f"{what} holds a value that cannot be read: {e}") from None


def read_json(path: str | os.PathLike, *, what: str, max_bytes: int,
              error: type[PihystError] = PihystError, max_depth: int = MAX_DEPTH,
              max_number_digits: int = MAX_NUMBER_DIGITS) -> Any:
    """:func:`read_bytes` then :func:`parse_json` (for model files, sessions, experiment specs)."""
    raw = read_bytes(path, what=what, max_bytes=max_bytes, error=error)
    return parse_json(raw, what=what, error=error, max_depth=max_depth,
                      max_number_digits=max_number_digits)
