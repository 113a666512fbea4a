"""Safe text for error messages: the one place that decides what of a file reaches a terminal.

Campaign files are written by people and by instruments, and their content ends up in error
messages (a cell that is not a number, a header that does not split, a YAML value of the
wrong type). Two things must never happen with such content:

* a huge value (a YAML alias bomb, a 10 MB line, a list of a million items) makes a huge
  message: every quoted value is capped at :data:`QUOTE_LIMIT` characters, ending in "…";
* control characters reach the terminal raw: an ESC from a CSV header could recolour,
  retitle or clear the user's terminal, a CR could hide a line, a bidi override could
  reorder one. They are written as escapes instead (``\\x1b``, ``\\r``, ``\\t``, ``\\u202e``).

Functions
---------
quote(value, limit=QUOTE_LIMIT) -> str
    A value from a file as it appears in a message: ``'text'`` (Python-repr style, so
    ``'12.5abc'``), escaped and capped; non-text values (numbers, lists, mappings read from
    YAML) the same way, without ever building their full ``repr``.
clean(message, line_limit=LINE_LIMIT) -> str
    A whole message made safe for a terminal: every control character but the newline
    (which separates problems) escaped, every line capped at ``line_limit`` characters.
    The campaign reader's :class:`calib.campaign.CampaignError`, the workflow's stage runner
    (``calib.runtime.stage_log.stage``) and the workflow's campaign check (``_campaign_error`` in
    ``workflow/rules/common.smk``) all pass their messages through it.
"""

from __future__ import annotations

import re
from typing import Any

__all__ = ["LINE_LIMIT", "QUOTE_LIMIT", "clean", "excerpt", "quote"]

#: Characters of one quoted value in a message (the rest is replaced by "…").
QUOTE_LIMIT = 200
#: Characters of one line of a message (a safety net: quoted values are capped already).
LINE_LIMIT = 2000
ELLIPSIS = "…"

# C0 controls (but the newline), DEL, C1 controls, the Unicode line and paragraph separators,
# the bidirectional embedding/override/isolate marks (which reorder what a terminal shows), a
# byte-order mark, and lone surrogates (undecodable bytes of a file name; print() refuses them).
_UNSAFE = re.compile("[\x00-\x09\x0b-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069\ufeff\ud800-\udfff]")
_NAMED = {"\t": "\\t", "\r": "\\r"}
# Containers deeper than this are shown as "…" (YAML nesting is limited on reading anyway).
_MAX_DEPTH = 8


def _escape(char: str) -> str:
    if char in _NAMED:
        return _NAMED[char]
    code = ord(char)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def _escape_all(text: str, *, newline: bool) -> str:
    text = _UNSAFE.sub(lambda m: _escape(m.group()), text)
    return text.replace("\n", "\\n") if newline else text


def _cap(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: max(limit - 1, 0)] + ELLIPSIS


def _quote_text(text: str, limit: int) -> str:
    # Python's repr escapes what str.isprintable() refuses (controls, C1, bidi marks) and picks
    # the quote; capping the text first keeps the work bounded for a 100 MB value.
    shown = repr(text[:limit])
    return shown if len(text) <= limit else f"{shown[:-1]}{ELLIPSIS}{shown[-1]}"


class _Budget:
    """Pieces of a bounded representation; takes no more once ``limit`` characters are in."""

    def __init__(self, limit: int) -> None:
        self.limit, self.size, self.cut = limit, 0, False
        self.parts: list[str] = []

    def room(self) -> bool:
        """Whether more may be added (records that something was left out otherwise)."""
        if self.size >= self.limit:
            self.cut = True
        return not self.cut

    def add(self, text: str) -> None:
        if self.room():
            self.parts.append(text)
            self.size += len(text)

    def text(self) -> str:
        joined = "".join(self.parts)
        if self.cut or len(joined) > self.limit:
            return _cap(joined, self.limit) if len(joined) > self.limit else joined + ELLIPSIS
        return joined


def _walk(value: Any, out: _Budget, depth: int) -> None:
    if not out.room():
        return
    if isinstance(value, str):
        out.add(_quote_text(value, max(out.limit - out.size, 8)))
    elif isinstance(value, (dict, list, tuple, set, frozenset)):
        if depth >= _MAX_DEPTH:
            out.add(ELLIPSIS)
            return
        brackets = {dict: "{}", tuple: "()", list: "[]"}.get(type(value), "{}")
        out.add(brackets[0])
        items = value.items() if isinstance(value, dict) else value
        for k, item in enumerate(items):
            if not out.room():
                return
            if k:
                out.add(", ")
            if isinstance(value, dict):
                _walk(item[0], out, depth + 1)
                out.add(": ")
                _walk(item[1], out, depth + 1)
            else:
                _walk(item, out, depth + 1)
        out.add(brackets[1])
    else:
        try:
            text = repr(value)
        except Exception:
            text = f"<{type(value).__name__}>"
        out.add(_escape_all(_cap(text, out.limit), newline=True))


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``value`` (text or anything read from a file) as it may appear in a message.

    Parameters
    ----------
    value : object
        Usually text (a cell, a header field, a key); numbers, lists and mappings (from YAML)
        are shown the same way as their Python ``repr``, but never built in full.
    limit : int
        At most this many characters of the value are shown; a longer value ends in "…".

    Returns
    -------
    str
        ``'text'`` for text (quotes included, Python-repr escapes), the repr of anything else,
        with no control character left and at most about ``limit`` + 3 characters.
    """
    if isinstance(value, str):
        return _quote_text(value, limit)
    out = _Budget(limit)
    _walk(value, out, 0)
    return out.text()


def excerpt(text: str, limit: int = QUOTE_LIMIT) -> str:
    """Text from a file shown without quotes (a header line, a list of names): escaped, capped."""
    return _escape_all(_cap(text, limit), newline=True)


def clean(message: Any, line_limit: int = LINE_LIMIT, *, newlines: bool = True) -> str:
    """A message safe to print on a terminal: control characters escaped, lines capped.

    Newlines are kept (they separate the problems of a message) unless ``newlines`` is False;
    tabs become ``\\t``, ESC ``\\x1b``, CR ``\\r``, a lone surrogate (an undecodable file
    name) ``\\udcxx``, and so on. Each line longer than ``line_limit`` characters is cut and
    ends in "…".
    """
    text = message if isinstance(message, str) else str(message)
    if not newlines:
        return _escape_all(_cap(text, line_limit), newline=True)
    lines = text.replace("\r\n", "\n").split("\n")
    return "\n".join(_escape_all(_cap(line, line_limit), newline=False) for line in lines)
