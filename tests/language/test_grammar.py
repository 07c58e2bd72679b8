"""The generated parser (``language/ppddl_parser.py``, lark's stand-alone parser) is the grammar
file's: written from its present text, and reading every file as lark's own parser of
``grammars/ppddl.lark`` does, trees and errors alike."""

from __future__ import annotations

import runpy
from pathlib import Path
from typing import Any

import lark
import pytest

from strips_apprentice.language import generate_parser, ppddl_parser
from strips_apprentice.language.grammar import START_SYMBOLS, parser
from strips_apprentice.resources import grammar_path

ROOT = Path(__file__).resolve().parents[2]
FILES = sorted(path for folder in ("domains", "tests/fixtures")
               for pattern in ("*.pddl", "*.teacher", "*.trace")
               for path in (ROOT / folder).rglob(pattern))
START = {".pddl": "pddl_file", ".teacher": "teacher_file", ".trace": "trace_file"}
TEXTS = ["", "(", "(define", "(define (domain d) (:predicates (p ?x))) )", "(define (domain d) %",
         "(define (problem p) (:domain d) (:objects a - ) (:init (p a)) (:goal (p a)))"]


@pytest.fixture(scope="module")
def larks_own() -> lark.Lark:
    """Lark's parser of the grammar file, with the generated parser's options."""
    return lark.Lark(grammar_path().read_text(encoding="utf-8"), parser="lalr",
                     lexer="contextual", start=list(START_SYMBOLS), propagate_positions=True,
                     maybe_placeholders=False)


def test_the_parser_was_written_from_the_grammar_as_it_is() -> None:
    module = Path(ppddl_parser.__file__).read_text(encoding="utf-8")
    grammar = grammar_path().read_text(encoding="utf-8")
    assert generate_parser.recorded_digest(module) == generate_parser.grammar_digest(grammar), (
        "grammars/ppddl.lark changed: run python -m strips_apprentice.language.generate_parser")


def outcome(parse: Any, text: str, start: str) -> object:
    """A parse's tree as nested tuples (rule, then tokens with their type, text and place), or
    its error's kind, place and expected terminals."""
    def plain(node: Any) -> object:
        if hasattr(node, "data"):
            return (str(node.data), tuple(plain(child) for child in node.children))
        return (node.type, str(node), node.line, node.column, node.end_line, node.end_column)

    try:
        return plain(parse(text, start=start))
    except (lark.exceptions.UnexpectedInput, ppddl_parser.UnexpectedInput) as error:
        expected = getattr(error, "expected", None) or getattr(error, "allowed", None) or ()
        token = getattr(error, "token", None)
        return (type(error).__name__, error.line, error.column, sorted(expected),
                None if token is None else (token.type, str(token)))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_it_reads_every_file_as_larks_own_parser(path: Path, larks_own: lark.Lark) -> None:
    text = path.read_text(encoding="utf-8", errors="replace")
    start = START[path.suffix]
    assert outcome(parser().parse, text, start) == outcome(larks_own.parse, text, start)


@pytest.mark.parametrize("text", TEXTS)
@pytest.mark.parametrize("start", START_SYMBOLS)
def test_it_fails_where_larks_own_parser_fails(text: str, start: str,
                                               larks_own: lark.Lark) -> None:
    assert outcome(parser().parse, text, start) == outcome(larks_own.parse, text, start)


def test_the_logger_is_replaced_only_where_lark_writes_the_three_lines_once() -> None:
    lines = ("import logging\n", 'logger: logging.Logger = logging.getLogger("lark")\n'
             "logger.addHandler(logging.StreamHandler())\n", "logger.setLevel(logging.CRITICAL)\n")
    text = "import sys\n" + "".join(lines) + "x = 1\n"
    assert "logging" not in generate_parser.without_logging(text).replace("logging module", "")
    with pytest.raises(ValueError, match="not one"):
        generate_parser.without_logging(text.replace(lines[2], ""))
    with pytest.raises(ValueError, match="elsewhere"):
        generate_parser.without_logging(text + "logging.warning('x')\n")


def test_the_generator_writes_a_parser_of_the_grammar(tmp_path: Path) -> None:
    text = generate_parser.generated_text()
    grammar = grammar_path().read_text(encoding="utf-8")
    assert generate_parser.recorded_digest(text) == generate_parser.grammar_digest(grammar)
    written = tmp_path / "ppddl_parser.py"
    written.write_text(text, encoding="utf-8")
    fresh = runpy.run_path(str(written))["Lark_StandAlone"]()
    domain = (ROOT / "domains" / "blocksworld" / "domain.pddl").read_text(encoding="utf-8")
    assert outcome(fresh.parse, domain, "pddl_file") == outcome(parser().parse, domain,
                                                                "pddl_file")
