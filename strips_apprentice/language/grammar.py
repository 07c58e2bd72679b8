"""The lark parser for the language, compiled once per process (and its tables cached on disk)."""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path
from typing import Any

from lark import Lark

from strips_apprentice.resources import grammar_path

START_SYMBOLS = ("domain_file", "problem_file", "pddl_file", "teacher_file", "trace_file")


def _cache_file(grammar: str) -> str | bool:
    """Where lark keeps the compiled tables: a folder only this user can write (lark's own
    default is the shared temporary folder, and the file is a pickle); no cache without one."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    folder = Path(base) / "strips_apprentice"
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError:
        return False
    return str(folder / f"{grammar}.lalr")


@cache
def parser(grammar: str = "ppddl.lark", transformer: Any = None) -> Lark:
    """LALR(1) parser with a contextual lexer; positions propagated for error messages.

    The compiled tables are cached in a file, which starts with a hash of the grammar, the
    options and the lark and Python versions: a new process loads them instead of building them
    (a quarter of a second); lark rebuilds them where the hash differs or the file cannot be
    read, and carries on without the file where it cannot write it.

    ``transformer`` (hashable, one instance per process) is called by the parser on every
    reduction instead of building a tree (lark's ``transformer=`` option; the tables and their
    cache are the same)."""
    return Lark(
        grammar_path(grammar).read_text(encoding="utf-8"),
        parser="lalr",
        lexer="contextual",
        start=list(START_SYMBOLS),
        propagate_positions=True,
        maybe_placeholders=False,
        cache=_cache_file(grammar),
        transformer=transformer,
    )
