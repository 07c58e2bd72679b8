"""The toolkit's one exception hierarchy.

Every error a caller can see derives from :class:`StripsApprenticeError`. Errors tied to a place
in a source file carry a :class:`~strips_apprentice.model.span.Span` and render like a compiler::

    domains/bw/domain.pddl:7:5: error: expected ')' before ':effect'
        :effect (and (holding ?x))
        ^
"""

from __future__ import annotations

from dataclasses import dataclass

_WINDOW = 100  # characters of a long source line shown around the error


@dataclass(frozen=True, slots=True)
class SourceLocation:
    """A place in a file: 1-based line and column, with the text of that line for the caret."""

    path: str
    line: int
    column: int
    source_line: str = ""
    width: int = 1

    def render(self, severity: str, message: str) -> str:
        head = f"{self.path}:{self.line}:{self.column}: {severity}: {message}"
        if not self.source_line:
            return head
        # one printable character for each one of the line, so that the caret stays under the column
        text = "".join(c if c.isprintable() else " " for c in self.source_line.rstrip("\n"))
        offset = self.column - 1
        if len(text) > _WINDOW:
            # show a window of a long line around the column
            start = max(0, min(offset - _WINDOW // 2, len(text) - _WINDOW))
            text = ("..." if start else "") + text[start:start + _WINDOW] + (
                "..." if start + _WINDOW < len(text) else "")
            offset = offset - start + (3 if start else 0)
        caret = " " * offset + "^" + "~" * max(0, min(self.width, 40) - 1)
        return f"{head}\n    {text}\n    {caret}"


class StripsApprenticeError(Exception):
    """Base of every error the toolkit raises on purpose."""

    def __init__(self, message: str, location: SourceLocation | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.location = location

    def __str__(self) -> str:
        if self.location is None:
            return f"error: {self.message}"
        return self.location.render("error", self.message)


class InputFileError(StripsApprenticeError):
    """A file that cannot be found or read, or a name that matches no shipped file."""


class ParseError(StripsApprenticeError):
    """The text is not in the language (syntax)."""


class ModelError(StripsApprenticeError):
    """The text parses but means nothing: undeclared names, arity, types, probabilities..."""


class GroundingError(StripsApprenticeError):
    """Grounding hit a limit (states, ground actions, outcomes) or met an impossible problem."""


class PlanningError(StripsApprenticeError):
    """The planner was asked something it cannot answer (e.g. an infinite undiscounted horizon)."""


class ProtocolError(StripsApprenticeError):
    """A learner, agent or teacher was used against its protocol."""


class ExperimentError(StripsApprenticeError):
    """An experiment file that asks for something the library does not have, or a results
    database that does not match it."""


class LanguageWarning(UserWarning):
    """A file uses a feature it does not declare; accepted, as files from the wild often do."""

    def __init__(self, message: str, location: SourceLocation | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.location = location

    def __str__(self) -> str:
        if self.location is None:
            return f"warning: {self.message}"
        return self.location.render("warning", self.message)

