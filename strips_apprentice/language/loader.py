"""Loading domains and problems from files or shipped names: the one boundary where lark errors
become the toolkit's own (:class:`~strips_apprentice.errors.ParseError`)."""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

from lark import Token
from lark.exceptions import (
    UnexpectedCharacters,
    UnexpectedEOF,
    UnexpectedInput,
    UnexpectedToken,
)

from strips_apprentice.errors import (
    InputFileError,
    ModelError,
    ParseError,
    display_path,
)
from strips_apprentice.language.checker import check_domain, check_problem, check_teacher
from strips_apprentice.language.grammar import parser
from strips_apprentice.language.lowering import lower
from strips_apprentice.language.source import Source
from strips_apprentice.language.suggest import suggest
from strips_apprentice.language.transformer import build, check_size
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
    return f"'{token}'"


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


def _eof_error(expected: set[str], source: Source) -> ParseError:
    end = _end_of_input(source)
    if end is None:
        return ParseError("the file is empty: expected '(define (domain NAME) ...)' or "
                          "'(define (problem NAME) ...)'", source.location(None, 1, 1))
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
    if not hint and token.type == "NUMBER" and "NAME" in expected:
        hint = " (a name starts with a letter)"
    if not hint and "RPAR" in expected and str(token).startswith(":"):
        hint = "; is a ')' missing?"
    return ParseError(message + hint, source.location(span))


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
    if start == "trace_file" and _end_of_input(source) is None:
        raise ParseError("the file is empty: expected '(trace :domain NAME :problem NAME)'",
                         source.location(None, 1, 1))
    try:
        return build(source, start)
    except UnexpectedInput as error:
        raise _syntax_error(error, source) from None


def read_source(path: Path) -> Source:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputFileError(f"{display_path(path)}: no such file") from None
    except IsADirectoryError:
        raise InputFileError(f"{display_path(path)}: is a directory, not a file") from None
    except OSError as error:
        raise InputFileError(f"{display_path(path)}: cannot read: {error.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputFileError(
            f"{display_path(path)}: not a text file (byte {error.start} is not UTF-8)") from None
    return Source(display_path(path), text)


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

    def require_problem(self) -> Problem:
        """The problem, or an error that names the problems shipped beside the domain."""
        if self.problem is not None:
            return self.problem
        names = problem_names(self.domain_file) if self.domain_file is not None else []
        listing = (f": name one of the problems beside it ({', '.join(names)})" if names
                   else ": name a problem file too")
        raise InputFileError(f"{self.domain_source.path} holds a domain but no problem"
                             f"{listing}")


def _definitions(source: Source) -> list[Domain | Problem]:
    return [d for d in parse_text(source.text, source.path) if isinstance(d, Domain | Problem)]


def resolve_domain(arg: str | Path) -> Path:
    """A domain argument: a file, a folder holding ``domain.pddl``, or a shipped domain's name."""
    path = Path(arg)
    if path.is_dir() and (path / "domain.pddl").is_file():
        return path / "domain.pddl"
    if path.exists():
        return path
    shipped = shipped_domains()
    if str(arg) in shipped:
        return shipped[str(arg)] / "domain.pddl"
    raise InputFileError(
        f"{arg}: no such file, and no shipped domain of that name{suggest(str(arg), shipped)} "
        f"(shipped: {', '.join(shipped) or 'none'})")


def problem_names(domain_file: Path) -> list[str]:
    """The problem files beside a domain file, by name (held-out subfolders included)."""
    folder = domain_file.parent
    found = sorted(p for p in folder.rglob("*.pddl") if p.name != "domain.pddl")
    return [str(p.relative_to(folder).with_suffix("")) for p in found]


def resolve_problem(arg: str | Path, domain_file: Path) -> Path:
    """A problem argument: a file, or the name of a problem in the domain's folder."""
    path = Path(arg)
    if path.is_file():
        return path
    folder = domain_file.parent
    for candidate in (folder / f"{arg}.pddl", folder / str(arg)):
        if candidate.is_file():
            return candidate
    names = problem_names(domain_file)
    hint = suggest(str(arg), names)
    listing = f" (problems there: {', '.join(names)})" if names and len(names) <= 20 else ""
    raise InputFileError(
        f"{arg}: no such file, and no problem of that name beside "
        f"{display_path(domain_file)}{hint}{listing}")


def load(domain_arg: str | Path, problem_arg: str | Path | None = None,
         problem_name: str | None = None) -> Loaded:
    """Load and check a domain and (optionally) a problem.

    ``domain_arg`` is a path or a shipped domain's name; a single file holding both the domain and
    its problem (as the IPPC-2008 files do) needs no ``problem_arg``. ``problem_arg`` is a path or
    the name of a problem beside the domain file. When a file holds several problems,
    ``problem_name`` picks one (the first by default).
    """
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
    problem_source: Source | None = None
    if problem_arg is not None:
        problem_source = read_source(resolve_problem(problem_arg, domain_path))
        parsed = _definitions(problem_source)
        if any(isinstance(d, Domain) for d in parsed) and problem_source.path != domain_source.path:
            raise ParseError("a problem file may not define a second domain",
                             problem_source.location(next(d for d in parsed
                                                          if isinstance(d, Domain)).span))
        problems = [(p, problem_source) for p in parsed if isinstance(p, Problem)]
        if not problems:
            raise ParseError("the file defines no problem (expected '(define (problem ...')",
                             problem_source.location(None, 1, 1))
    domain_file = domain_path.resolve()
    if not problems:
        lowered, _ = lower(domain, None, domain_source)
        return Loaded(lowered, None, domain_source, None, domain_file, (domain, None))
    chosen = problems[0]
    if problem_name is not None:
        by_name = {p.name: (p, s) for p, s in problems}
        if problem_name not in by_name:
            raise InputFileError(f"no problem '{problem_name}'{suggest(problem_name, by_name)}")
        chosen = by_name[problem_name]
    problem, problem_source = chosen
    check_problem(problem, domain, problem_source)
    lowered_domain, lowered_problem = lower(domain, problem, domain_source, problem_source)
    return Loaded(lowered_domain, lowered_problem, domain_source, problem_source, domain_file,
                  (domain, problem))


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
