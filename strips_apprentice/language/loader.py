"""Loading domains and problems from files or shipped names: the one boundary where lark errors
become the toolkit's own (:class:`~strips_apprentice.errors.ParseError`)."""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, replace
from pathlib import Path

from strips_apprentice.errors import (
    InputFileError,
    ModelError,
    ParseError,
    SourceLocation,
    StripsApprenticeError,
)
from strips_apprentice.files import display_path
from strips_apprentice.language.checker import check_domain, check_problem, check_teacher
from strips_apprentice.language.file_size import check_size
from strips_apprentice.language.grammar import parser
from strips_apprentice.language.lowering import lower
from strips_apprentice.language.ppddl_parser import (
    Token,
    UnexpectedCharacters,
    UnexpectedEOF,
    UnexpectedInput,
    UnexpectedToken,
)
from strips_apprentice.language.source import Source, shorten
from strips_apprentice.language.suggest import suggest
from strips_apprentice.language.transformer import build
from strips_apprentice.model import Domain, Problem, Recording, Span, TeacherSpec
from strips_apprentice.resources import shipped_domains

# readable names of the grammar's regular-expression terminals
_TERMINAL_NAMES = {
    "NAME": "a name",
    "VARIABLE": "a variable",
    "NUMBER": "a number",
    "REQUIREMENT": "a requirement such as :strips",
    "LPAR": "'('",
    "RPAR": "')'",
    "MINUS": "'-'",
    "EQUAL": "'='",
    "$END": "the end of the file",
}
_KEYWORDS = ("and", "or", "not", "imply", "exists", "forall", "when", "probabilistic",
             "oneof", "increase", "decrease", "assign", "scale-up", "scale-down")
_OPEN_HEAD = re.compile(r"\(\s*([A-Za-z][\w\-]*)[^()]*$")
_PAREN_OR_COMMENT = re.compile(r"[()]|;[^\n]*")
# Deeper nesting than this is refused before parsing: the transformer and the checker recurse once
# or more per level, and Python's stack would overflow (RecursionError) near a thousand levels.
MAX_NESTING = 100


def _describe_terminal(name: str) -> str:
    if name in _TERMINAL_NAMES:
        return _TERMINAL_NAMES[name]
    try:
        pattern = parser().get_terminal(name).pattern
    except KeyError:
        return name
    if pattern.type == "str":
        return f"'{pattern.value}'"
    return name.lower()


def _describe_token(token: Token) -> str:
    if token.type == "$END":
        return "the end of the file"
    return f"'{shorten(str(token))}'"


def _expected(names: set[str]) -> str:
    described = sorted({_describe_terminal(n) for n in names})
    if len(described) == 1:
        return described[0]
    if len(described) > 6:
        described = described[:6] + ["..."]
    return "one of " + ", ".join(described)


def _end_of_input(source: Source) -> tuple[int, int] | None:
    """Line and column just after the last character that is not blank or comment; ``None`` for a
    text holding nothing else."""
    for number in range(len(source.lines), 0, -1):
        code = source.lines[number - 1].split(";", 1)[0].rstrip()
        if code:
            return number, len(code) + 1
    return None


# what an empty file of each kind should hold
_EMPTY = {
    "teacher_file": "the file is empty: a teacher file holds '(define (teacher NAME) (:domain "
                    "NAME) ...)' with a :policy, :noise, :rule, :actions, :ignore-rewards or "
                    ":recording section",
    "trace_file": "the file is empty: expected '(trace :domain NAME :problem NAME)'",
}
_EMPTY_PDDL = ("the file is empty: expected '(define (domain NAME) ...)' or "
               "'(define (problem NAME) ...)'")


def _eof_error(expected: set[str], source: Source, start: str = "pddl_file") -> ParseError:
    end = _end_of_input(source)
    if end is None:
        return ParseError(_EMPTY.get(start, _EMPTY_PDDL), source.location(None, 1, 1))
    hint = " (is a ')' missing?)" if "RPAR" in expected else ""
    return ParseError(f"unexpected end of file: expected {_expected(expected)}{hint}",
                      source.location(None, *end))


