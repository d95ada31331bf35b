"""The body-file scanner: text -> tokens, one statement per line (thesis §5.2, App. B.2).

Lexical rules (docs/design.md §2):

* Lines end with ``\\n`` (a ``\\r`` before it, i.e. CRLF, is whitespace). Whitespace is
  ASCII space, tab, ``\\r``, ``\\f`` and ``\\v``; every other character is part of a token.
* ``,`` ``;`` and ``#`` are tokens of their own, so ``1.0,0.0`` and ``1.0 , 0.0`` scan the
  same; every other maximal run of characters is one token.
* App. B.2: ``#`` starts a comment only when nothing but whitespace precedes it on its
  line; such a line (like a blank line) yields no tokens at all. Anywhere else ``#`` is an
  ordinary token, which the parser then rejects (``basesegment 4  # x`` is an error).
* Numbers follow §5.2's EBNF: ``INT = [+|-] digits`` and ``REAL = [+|-] digits "." digits``
  (ASCII digits only). Anything else is a ``WORD``: keywords and junk alike; the parser
  decides which words it wants.

Every line that has tokens ends with an ``EOL`` token whose column is just past the
line's last token (the column rule for "something is missing at the end of the line").
The stream ends with one ``EOF`` token at line ``n_lines + 1``, column 1, where
``n_lines`` counts the lines of the text (a final line without ``\\n`` counts too), so an
empty text has its ``EOF`` at 1:1.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import NamedTuple

INT = "INT"
REAL = "REAL"
WORD = "WORD"
COMMA = ","
SEMICOLON = ";"
HASH = "#"
EOL = "EOL"
EOF = "EOF"

_TOKEN = re.compile(r"[,;#]|[^ \t\r\f\v,;#]+")
_INT = re.compile(r"[+-]?[0-9]+")
_REAL = re.compile(r"[+-]?[0-9]+\.[0-9]+")
_WHITESPACE = " \t\r\f\v"


class Token(NamedTuple):
    """One token: its kind (``INT``, ``REAL``, ``WORD``, ``,``, ``;``, ``#``, ``EOL``,
    ``EOF``), its text, and the 1-based line and column of its first character."""

    kind: str
    text: str
    line: int
    column: int


def classify(text: str) -> str:
    """The kind of one non-whitespace token text (§5.2: INT, REAL; else WORD)."""
    if text in (COMMA, SEMICOLON, HASH):
        return text
    if _INT.fullmatch(text):
        return INT
    if _REAL.fullmatch(text):
        return REAL
    return WORD


def scan(text: str) -> Iterator[Token]:
    """Yield the tokens of ``text`` line by line, each non-empty line closed by ``EOL``,
    the whole closed by ``EOF`` (see the module docstring for the rules)."""
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()  # the text ends with "\n" (or is empty): no extra line
    for number, line in enumerate(lines, start=1):
        if line.lstrip(_WHITESPACE).startswith(HASH):
            continue  # App. B.2: a comment line
        end = 0
        for match in _TOKEN.finditer(line):
            yield Token(classify(match.group()), match.group(), number, match.start() + 1)
            end = match.end()
        if end:
            yield Token(EOL, "", number, end + 1)
    yield Token(EOF, "", len(lines) + 1, 1)
