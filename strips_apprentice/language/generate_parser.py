"""Writing :mod:`strips_apprentice.language.ppddl_parser` from ``grammars/ppddl.lark`` with
lark's stand-alone tool: ``python -m strips_apprentice.language.generate_parser`` (needs lark;
nothing imports this module to parse).

One change is made to the tool's output (:func:`without_logging`): lark's logger, which the
generated code sets to ``CRITICAL`` and never logs at, becomes an object that drops its
messages, so that reading a file does not import :mod:`logging` (4-6 ms with ``threading``,
``traceback`` and ``string``)."""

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


_LOGGING_IMPORT = "import logging\n"
_LOGGER = ('logger: logging.Logger = logging.getLogger("lark")\n'
           "logger.addHandler(logging.StreamHandler())\n")
_LOGGER_LEVEL = "logger.setLevel(logging.CRITICAL)\n"
_QUIET_LOGGER = '''class _QuietLogger:
    """strips_apprentice (language/generate_parser.py): lark's logger, set to CRITICAL, which
    none of the messages below reach, without importing the logging module."""

    def _drop(self, *args, **kwargs):
        pass

    debug = info = warning = error = exception = _drop


logger = _QuietLogger()
'''


def without_logging(text: str) -> str:
    """The stand-alone tool's output with lark's logger a :data:`_QuietLogger <_QUIET_LOGGER>`:
    the logger is made, given a handler and set to ``CRITICAL`` by the three lines replaced,
    and is only ever called at lower levels (``debug``, ``info``, ``warning``, ``exception``).
    Refused (``ValueError``) where the output does not hold those lines once each (a lark
    whose output differs: look again)."""
    for line in (_LOGGING_IMPORT, _LOGGER, _LOGGER_LEVEL):
        if text.count(line) != 1:
            raise ValueError(f"lark's stand-alone output has {text.count(line)} of {line!r}, "
                             "not one: see generate_parser.without_logging")
    text = text.replace(_LOGGING_IMPORT, "").replace(_LOGGER_LEVEL, "")
    text = text.replace(_LOGGER, _QUIET_LOGGER)
    if "logging." in text:
        raise ValueError("lark's stand-alone output uses logging elsewhere: see "
                         "generate_parser.without_logging")
    return text


def generated_text() -> str:
    """The parser module of the shipped grammar, as lark's stand-alone tool writes it with the
    parser's options (LALR(1), contextual lexer, positions propagated, no placeholders, the
    start symbols :data:`~strips_apprentice.language.grammar.START_SYMBOLS`), in a child
    interpreter. The tables are written compressed (a pickle, zlib, base64): as fast to load as
    the literals, and the module half as long, which a process that cannot keep ``.pyc`` files
    (``PYTHONDONTWRITEBYTECODE``, a checkout) compiles in 0.04 s of CPU instead of 0.13."""
    options = ["--lexer", "contextual", "--propagate_positions", "--compress"]
    for start in START_SYMBOLS:
        options += ["--start", start]
    path = grammar_path()
    done = subprocess.run([sys.executable, "-m", "lark.tools.standalone", *options, str(path)],
                          capture_output=True, text=True, encoding="utf-8", check=True)
    digest = grammar_digest(path.read_text(encoding="utf-8"))
    return _HEADER.format(digest=digest) + without_logging(done.stdout)


def main() -> None:
    """Write :data:`GENERATED`."""
    text = generated_text()
    GENERATED.write_text(text, encoding="utf-8")
    print(f"wrote {GENERATED} ({len(text):,} characters) from {grammar_path()}")


if __name__ == "__main__":
    main()
