"""The lark parser for the language, compiled once per process."""

from __future__ import annotations

from functools import cache

from lark import Lark

from strips_apprentice.resources import grammar_path

START_SYMBOLS = ("domain_file", "problem_file", "pddl_file", "teacher_file")


@cache
def parser(grammar: str = "ppddl.lark") -> Lark:
    """LALR(1) parser with a contextual lexer; positions propagated for error messages.

    Lark keeps the compiled tables in a cache file in the temporary folder, keyed by a hash of
    the grammar and the options (a new process loads them instead of building them, about
    0.25 s saved; lark carries on without the cache where it cannot read or write it)."""
    return Lark(
        grammar_path(grammar).read_text(encoding="utf-8"),
        parser="lalr",
        lexer="contextual",
        start=list(START_SYMBOLS),
        propagate_positions=True,
        maybe_placeholders=False,
        cache=True,
    )
