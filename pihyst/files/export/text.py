"""Outside text written into exported files as text, never as code or a formula.

A model's unit labels, a record's column headers and a file name come from users and from
files; an exported C header pastes them into comments, a CSV file into cells. The helpers here
are the only way such a string enters an exported file:

- :func:`c_comment` for text inside a ``/* ... */`` comment: printable ASCII only (anything
  else is written as ``\\uXXXX``), no line breaks, and never ``*/``, ``/*`` or a trigraph, so it
  cannot end the comment, start a new line of code or hide a ``#`` directive;
- :func:`c_string` for a C string literal: every byte outside printable ASCII, every quote and
  backslash escaped, so it cannot end the string;
- :func:`csv_text` for a CSV text cell: one line, and a cell that a spreadsheet would read as a
  formula (it begins with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return) is prefixed with
  an apostrophe. Numbers are written by the CSV writer as numbers and never pass through here.

>>> c_comment("um */ int x; /*")
'um * / int x; / *'
>>> c_string('a"b\\\\c')
'"a\\\\"b\\\\\\\\c"'
>>> csv_text("=HYPERLINK(\\"x\\")")
'\\'=HYPERLINK("x")'
"""

from __future__ import annotations

_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def _printable_ascii(s: str) -> str:
    out = []
    for c in str(s):
        o = ord(c)
        if c in "\r\n\t\f\v":
            out.append(" ")
        elif 0x20 <= o < 0x7F:
            out.append(c)
        else:
            out.append(f"\\u{o:04X}" if o <= 0xFFFF else f"\\U{o:08X}")
    return "".join(out)


def c_comment(s: object) -> str:
    """``s`` as text that is safe inside a C block comment (one line, no ``*/``)."""
    t = _printable_ascii(str(s))
    while "*/" in t or "/*" in t or "??" in t:
        t = t.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")
    return t


def c_string(s: object) -> str:
    """``s`` as a double-quoted C string literal (UTF-8 bytes, escaped: it cannot end early)."""
    out = []
    for b in str(s).encode("utf-8", "backslashreplace"):
        c = chr(b)
        if c in '"\\':
            out.append("\\" + c)
        elif 0x20 <= b < 0x7F and c != "?":
            out.append(c)
        else:
            out.append(f"\\{b:03o}")  # octal: at most three digits, never swallows what follows
    return '"' + "".join(out) + '"'


def csv_text(s: object) -> str:
    """``s`` as one line of CSV text that no spreadsheet runs as a formula."""
    t = " ".join(str(s).encode("utf-8", "backslashreplace").decode("utf-8").splitlines())
    t = "".join(" " if ord(c) < 0x20 or ord(c) == 0x7F else c for c in t)
    return "'" + t if t.startswith(_FORMULA_START) else t
