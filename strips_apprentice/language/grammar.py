"""The parser of the language: lark's stand-alone LALR(1) parser of ``grammars/ppddl.lark``,
generated into :mod:`strips_apprentice.language.ppddl_parser` (lark's runtime classes and the
grammar's tables as Python literals), so that loading a file imports no ``lark`` and reads no
cache of tables (issue 19's start-up: ``import lark`` and the cache took 45-60 ms of CPU).

The grammar file stays the source: after an edit of it, run
``python -m strips_apprentice.language.generate_parser`` to write the module again
(:mod:`~strips_apprentice.language.generate_parser`); ``tests/language/test_grammar.py`` fails
while the module was written from another text of the grammar."""

from __future__ import annotations

from functools import cache
from typing import Any

from strips_apprentice.language import ppddl_parser

START_SYMBOLS = ("domain_file", "problem_file", "pddl_file", "teacher_file", "trace_file")


@cache
def parser(transformer: Any = None) -> ppddl_parser.Lark:
    """LALR(1) parser with a contextual lexer; positions propagated for error messages; start
    symbols :data:`START_SYMBOLS`.

    ``transformer`` (hashable, one instance per process) is called by the parser on every
    reduction instead of building a tree (lark's ``transformer=`` option)."""
    return ppddl_parser.Lark_StandAlone(transformer=transformer)
