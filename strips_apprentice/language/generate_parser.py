"""Writing :mod:`strips_apprentice.language.ppddl_parser` from ``grammars/ppddl.lark`` with
lark's stand-alone tool: ``python -m strips_apprentice.language.generate_parser`` (needs lark;
nothing imports this module to parse)."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

from strips_apprentice.language.grammar import START_SYMBOLS
from strips_apprentice.resources import grammar_path

GENERATED = Path(__file__).with_name("ppddl_parser.py")
"""The generated parser module."""

_HEADER = ("# Generated from grammars/ppddl.lark (sha256 {digest}) by lark's stand-alone tool:\n"
           "# do not edit; after changing the grammar, run "
           "`python -m strips_apprentice.language.generate_parser`.\n")


def grammar_digest(text: str) -> str:
    """The sha256 of the grammar's text, written in the generated module's first line: the
    module is out of date where it differs from the grammar file's. (Lark's tool numbers the
    parser's states in no fixed order, not even under one ``PYTHONHASHSEED``, so two
    generations of one grammar differ in text: the module cannot be checked by writing it
    again and comparing.)"""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def recorded_digest(module_text: str) -> str | None:
    """The grammar digest in a generated module's first line (None if there is none)."""
    first = module_text.split("\n", 1)[0]
    start = first.find("(sha256 ")
    return first[start + len("(sha256 "): first.find(")", start)] if start >= 0 else None


def generated_text() -> str:
    """The parser module of the shipped grammar, as lark's stand-alone tool writes it with the
    parser's options (LALR(1), contextual lexer, positions propagated, no placeholders, the
    start symbols :data:`~strips_apprentice.language.grammar.START_SYMBOLS`), in a child
    interpreter."""
    options = ["--lexer", "contextual", "--propagate_positions"]
    for start in START_SYMBOLS:
        options += ["--start", start]
    path = grammar_path()
    done = subprocess.run([sys.executable, "-m", "lark.tools.standalone", *options, str(path)],
                          capture_output=True, text=True, encoding="utf-8", check=True)
    digest = grammar_digest(path.read_text(encoding="utf-8"))
    return _HEADER.format(digest=digest) + done.stdout


def main() -> None:
    """Write :data:`GENERATED`."""
    text = generated_text()
    GENERATED.write_text(text, encoding="utf-8")
    print(f"wrote {GENERATED} ({len(text):,} characters) from {grammar_path()}")


if __name__ == "__main__":
    main()