def _syntax_error(error: UnexpectedInput, source: Source) -> ParseError:
    if isinstance(error, UnexpectedCharacters):
        pos = error.pos_in_stream
        char = source.text[pos] if pos is not None and pos < len(source.text) else "?"
        return ParseError(f"unexpected character {char!r}",
                          source.location(None, error.line, error.column))
    if isinstance(error, UnexpectedEOF):
        return _eof_error(set(error.expected), source)
    if not isinstance(error, UnexpectedToken):  # lark's LALR parser raises no other kind
        return ParseError(f"syntax error: {error}", source.location(None, error.line, error.column))
    token = error.token
    expected = set(error.expected)
    if token.type == "$END":
        return _eof_error(expected, source)
    span = Span(error.line, error.column, max(1, len(str(token))))
    if (token.type == "RPAR" and "RPAR" not in expected and token.start_pos is not None
            and _depth(source.text, token.start_pos) == 0):
        return ParseError("unexpected ')': no '(' is open here (one ')' too many?)",
                          source.location(span))
    message = f"expected {_expected(expected)} before {_describe_token(token)}"
    keywords = [_describe_terminal(n).strip("'") for n in expected]
    hint = suggest(str(token).lower(), [k for k in keywords if k.startswith(":")])
    if not hint and token.type == "LPAR" and token.start_pos is not None:
        match = _OPEN_HEAD.search(source.text[: token.start_pos])
        if match and match.group(1).lower() not in _KEYWORDS:
            hint = suggest(match.group(1).lower(), _KEYWORDS)
    if not hint and str(token).lower() == "teacher":
        hint = " (this is a teacher file: give it to learn --teacher FILE)"
    if not hint and token.type == "NUMBER" and "NAME" in expected:
        hint = " (a name starts with a letter)"
    if not hint and "RPAR" in expected and str(token).startswith(":"):
        hint = "; is a ')' missing?"
    if not hint and "RPAR" in expected and token.type == "LPAR" and token.start_pos is not None:
        hint = "; is a ')' missing?" + _still_open(source, token.start_pos)
    return ParseError(message + hint, source.location(span))


def _still_open(source: Source, end: int) -> str:
    """`` '(:action pickup' of line 8 is still open``: the innermost '(' open at offset ``end``
    (comments skipped), where a missing ')' most likely belongs; empty when none is."""
    opened: list[int] = []
    for match in _PAREN_OR_COMMENT.finditer(source.text, 0, end):
        if match.group() == "(":
            opened.append(match.start())
        elif match.group() == ")" and opened:
            opened.pop()
    if not opened:
        return ""
    start = opened[-1]
    head = re.match(r"\(\s*[^\s()]*(?:[ \t]+[^\s();]+)?", source.text[start:])
    line = source.text.count("\n", 0, start) + 1
    return f" '{head.group() if head else '('}' of line {line} is still open"


def _depth(text: str, end: int) -> int:
    """How many parentheses are open at offset ``end`` (comments skipped)."""
    depth = 0
    for match in _PAREN_OR_COMMENT.finditer(text, 0, end):
        if match.group() == "(":
            depth += 1
        elif match.group() == ")":
            depth = max(0, depth - 1)
    return depth


def _check_nesting(source: Source) -> None:
    depth = 0
    for match in _PAREN_OR_COMMENT.finditer(source.text):
        if match.group() == "(":
            depth += 1
            if depth > MAX_NESTING:
                line = source.text.count("\n", 0, match.start()) + 1
                column = match.start() - (source.text.rfind("\n", 0, match.start()) + 1) + 1
                raise ParseError(f"parentheses nest more than {MAX_NESTING} deep",
                                 source.location(None, line, column))
        elif match.group() == ")":
            depth = max(0, depth - 1)


