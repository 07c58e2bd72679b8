"""The compiled parser's cache: a private folder, used by a new parser, never required; a
missing, stale or corrupt file is rebuilt and rewritten, one process at a time."""

from __future__ import annotations

import fcntl
import os
import stat
import subprocess
import sys
from pathlib import Path

import lark.lark
import lark.utils
import pytest
from lark import Lark

from strips_apprentice.language import grammar
from strips_apprentice.resources import grammar_path

TEXT = "(define (domain d) (:predicates (p)) (:action a :parameters () :effect (p)))"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def cache_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path / "strips_apprentice"


def cache_file(folder: Path) -> Path:
    text = grammar_path("ppddl.lark").read_text(encoding="utf-8")
    return folder / grammar.cache_name("ppddl.lark", text)


def new_parser() -> Lark:
    return grammar.parser.__wrapped__()  # not the process's cached parser


def built_afresh(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """A list that gains an item each time lark compiles the grammar (not read from cache)."""
    calls: list[int] = []
    real = lark.lark.load_grammar

    def counted(*args: object, **kwargs: object) -> object:
        calls.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(lark.lark, "load_grammar", counted)
    return calls


def test_the_cache_lives_in_a_private_folder_and_a_new_parser_reads_it(
        cache_home: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert grammar.cache_folder() == cache_home
    assert stat.S_IMODE(cache_home.stat().st_mode) == 0o700
    builds = built_afresh(monkeypatch)
    first = new_parser()  # built, and the tables written
    assert builds == [1] and cache_file(cache_home).is_file()
    written = cache_file(cache_home).read_bytes()
    second = new_parser()  # read back, the file untouched
    assert builds == [1] and cache_file(cache_home).read_bytes() == written
    assert second.parse(TEXT, start="domain_file") == first.parse(TEXT, start="domain_file")
    assert sorted(p.name for p in cache_home.iterdir()) == [cache_file(cache_home).name]


@pytest.mark.parametrize("content", [b"", b"not a cache\n", b"\x80\x04garbage" * 50])
def test_a_corrupt_cache_file_is_ignored_and_replaced(
        cache_home: Path, monkeypatch: pytest.MonkeyPatch, content: bytes) -> None:
    cache_home.mkdir(mode=0o700)
    cache_file(cache_home).write_bytes(content)
    builds = built_afresh(monkeypatch)
    assert new_parser().parse(TEXT, start="domain_file") is not None
    assert builds == [1] and cache_file(cache_home).read_bytes() != content
    assert new_parser().parse(TEXT, start="domain_file") is not None
    assert builds == [1]  # the replacement is read back
    assert [p.name for p in cache_home.iterdir()] == [cache_file(cache_home).name]


def test_a_stale_cache_file_is_ignored_and_replaced(
        cache_home: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache_home.mkdir(mode=0o700)
    stale = cache_file(cache_home)
    Lark('start: "a"', parser="lalr", cache=str(stale))  # a valid cache of another grammar
    other = stale.read_bytes()
    builds = built_afresh(monkeypatch)
    assert new_parser().parse(TEXT, start="domain_file") is not None
    assert builds == [1] and stale.read_bytes() != other
    new_parser()
    assert builds == [1]


def test_two_versions_of_the_grammar_keep_two_files() -> None:
    a, b = grammar.cache_name("ppddl.lark", "x"), grammar.cache_name("ppddl.lark", "y")
    assert a != b and a.startswith("ppddl.lark-") and a.endswith(".lalr")


def test_no_cache_where_the_folder_cannot_be_made(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))
    assert grammar.cache_folder() is None
    assert new_parser().parse(TEXT, start="domain_file") is not None


def test_no_cache_without_file_locks(cache_home: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # where fcntl cannot be imported (not POSIX): the parser is built, no file written
    monkeypatch.setattr(grammar, "fcntl", None)
    builds = built_afresh(monkeypatch)
    assert new_parser().parse(TEXT, start="domain_file") is not None
    assert builds == [1] and not cache_file(cache_home).exists()


def test_no_cache_where_the_folder_cannot_be_written(
        cache_home: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache_home.mkdir(mode=0o700)
    real = lark.utils.FS.open

    def read_only(name: str, mode: str = "r", **kwargs: object) -> object:
        if "w" in mode:  # as a read-only folder (chmod would not stop root)
            raise PermissionError(13, "Permission denied", name)
        return real(name, mode, **kwargs)

    monkeypatch.setattr(lark.utils.FS, "open", staticmethod(read_only))
    assert new_parser().parse(TEXT, start="domain_file") is not None
    assert list(cache_home.iterdir()) == []


def test_no_cache_while_another_process_holds_the_folder(
        cache_home: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache_home.mkdir(mode=0o700)
    monkeypatch.setattr(grammar, "LOCK_SECONDS", 0.05)
    held = os.open(cache_home, os.O_RDONLY)
    try:
        fcntl.flock(held, fcntl.LOCK_EX)  # another open file: the parser's lock must wait
        assert new_parser().parse(TEXT, start="domain_file") is not None
        assert list(cache_home.iterdir()) == []  # built without the cache, nothing written
    finally:
        os.close(held)
    new_parser()
    assert cache_file(cache_home).is_file()


def test_processes_starting_together_share_one_whole_file(tmp_path: Path) -> None:
    script = ("from strips_apprentice.language.loader import parse_text\n"
              f"assert [d.name for d in parse_text({TEXT!r})] == ['d']\n")
    environment = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    runs = [subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env=environment,
                             stderr=subprocess.PIPE, text=True) for _ in range(4)]
    for run in runs:
        _, err = run.communicate(timeout=120)
        assert run.returncode == 0, err
    folder = tmp_path / "strips_apprentice"
    assert [p.name for p in folder.iterdir()] == [cache_file(folder).name]
    before = cache_file(folder).read_bytes()
    again = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=environment,
                           capture_output=True, text=True, timeout=120, check=False)
    assert again.returncode == 0, again.stderr
    assert cache_file(folder).read_bytes() == before  # whole: read back, not rebuilt
