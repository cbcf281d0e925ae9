"""Text from outside shown on the page as text, never as markup.

viser renders every markdown element (and the status line) as markdown with raw HTML allowed,
so a file name, a column header, a session's description, a model's unit or an error message
that contains ``<iframe srcdoc=...>``, ``<style>`` or ``[x](javascript:...)`` would become part
of the page. Every string that did not come from this package's own source goes through
:func:`text` before it reaches a markdown element, and through :func:`plot_text` before it
reaches a Plotly title, axis label, legend entry or hover text. Both are the only escaping the
app has; the panels call them, never their own replacements. Notifications are plain text in
viser's client (Mantine renders their title and body as text), so they take :func:`plain`.

>>> text("<iframe srcdoc='x'>")
'&#60;iframe srcdoc&#61;&#39;x&#39;&#62;'
>>> plot_text("V <b>x</b> & y")
'V &lt;b&gt;x&lt;/b&gt; &amp; y'
"""

from __future__ import annotations

import unicodedata

#: Characters that mean something to markdown (CommonMark and GitHub's extensions), to HTML,
#: or to the math renderer; each is written as a numeric character reference, which markdown
#: shows as the literal character and never parses.
_MARKUP = frozenset("\\`*_{}[]()#+-.!|<>&\"'~=:$^@%/;")
#: Longest outside string shown in one place; the rest is cut with an ellipsis.
MAX_CHARS = 300


def _clean(s: object, max_chars: int) -> str:
    """``s`` as one line of printable text: control and format characters, lone surrogates and
    line breaks become spaces, runs of spaces one space, at most ``max_chars`` characters."""
    out = []
    for c in str(s):
        cat = unicodedata.category(c)
        out.append(" " if (cat[0] in "CZ" and c != " ") or cat == "Cs" else c)
    one = " ".join("".join(out).split())
    return one if len(one) <= max_chars else one[: max_chars - 1] + "…"


def text(s: object, *, max_chars: int = MAX_CHARS) -> str:
    """``s`` escaped for a viser markdown element: shown exactly as written, one line."""
    return "".join(f"&#{ord(c)};" if c in _MARKUP else c for c in _clean(s, max_chars))


def plain(s: object, *, max_chars: int = MAX_CHARS) -> str:
    """``s`` for an element viser shows as plain text (a notification's title and body): one
    line of printable characters, nothing escaped, since entities would show literally there."""
    return _clean(s, max_chars)


def plot_text(s: object, *, max_chars: int = MAX_CHARS) -> str:
    """``s`` escaped for Plotly's text (titles, axis labels, legend, hover): Plotly reads a
    few HTML tags and entities in them, so ``&``, ``<`` and ``>`` are written as entities."""
    return (_clean(s, max_chars).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;"))
