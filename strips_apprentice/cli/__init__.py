"""Command line: ``python -m strips_apprentice COMMAND ...``.

Thin: parses arguments, calls the library, prints. Errors go to stderr; exit status 1 on bad
input, 2 on bad usage; a traceback only with ``--debug``. :mod:`.options` holds the argument
types and the option groups; each command family has its module (:mod:`.solve`, :mod:`.learn`,
:mod:`.teach`, :mod:`.check`, :mod:`.experiment`), imported only when its command runs: ``solve``
imports neither the agent and learning layers nor the experiments (issue 19's start-up).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from strips_apprentice.cli.options import COMMAND_HELP, UsageError, add_shared
from strips_apprentice.errors import LanguageWarning, StripsApprenticeError
from strips_apprentice.language import DEFAULT_MAX_FILE_SIZE, max_file_size
from strips_apprentice.resources import shipped_domains

__all__ = ["COMMANDS", "UsageError", "build_parser", "main", "program_name"]

_MODULES = {"solve": "solve", "learn": "learn", "teach": "teach", "check": "check",
            "generate": "check", "experiment": "experiment", "plot": "experiment"}
"""Each command, in the order of the help, and the module of :mod:`strips_apprentice.cli` that
defines its ``add_COMMAND`` (its parser) and ``cmd_COMMAND`` (its run)."""


def _defined(command: str, kind: str) -> Any:
    """``add_COMMAND`` or ``cmd_COMMAND``, its module imported on first use."""
    module = importlib.import_module(f"strips_apprentice.cli.{_MODULES[command]}")
    return getattr(module, f"{kind}_{command}")


def _runner(command: str) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        result: int = _defined(command, "cmd")(args)
        return result
    run.__name__ = run.__qualname__ = f"cmd_{command}"
    return run


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    command: _runner(command) for command in _MODULES}
"""Each command's function, called with the parsed arguments; it returns the exit status."""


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


def build_parser(prog: str | None = None, only: str | None = None) -> argparse.ArgumentParser:
    """The program's parser. With ``only`` (a command's name) that command's options alone are
    built, and the others are bare entries that give the program's help its list: the parser of
    one command needs its module, and ``learn``'s and ``teach``'s import the agent layer."""
    shipped = ", ".join(shipped_domains()) or "none"
    parser = argparse.ArgumentParser(
        prog=prog or program_name(),
        description="Stochastic STRIPS (PPDDL) planning and apprenticeship learning.",
        epilog=f"shipped domains: {shipped}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in _MODULES:
        if only is None or command == only:
            _defined(command, "add")(commands)
        else:
            commands.add_parser(command, help=COMMAND_HELP[command])
    add_shared(commands)
    return parser


def _command_named(argv: Sequence[str]) -> str | None:
    """The command ``argv`` names: its first word that is not an option (the program's own
    options, ``--debug``, ``--version`` and ``--help``, take no value), if it is a command."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in _MODULES else None


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    if isinstance(message, LanguageWarning):
        print(str(message), file=sys.stderr)
    else:
        print(f"warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    # the program's name as invoked when run as a program; the module's when called with argv
    parser = build_parser(None if argv is None else "python -m strips_apprentice",
                          only=_command_named(sys.argv[1:] if argv is None else argv))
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
