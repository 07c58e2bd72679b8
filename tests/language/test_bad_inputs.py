"""Bad inputs fail with the toolkit's own error, at the right place, with a helpful message.

Each file under ``tests/fixtures/bad/`` states what it must produce in its first lines::

    ; expect: 12:19: undeclared predicate 'holdin'; did you mean 'holding'?
    ; kind: ModelError

(line, column and a substring of the message; the error class). ``NAME.pddl`` is loaded alone (it
may hold a domain and a problem); ``NAME.domain.pddl`` is loaded with ``NAME.problem.pddl``, and
the expectation sits in the file the error is in. Files under ``bad/warnings/`` load, with the one
:class:`LanguageWarning` their ``; warn:`` line states.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

from strips_apprentice import errors
from strips_apprentice.errors import (
    InputFileError,
    LanguageWarning,
    ParseError,
    StripsApprenticeError,
)
from strips_apprentice.language import load, parse_text

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
BAD = FIXTURES / "bad"
IPPC = FIXTURES / "ippc"

_EXPECT = re.compile(r"^; expect: (\d+):(\d+): (.+)$", re.MULTILINE)
_KIND = re.compile(r"^; kind: (\w+)$", re.MULTILINE)
_WARN = re.compile(r"^; warn: (\d+):(\d+): (.+)$", re.MULTILINE)


@dataclass(frozen=True)
class Expectation:
    """What loading a bad input must raise. Paths are relative to ``BAD``, the working directory
    while loading, so that messages name them exactly as given."""

    name: str
    arguments: tuple[str, ...]
    path: str  # the file the error is in
    line: int
    column: int
    message: str
    kind: str


def _expectations() -> list[Expectation]:
    found = []
    for first in sorted(BAD.glob("*.pddl")):
        if first.name.endswith(".problem.pddl"):
            continue
        files: tuple[Path, ...]
        if first.name.endswith(".domain.pddl"):
            name = first.name.removesuffix(".domain.pddl")
            files = (first, first.with_name(f"{name}.problem.pddl"))
        else:
            name, files = first.stem, (first,)
        stated = [(f, _EXPECT.search(f.read_text(encoding="utf-8"))) for f in files]
        holders = [(f, m) for f, m in stated if m is not None]
        if len(holders) != 1:
            raise ValueError(f"{name}: expected one '; expect:' line among {files}")
        holder, match = holders[0]
        kind = _KIND.search(holder.read_text(encoding="utf-8"))
        if kind is None:
            raise ValueError(f"{holder}: no '; kind:' line")
        found.append(Expectation(name, tuple(f.name for f in files), holder.name,
                                 int(match[1]), int(match[2]), match[3], kind[1]))
    return found


EXPECTATIONS = _expectations()
WARNING_FILES = sorted((BAD / "warnings").glob("*.pddl"))


def test_there_are_enough_bad_inputs_and_each_names_a_real_error_class() -> None:
    assert len(EXPECTATIONS) >= 24
    kinds = {e.kind for e in EXPECTATIONS}
    assert kinds <= {"ParseError", "ModelError", "InputFileError"}
    assert {"ParseError", "ModelError"} <= kinds
    assert all(issubclass(getattr(errors, k), StripsApprenticeError) for k in kinds)


def _assert_rendered(text: str, source_line: str, column: int) -> None:
    """``text`` shows ``source_line`` (or the window of it around ``column``) with a caret under
    the character at ``column``."""
    lines = text.split("\n")
    assert len(lines) == 3, text
    shown, caret = lines[1], lines[2]
    assert shown.startswith("    ") and caret.startswith("    "), text
    window = shown[4:].removeprefix("...").removesuffix("...")
    assert window and window in source_line.replace("\t", " "), text
    at = caret.index("^")
    assert caret[:at].strip() == "" and set(caret[at:]) <= {"^", "~"}, text
    if column <= len(source_line):
        assert shown[at] == source_line[column - 1].replace("\t", " "), text
    else:  # just past the end of the line (an unexpected end of file)
        assert at == len(shown), text


@pytest.mark.parametrize("case", EXPECTATIONS, ids=lambda e: e.name)
def test_bad_input_fails_with_its_stated_message(case: Expectation,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(BAD)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LanguageWarning)
        try:
            load(*case.arguments)
        except Exception as caught:  # noqa: BLE001 - anything but the toolkit's own is a failure
            error = caught
        else:
            pytest.fail(f"{case.name}: loaded without an error")
    assert isinstance(error, StripsApprenticeError), f"{type(error).__name__}: {error}"
    assert type(error).__name__ == case.kind, str(error)
    assert error.location is not None
    assert (error.location.path, error.location.line, error.location.column) == (
        case.path, case.line, case.column), str(error)
    text = str(error)
    assert text.startswith(f"{case.path}:{case.line}:{case.column}: error: "), text
    assert case.message in error.message, text
    source_line = (BAD / case.path).read_text(encoding="utf-8").split("\n")[case.line - 1]
    _assert_rendered(text, source_line, case.column)


@pytest.mark.parametrize("path", WARNING_FILES, ids=lambda p: p.stem)
def test_undeclared_feature_loads_with_a_located_warning(path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    match = _WARN.search(path.read_text(encoding="utf-8"))
    assert match is not None, f"{path}: no '; warn:' line"
    line, column, message = int(match[1]), int(match[2]), match[3]
    monkeypatch.chdir(path.parent)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load(path.name)
    found = [w.message for w in caught if isinstance(w.message, LanguageWarning)]
    assert len(found) == 1, [str(w) for w in found]
    warning = found[0]
    assert warning.location is not None
    assert (warning.location.path, warning.location.line, warning.location.column) == (
        path.name, line, column), str(warning)
    assert message in warning.message
    assert str(warning).startswith(f"{path.name}:{line}:{column}: warning: ")
    _assert_rendered(str(warning), path.read_text(encoding="utf-8").split("\n")[line - 1], column)


def test_declared_features_give_no_warning(tmp_path: Path) -> None:
    """The warning above is about the missing declaration, not about the feature."""
    text = (BAD / "warnings" / "negative-precondition-undeclared.pddl").read_text(encoding="utf-8")
    declared = tmp_path / "declared.pddl"
    declared.write_text(text.replace("(:requirements :strips)",
                                     "(:requirements :strips :negative-preconditions)"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", LanguageWarning)
        load(declared)


# ---------------------------------------------------------------------- files and names


def test_missing_domain_file_names_it(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere" / "domain-x.pddl"
    with pytest.raises(InputFileError, match="no such file") as info:
        load(missing)
    assert "domain-x.pddl" in str(info.value)


def test_missing_problem_file_names_it() -> None:
    with pytest.raises(InputFileError, match="p33: no such file") as info:
        load("blocksworld", "p33")
    assert "did you mean 'p3'?" in str(info.value)


def test_a_directory_without_a_domain_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="is a directory"):
        load(tmp_path)


def test_non_utf8_file_is_an_input_error(tmp_path: Path) -> None:
    latin1 = tmp_path / "latin1.pddl"
    latin1.write_bytes("(define (domain caf\u00e9))\n".encode("latin-1"))
    with pytest.raises(InputFileError, match="not UTF-8") as info:
        load(latin1)
    assert "latin1.pddl:1:20:" in str(info.value)  # located by line and column (was: byte 19)
    assert "0xe9" in str(info.value)


def test_unknown_shipped_domain_suggests_the_close_one() -> None:
    with pytest.raises(InputFileError, match="did you mean 'blocksworld'\\?") as info:
        load("blockworld")
    assert str(info.value).startswith("error: blockworld: no such file")


def test_shipped_domain_by_name_loads() -> None:
    loaded = load("blocksworld", "p3")
    assert loaded.domain.name == "blocksworld"
    assert loaded.problem is not None and loaded.problem.name == "blocksworld-3"


# ---------------------------------------------------------------------- files from the wild


@pytest.mark.parametrize("problem", ["p01", "p02"])
def test_ippc_zenotravel_loads(problem: str) -> None:
    folder = IPPC / "ippc2006" / "zenotravel"
    loaded = load(folder / "domain.pddl", folder / f"{problem}.pddl")
    assert loaded.domain.name == "zenotravel"
    assert loaded.problem is not None and loaded.problem.domain_name == "zenotravel"
    assert loaded.problem.objects and loaded.problem.init


@pytest.mark.parametrize("problem", ["p01", "p02", "p03"])
def test_ippc_triangle_tireworld_loads_from_one_file(problem: str) -> None:
    """Domain and problem in one file; the files list an initial atom twice (a warning)."""
    path = IPPC / "ippc2008" / "triangle-tireworld" / f"{problem}.pddl"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = load(path)
    assert loaded.domain.name == "triangle-tire"
    assert loaded.problem is not None and loaded.problem.goal_reward == 100
    located = [w.message for w in caught if isinstance(w.message, LanguageWarning)]
    assert all(w.location is not None and w.location.path.endswith(f"{problem}.pddl")
               for w in located)


# ---------------------------------------------------------------------- text without a file


def test_parse_text_locates_errors_in_the_given_path() -> None:
    with pytest.raises(ParseError) as info:
        parse_text("(define (domain d)\n  (:predicates (p))", "inline.pddl")
    assert str(info.value).startswith("inline.pddl:2:20: error: unexpected end of file")


def test_deep_nesting_is_refused_not_a_recursion_error() -> None:
    text = "(define (domain d) (:predicates (p)) (:action a :precondition " + (
        "(and " * 5000) + "(p)" + ")" * 5000 + " :effect (p)))"
    with pytest.raises(ParseError, match="nest more than"):
        parse_text(text, "deep.pddl")


def test_control_characters_do_not_shift_the_shown_line(tmp_path: Path) -> None:
    """Lark counts lines at '\\n' only; a form feed (which str.splitlines() splits at) must not
    shift the line shown."""
    path = tmp_path / "ff.pddl"
    path.write_text("(define (domain d)\f\f\n  (:predicates (p))\n  (:action a :effect (q)))\n",
                    encoding="utf-8")
    with pytest.raises(StripsApprenticeError) as info:
        load(path)
    assert info.value.location is not None
    assert (info.value.location.line, info.value.location.column) == (3, 23)
    _assert_rendered(str(info.value), "  (:action a :effect (q)))", 23)
