"""The compiled parser's cache: a private folder, used by a new parser, never required."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from strips_apprentice.language import grammar

TEXT = "(define (domain d) (:predicates (p)) (:action a :parameters () :effect (p)))"


def test_the_cache_lives_in_a_private_folder_and_a_new_parser_reads_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    where = grammar._cache_file("ppddl.lark")
    assert isinstance(where, str) and Path(where).parent == tmp_path / "strips_apprentice"
    assert stat.S_IMODE((tmp_path / "strips_apprentice").stat().st_mode) == 0o700
    first = grammar.parser.__wrapped__()  # built, and the tables written
    assert Path(where).is_file()
    second = grammar.parser.__wrapped__()  # read back
    assert second.parse(TEXT, start="domain_file") == first.parse(TEXT, start="domain_file")


def test_no_cache_where_the_folder_cannot_be_made(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))
    assert grammar._cache_file("ppddl.lark") is False
    assert grammar.parser.__wrapped__().parse(TEXT, start="domain_file") is not None
