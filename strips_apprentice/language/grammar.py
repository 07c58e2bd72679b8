"""The lark parser for the language, compiled once per process (and its tables cached on disk)."""

from __future__ import annotations

import hashlib
import os
import sys
import time
from functools import cache
from pathlib import Path
from typing import Any

import lark
from lark import Lark

from strips_apprentice.resources import grammar_path

try:
    import fcntl
except ImportError:  # not POSIX (Windows): no lock, so no cache file
    fcntl = None  # type: ignore[assignment]

START_SYMBOLS = ("domain_file", "problem_file", "pddl_file", "teacher_file", "trace_file")


def cache_folder() -> Path | None:
    """Where lark's compiled tables are kept: ``$XDG_CACHE_HOME/strips_apprentice`` (else
    ``~/.cache/strips_apprentice``), a folder only this user can write (lark's own default is
    the shared temporary folder, and the file is a pickle); None where it cannot be made, as
    from a read-only home: then every process builds its tables."""
    try:
        base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        folder = Path(base) / "strips_apprentice"
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    except (OSError, RuntimeError):  # RuntimeError: no home folder to be found
        return None
    return folder


def cache_name(grammar: str, text: str) -> str:
    """The cache file of grammar file ``grammar`` whose text is ``text``: named by a hash of
    the text and of lark's and Python's versions, so that two versions of the grammar (two
    installs, two checkouts) never overwrite each other's tables. Lark's own check (a hash of
    the grammar, the options and the versions, the file's first line) stays behind it."""
    key = "\0".join((text, lark.__version__, f"{sys.version_info[0]}.{sys.version_info[1]}"))
    return f"{grammar}-{hashlib.sha256(key.encode('utf-8')).hexdigest()[:16]}.lalr"


LOCK_SECONDS = 10.0
"""How long a process waits for another to finish with the cache file before it builds its
parser without the cache (a rebuild takes a few tenths of a second of CPU)."""


def _lark(text: str, grammar: str, transformer: Any) -> Lark:
    """The parser, its tables read from the cache file or built and written to it.

    Lark reads the file given as ``cache=`` and, where the file is missing, stale or corrupt,
    builds the tables and writes them to that same file, in place (its check of the file hashes
    the options, the file's own path among them, so lark cannot be handed a private copy to
    write and then rename). So a process holds an exclusive lock on the folder while lark reads
    or writes the file: processes that start together (an experiment's pool) take turns of a
    few milliseconds, and none reads a file that another is writing; a file left half-written
    by a killed process is corrupt, which lark finds, rebuilds and rewrites. Where the folder
    cannot be locked in :data:`LOCK_SECONDS`, or cannot be written, the parser is built
    without the cache."""
    def build(cache_file: str | bool) -> Lark:
        return Lark(text, parser="lalr", lexer="contextual", start=list(START_SYMBOLS),
                    propagate_positions=True, maybe_placeholders=False, cache=cache_file,
                    transformer=transformer)

    folder = cache_folder()
    if folder is None:
        return build(False)
    try:
        lock = os.open(folder, os.O_RDONLY)
    except OSError:
        return build(False)
    try:
        if not _locked(lock):
            return build(False)
        return build(str(folder / cache_name(grammar, text)))  # lark's own write errors: none
    finally:
        os.close(lock)  # and with it the lock


def _locked(handle: int) -> bool:
    """Take an exclusive lock of ``handle`` within :data:`LOCK_SECONDS`; whether it was."""
    if fcntl is None:
        return False
    deadline = time.monotonic() + LOCK_SECONDS
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)
        except OSError:  # no locks on this file system
            return False


@cache
def parser(grammar: str = "ppddl.lark", transformer: Any = None) -> Lark:
    """LALR(1) parser with a contextual lexer; positions propagated for error messages.

    The compiled tables are cached in a file (:func:`cache_folder`, :func:`cache_name`): a new
    process loads them instead of building them (a tenth of a second); where the file is
    missing, stale (its first line, lark's hash of the grammar, options and versions, differs)
    or corrupt, lark builds them and rewrites it, one process at a time (:func:`_lark`); where
    the folder cannot be written, the parser is built without it.

    ``transformer`` (hashable, one instance per process) is called by the parser on every
    reduction instead of building a tree (lark's ``transformer=`` option; the tables and their
    cache are the same)."""
    return _lark(grammar_path(grammar).read_text(encoding="utf-8"), grammar, transformer)
