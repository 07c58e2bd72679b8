"""A source text with its name, turning spans into locations for messages."""

from __future__ import annotations

import re
from bisect import bisect_right
from collections.abc import Iterator
from dataclasses import dataclass, field

from strips_apprentice.errors import SourceLocation
from strips_apprentice.model.span import Span

# the words of the language as far as pointing at one goes: parentheses, names, and comments to skip
_WORD = re.compile(r";[^\n]*|[()]|[^\s();]+")


def shorten(text: str, width: int = 40) -> str:
    """A word of the input as echoed in a message: a long one cut, with an ellipsis and its
    length (a 5000-digit number is not repeated whole)."""
    return text if len(text) <= width else f"{text[:width - 3]}... ({len(text):,} characters)"


@dataclass(frozen=True)
class Source:
    """The text of one input (``path`` as messages name it) and its lines."""

    path: str
    text: str
    # split at '\n' only, as lark counts lines: str.splitlines() also splits at '\f', '\r', '\x1c',
    # '\u2028'..., which would show the wrong line under a message
    lines: list[str] = field(init=False, repr=False)
    _line_starts: list[int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lines = self.text.split("\n")
        if lines and lines[-1] == "":
            lines.pop()  # the text ends with a newline, not with an empty line
        object.__setattr__(self, "lines", [line.removesuffix("\r") for line in lines])
        starts = [0] + [m.end() for m in re.finditer("\n", self.text)]
        object.__setattr__(self, "_line_starts", starts)

    def location(self, span: Span | None, line: int = 0, column: int = 0) -> SourceLocation:
        if span is not None:
            line, column, width = span.line, span.column, span.width
        else:
            width = 1
        line = max(1, line)
        column = max(1, column)
        text = self.lines[line - 1] if 0 < line <= len(self.lines) else ""
        return SourceLocation(self.path, line, column, text, width)

    def _words(self, span: Span) -> Iterator[tuple[str, Span]]:
        """The words from the start of ``span`` on, each with its span."""
        if not 0 < span.line <= len(self._line_starts):
            return
        offset = self._line_starts[span.line - 1] + span.column - 1
        for match in _WORD.finditer(self.text, offset):
            if match.group().startswith(";"):
                continue
            line = bisect_right(self._line_starts, match.start())
            column = match.start() - self._line_starts[line - 1] + 1
            yield match.group(), Span(line, column, len(match.group()))

    def word(self, span: Span | None, index: int) -> Span | None:
        """The span of the ``index``-th word counted from the one at ``span`` (``0``), for pointing
        at an argument of an atom whose model keeps only the predicate's span; ``span`` itself when
        the text runs out or a parenthesis closes first."""
        if span is None:
            return None
        for i, (text, found) in enumerate(self._words(span)):
            if i == index:
                return found
            if text == ")" and i > 0:
                break
        return span

    def type_of(self, span: Span | None) -> Span | None:
        """The span of the type in ``name ... - type``, given the name's span (else that span)."""
        if span is None:
            return None
        marker = False
        for i, (text, found) in enumerate(self._words(span)):
            if marker:
                return found if text not in ("(", ")") else span
            if text in ("(", ")") and i > 0:
                break
            marker = text == "-"
        return span

    def after(self, span: Span | None, keyword: str) -> Span | None:
        """The span of the word after the first ``keyword`` (any case) from ``span`` on, for
        pointing into a section the model keeps no span of; ``span`` itself when there is none."""
        if span is None:
            return None
        found_keyword = False
        for text, found in self._words(span):
            if found_keyword:
                return found
            found_keyword = text.lower() == keyword
        return span