def parse_text(text: str, path: str = "<string>",
               start: str = "pddl_file") -> list[Domain | Problem | TeacherSpec | Recording]:
    """Parse ``text`` into the definitions it holds (domains and problems, teachers with
    ``start="teacher_file"``, one recording with ``start="trace_file"``), in order, without
    semantic checks."""
    check_size(path, text)
    source = Source(path, text)
    _check_nesting(source)
    if start in _EMPTY and _end_of_input(source) is None:
        raise _eof_error(set(), source, start)
    try:
        return build(source, start)
    except UnexpectedInput as error:
        raise _syntax_error(error, source) from None


STDIN = "-"
"""The file argument that reads standard input."""


def _not_utf8(shown: str, data: bytes, error: UnicodeDecodeError) -> InputFileError:
    """The error for a byte that is not UTF-8, located by line and column (columns count
    characters, as the parser's do)."""
    start = data.rfind(b"\n", 0, error.start) + 1
    end = data.find(b"\n", error.start)
    line = data[start: len(data) if end < 0 else end].decode("utf-8", errors="replace")
    column = len(data[start: error.start].decode("utf-8", errors="replace")) + 1
    number = data.count(b"\n", 0, error.start) + 1
    byte = data[error.start]
    return InputFileError(f"not UTF-8 text: the byte 0x{byte:02x} here cannot be decoded",
                          SourceLocation(shown, number, column, line.removesuffix("\r")))


