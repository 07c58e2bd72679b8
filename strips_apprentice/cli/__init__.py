"""Command line: ``python -m strips_apprentice COMMAND ...``.

Thin: parses arguments, calls the library, prints. Errors go to stderr; exit status 1 on bad
input, 2 on bad usage; a traceback only with ``--debug``. :mod:`.options` holds the argument
types and the option groups; each command family has its module (:mod:`.solve`, :mod:`.learn`,
:mod:`.teach`, :mod:`.check`, :mod:`.experiment`).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from strips_apprentice.cli.check import add_check, add_generate, cmd_check, cmd_generate
from strips_apprentice.cli.experiment import add_experiment, add_plot, cmd_experiment, cmd_plot
from strips_apprentice.cli.learn import add_learn, cmd_learn
from strips_apprentice.cli.options import UsageError, add_shared
from strips_apprentice.cli.solve import add_solve, cmd_solve
from strips_apprentice.cli.teach import add_teach, cmd_teach
from strips_apprentice.errors import LanguageWarning, StripsApprenticeError
from strips_apprentice.language import DEFAULT_MAX_FILE_SIZE, max_file_size
from strips_apprentice.resources import shipped_domains

__all__ = ["COMMANDS", "UsageError", "build_parser", "main", "program_name"]

COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "solve": cmd_solve, "learn": cmd_learn, "check": cmd_check, "generate": cmd_generate,
    "teach": cmd_teach, "experiment": cmd_experiment, "plot": cmd_plot}
"""Each command's function, called with the parsed arguments; it returns the exit status."""

_PARSERS = (add_solve, add_learn, add_teach, add_check, add_generate, add_experiment, add_plot)
"""Each command's parser, in the order of the help."""


def _version() -> str:
    from strips_apprentice import __version__

    return __version__


def program_name(argv0: str | None = None) -> str:
    """The program as it was invoked: ``strips-apprentice`` (the installed script, or whatever
    it is called), or ``python -m strips_apprentice``."""
    name = os.path.basename(sys.argv[0] if argv0 is None else argv0)
    if name in ("", "-c", "__main__.py") or name.endswith(".py"):
        return "python -m strips_apprentice"
    return name


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    shipped = ", ".join(shipped_domains()) or "none"
    parser = argparse.ArgumentParser(
        prog=prog or program_name(),
        description="Stochastic STRIPS (PPDDL) planning and apprenticeship learning.",
        epilog=f"shipped domains: {shipped}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in _PARSERS:
        add(commands)
    add_shared(commands)
    return parser


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    if isinstance(message, LanguageWarning):
        print(str(message), file=sys.stderr)
    else:
        print(f"warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    # the program's name as invoked when run as a program; the module's when called with argv
    parser = build_parser(None if argv is None else "python -m strips_apprentice")
    args = parser.parse_args(argv)
    args.prog = parser.prog
    shown = warnings.showwarning
    warnings.showwarning = _show_warning  # restored in `finally`: nothing global stays changed
    try:
        with max_file_size(getattr(args, "max_file_size", DEFAULT_MAX_FILE_SIZE)):
            return COMMANDS[args.command](args)
    except StripsApprenticeError as error:
        if args.debug:
            raise
        print(str(error), file=sys.stderr)
        return 1
    except UsageError as error:  # as argparse reports its own: the usage line, then the error
        command = getattr(args, "subparser", parser)
        print(f"{command.format_usage()}{command.prog}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): stop quietly, as other command-line tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except MemoryError:
        if args.debug:
            raise
        limits = [f"--{name.replace('_', '-')}" for name in
                  ("max_memory", "max_states", "max_actions", "max_file_size")
                  if hasattr(args, name)]
        lower = ", ".join(limits[:-1]) + " or " * (len(limits) > 1) + "".join(limits[-1:])
        print(f"error: out of memory in {args.command}; "
              f"{f'lower {lower}, or ' if limits else ''}solve a smaller problem", file=sys.stderr)
        return 1
    finally:
        warnings.showwarning = shown