def read_source(path: Path) -> Source:
    """A file's text (``-`` reads standard input); a UTF-8 byte-order mark is dropped."""
    shown = "<stdin>" if str(path) == STDIN else display_path(path)
    try:
        data = sys.stdin.buffer.read() if str(path) == STDIN else path.read_bytes()
    except FileNotFoundError:
        raise InputFileError(f"{shown}: no such file") from None
    except IsADirectoryError:
        raise InputFileError(f"{shown}: is a directory, not a file") from None
    except OSError as error:
        raise InputFileError(f"{shown}: cannot read: {error.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise _not_utf8(shown, data, error) from None
    return Source(shown, text.removeprefix("\ufeff"))


@dataclass(frozen=True)
class Loaded:
    """A checked domain and problem, lowered to what the grounder reads
    (:func:`~strips_apprentice.language.lowering.lower`), with the sources they came from (for
    later messages).

    ``domain_file`` is the domain's file as opened (absolute): teachers and problems are found
    beside it; ``domain_source.path`` is for messages only. ``as_written`` holds the checked
    domain and problem before lowering (what the files say).
    """

    domain: Domain
    problem: Problem | None
    domain_source: Source
    problem_source: Source | None
    domain_file: Path | None = None
    as_written: tuple[Domain, Problem | None] | None = None
    given: str | None = None
    """The domain argument as the user wrote it (a shipped name, a path)."""

    def require_problem(self) -> Problem:
        """The problem, or an error that names the problems beside the domain."""
        if self.problem is not None:
            return self.problem
        where = self.given if self.given is not None else self.domain_source.path
        names = problem_names(self.domain_file) if self.domain_file is not None else []
        listing = (f": name one of its problems too: {', '.join(names)}" if names
                   else ": name a problem file too")
        raise InputFileError(f"{where} holds a domain but no problem{listing}")


def _definitions(source: Source) -> list[Domain | Problem]:
    return [d for d in parse_text(source.text, source.path) if isinstance(d, Domain | Problem)]


def _probe(path: Path, test: str) -> bool:
    """``path.is_dir()`` or another such test, with an unreadable folder a clean error."""
    try:
        return bool(getattr(path, test)())
    except OSError as error:
        raise InputFileError(f"{display_path(path)}: cannot read: {error.strerror}") from None


def resolve_domain(arg: str | Path) -> Path:
    """A domain argument: a file, a folder holding ``domain.pddl``, a shipped domain's name, or
    ``-`` (standard input)."""
    if str(arg) == STDIN:
        return Path(STDIN)
    path = Path(arg)
    if _probe(path, "is_dir") and _probe(path / "domain.pddl", "is_file"):
        return path / "domain.pddl"
    if _probe(path, "exists"):
        return path
    shipped = shipped_domains()
    if str(arg) in shipped:
        return shipped[str(arg)] / "domain.pddl"
    raise InputFileError(
        f"{arg}: no such file, and no shipped domain of that name{suggest(str(arg), shipped)} "
        f"(shipped: {', '.join(shipped) or 'none'})")


def problem_names(domain_file: Path) -> list[str]:
    """The problem files beside a domain file, by name (held-out subfolders, one level down,
    included; the domain file itself and any ``domain.pddl`` left out)."""
    folder = domain_file.parent
    if str(domain_file) == STDIN or not folder.is_dir():
        return []
    try:
        found = sorted(p for p in [*folder.glob("*.pddl"), *folder.glob("*/*.pddl")]
                       if p.name.lower() != "domain.pddl" and p.resolve() != domain_file.resolve())
    except OSError:
        return []
    return [str(p.relative_to(folder).with_suffix("")) for p in found]


def resolve_problem(arg: str | Path, domain_file: Path) -> Path:
    """A problem argument: a file (``-`` standard input, ``/dev/stdin`` and other special files
    too), or the name of a problem in the domain's folder."""
    if str(arg) == STDIN:
        return Path(STDIN)
    path = Path(arg)
    if _probe(path, "exists") and not _probe(path, "is_dir"):
        return path
    folder = domain_file.parent
    for candidate in (folder / f"{arg}.pddl", folder / str(arg)):
        if candidate.is_file():
            return candidate
    names = problem_names(domain_file)
    hint = suggest(str(arg), names)
    if not hint and str(arg) in shipped_domains():
        hint = f" ('{arg}' is a shipped domain: a problem goes here)"
    listing = f" (problems there: {', '.join(names)})" if names and len(names) <= 20 else ""
    raise InputFileError(
        f"{arg}: no such file, and no problem of that name beside "
        f"{display_path(domain_file)}{hint}{listing}")


@dataclass(frozen=True)
class _Read:
    """A domain file read and checked, with the problems found for it (unchecked)."""

    domain: Domain
    source: Source
    path: Path
    problems: list[tuple[Problem, Source]]
    given: str


def _read(domain_arg: str | Path, problem_arg: str | Path | None) -> _Read:
    if str(domain_arg) == STDIN and problem_arg is not None and str(problem_arg) == STDIN:
        raise InputFileError("only one of the domain and the problem can be read from standard "
                             "input ('-')")
    domain_path = resolve_domain(domain_arg)
    domain_source = read_source(domain_path)
    definitions = _definitions(domain_source)
    domains = [d for d in definitions if isinstance(d, Domain)]
    problems: list[tuple[Problem, Source]] = [
        (p, domain_source) for p in definitions if isinstance(p, Problem)]
    if not domains:
        if problems:  # a problem given where the domain belongs
            problem = problems[0][0]
            shipped = " (a shipped domain)" if problem.domain_name in shipped_domains() else ""
            raise ParseError(
                f"the file defines problem '{problem.name}' but no domain: give its domain "
                f"'{problem.domain_name}'{shipped} first, then this file",
                domain_source.location(problem.span))
        raise ParseError("the file defines no domain (expected '(define (domain ...')",
                         domain_source.location(None, 1, 1))
    if len(domains) > 1:
        raise ParseError(f"a file may define one domain; '{domains[1].name}' is a second one",
                         domain_source.location(domains[1].span))
    domain = domains[0]
    check_domain(domain, domain_source)
    in_file = {p.name.lower() for p, _ in problems}
    if problem_arg is not None and str(problem_arg).lower() in in_file:
        # the name of a problem of the domain's own file
        problems = [(p, s) for p, s in problems if p.name.lower() == str(problem_arg).lower()]
    elif problem_arg is not None:
        try:
            problem_path = resolve_problem(problem_arg, domain_path)
        except InputFileError:
            if not problems:
                raise
            names = [p.name for p, _ in problems]
            raise InputFileError(
                f"{problem_arg}: no such file, and no problem of that name in "
                f"{domain_source.path}{suggest(str(problem_arg).lower(), names)} (problems "
                f"there: {', '.join(names)})") from None
        problem_source = read_source(problem_path)
        parsed = _definitions(problem_source)
        if any(isinstance(d, Domain) for d in parsed) and problem_source.path != domain_source.path:
            raise ParseError("a problem file may not define a second domain",
                             problem_source.location(next(d for d in parsed
                                                          if isinstance(d, Domain)).span))
        problems = [(p, problem_source) for p in parsed if isinstance(p, Problem)]
        if not problems:
            raise ParseError("the file defines no problem (expected '(define (problem ...')",
                             problem_source.location(None, 1, 1))
    path = domain_path if str(domain_path) == STDIN else domain_path.resolve()
    return _Read(domain, domain_source, path, problems, str(domain_arg))


def _loaded(read: _Read, chosen: tuple[Problem, Source] | None) -> Loaded:
    domain = read.domain
    if chosen is None:
        lowered, _ = lower(domain, None, read.source)
        return Loaded(lowered, None, read.source, None, read.path, (domain, None), read.given)
    problem, problem_source = chosen
    check_problem(problem, domain, problem_source)
    lowered_domain, lowered_problem = lower(domain, problem, read.source, problem_source)
    return Loaded(lowered_domain, lowered_problem, read.source, problem_source, read.path,
                  (domain, problem), read.given)


def load(domain_arg: str | Path, problem_arg: str | Path | None = None,
         problem_name: str | None = None) -> Loaded:
    """Load and check a domain and (optionally) a problem.

    ``domain_arg`` is a path, a shipped domain's name or ``-`` (standard input); a single file
    holding both the domain and its problem (as the IPPC-2008 files do) needs no
    ``problem_arg``. ``problem_arg`` is a path, the name of a problem beside the domain file, or
    the name of a problem in the domain's own file. When a file holds several problems,
    ``problem_name`` picks one (the first by default).
    """
    read = _read(domain_arg, problem_arg)
    if not read.problems:
        return _loaded(read, None)
    chosen = read.problems[0]
    if problem_name is not None:
        by_name = {p.name: (p, s) for p, s in read.problems}
        if problem_name not in by_name:
            raise InputFileError(f"no problem '{problem_name}'{suggest(problem_name, by_name)}")
        chosen = by_name[problem_name]
    return _loaded(read, chosen)


def load_each(domain_arg: str | Path, problem_arg: str | Path | None = None
              ) -> tuple[Loaded, list[Loaded | StripsApprenticeError]]:
    """What ``check`` reports: the domain alone, and every problem of the files checked against
    it, a problem that fails its checks standing as its error. An error of the domain itself is
    raised."""
    read = _read(domain_arg, problem_arg)
    found: list[Loaded | StripsApprenticeError] = []
    for chosen in read.problems:
        try:
            found.append(_loaded(read, chosen))
        except StripsApprenticeError as error:
            found.append(error)
    return _loaded(read, None), found


def load_domain(arg: str | Path) -> Domain:
    return load(arg).domain


def load_problem(domain_arg: str | Path, problem_arg: str | Path | None = None
                 ) -> tuple[Domain, Problem]:
    loaded = load(domain_arg, problem_arg)
    return loaded.domain, loaded.require_problem()


TEACHER_SUFFIX = ".teacher"


def teacher_names(domain_file: Path) -> list[str]:
    """The teachers beside a domain file, by name."""
    return sorted(p.name[: -len(TEACHER_SUFFIX)]
                  for p in domain_file.parent.glob(f"*{TEACHER_SUFFIX}"))


BUILT_IN_TEACHER = "optimal"
"""A teacher every domain has: optimal on the true model (unless a file of that name ships)."""


def load_teacher(arg: str | Path | None, loaded: Loaded) -> TeacherSpec:
    """A teacher file (path), or the name of a teacher beside the domain file; ``None`` picks
    the domain's only teacher, or the built-in optimal one where the domain ships none."""
    # the file as opened, not its display path (which is relative to the working directory)
    domain_file = loaded.domain_file or Path(loaded.domain_source.path)
    names = teacher_names(domain_file)
    if arg is None:
        if len(names) > 1:
            raise InputFileError(f"name a teacher with --teacher (teachers beside "
                                 f"{display_path(domain_file)}: {', '.join(names)})")
        arg = names[0] if names else BUILT_IN_TEACHER
    path = Path(arg)
    if path.suffix == TRACE_SUFFIX:
        # a bare recording: the built-in optimal teacher, replaying the recording first
        load_recording(path, loaded.domain, loaded.problem)
        return TeacherSpec(path.stem.lower(), loaded.domain.name, recording=str(path))
    if not path.is_file():
        candidate = domain_file.parent / f"{arg}{TEACHER_SUFFIX}"
        if str(arg) == BUILT_IN_TEACHER and not candidate.is_file():
            return TeacherSpec(BUILT_IN_TEACHER, loaded.domain.name)
        if not candidate.is_file():
            names = [*names, BUILT_IN_TEACHER] if BUILT_IN_TEACHER not in names else names
            raise InputFileError(
                f"{arg}: no such file, and no teacher of that name beside "
                f"{display_path(domain_file)}{suggest(str(arg), names)}"
                f" (teachers there: {', '.join(names) or 'none'})")
        path = candidate
    source = read_source(path)
    teachers = [t for t in parse_text(source.text, source.path, start="teacher_file")
                if isinstance(t, TeacherSpec)]
    if len(teachers) > 1:
        raise ParseError(f"a teacher file holds one teacher; '{teachers[1].name}' is a second "
                         "one", source.location(teachers[1].span))
    teacher = teachers[0]
    check_teacher(teacher, loaded.domain, loaded.problem, source)
    if teacher.recording is not None:
        recording = path.parent / teacher.recording
        span = _find_string(source, teacher.recording)
        if not recording.is_file():
            raise InputFileError(f"teacher '{teacher.name}' names the recording "
                                 f"'{teacher.recording}', which is no file beside it",
                                 source.location(span))
        load_recording(recording, loaded.domain, loaded.problem)
        teacher = replace(teacher, recording=str(recording))
    return teacher


def _find_string(source: Source, text: str) -> Span | None:
    for number, line in enumerate(source.lines, 1):
        column = line.find(f'"{text}"')
        if column >= 0:
            return Span(number, column + 1, len(text) + 2)
    return None


TRACE_SUFFIX = ".trace"


def load_recording(path: str | Path, domain: Domain, problem: Problem | None
                   ) -> tuple[Recording, Source]:
    """A trace file, checked to be for this domain and problem (each step's action and atoms
    are checked against the ground task by the replaying teacher)."""
    source = read_source(Path(path))
    (recording,) = [r for r in parse_text(source.text, source.path, start="trace_file")
                    if isinstance(r, Recording)]
    if recording.domain_name != domain.name:
        raise ModelError(f"the recording is for domain '{recording.domain_name}', but the domain "
                         f"is '{domain.name}'",
                         source.location(source.after(recording.span, ":domain")))
    if recording.problem_name is not None and problem is not None \
            and recording.problem_name != problem.name:
        raise ModelError(f"the recording is for problem '{recording.problem_name}', but the "
                         f"problem is '{problem.name}'",
                         source.location(source.after(recording.span, ":problem")))
    return recording, source
