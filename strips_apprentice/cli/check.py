"""``check`` and ``generate``: validate files without grounding; write new problems."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.cli.options import COMMAND_HELP, UsageError, count, positive, seed_type
from strips_apprentice.errors import StripsApprenticeError
from strips_apprentice.generators import GENERATORS, MINIMUM_SIZE, generate_problem
from strips_apprentice.language import load_each


def add_check(commands: Any) -> None:
    check = commands.add_parser(
        "check", help=COMMAND_HELP["check"],
        description="Parse and check DOMAIN, and every problem of PROBLEM (or of DOMAIN's own "
                    "file when it holds problems too), without grounding: each error is "
                    "reported with its file, line and column. Exit status 1 when any fails.")
    check.add_argument("domain", metavar="DOMAIN",
                       help="domain file, a shipped domain's name, or - (standard input)")
    check.add_argument("problem", metavar="PROBLEM", nargs="?",
                       help="problem file, the name of a problem beside the domain, or -")


def add_generate(commands: Any) -> None:
    generate = commands.add_parser(
        "generate", help=COMMAND_HELP["generate"],
        description="Write a problem of the given size (the combination lock and the Wumpus "
                    "world: a domain and its problem in one file). The same seed writes the "
                    "same bytes.")
    generate.add_argument("generator", metavar="DOMAIN", choices=sorted(GENERATORS),
                          help=f"one of: {', '.join(sorted(GENERATORS))}")
    generate.add_argument("--size", type=positive(int), required=True,
                          help="blocks, bits or grid side")
    generate.add_argument("--seed", type=seed_type, default=0,
                          help="seed of the random layout (default 0)")
    generate.add_argument("-o", "--output", type=Path, metavar="FILE",
                          help="file to write, atomically (default: stdout)")


def cmd_check(args: argparse.Namespace) -> int:
    domain, problems = load_each(args.domain, args.problem)
    d = domain.as_written[0] if domain.as_written else domain.domain  # the file's own words
    print(f"{domain.domain_source.path}: domain {d.name}: {count(len(d.types), 'type')}, "
          f"{count(len(d.predicates), 'predicate')}, {count(len(d.actions), 'action')}: ok")
    failed = 0
    for each in problems:
        if isinstance(each, StripsApprenticeError):
            failed += 1
            print(str(each), file=sys.stderr)
        elif each.problem_source is not None:
            p = each.as_written[1] if each.as_written else each.problem
            assert p is not None
            print(f"{each.problem_source.path}: problem {p.name}: "
                  f"{count(len(p.objects), 'object')}, {count(len(p.init), 'initial atom')}: ok")
    if failed:
        print(f"{failed} of {count(len(problems), 'problem')} failed "
              f"{'its' if failed == 1 else 'their'} checks", file=sys.stderr)
    return 1 if failed else 0


def cmd_generate(args: argparse.Namespace) -> int:
    if args.size < MINIMUM_SIZE[args.generator]:
        raise UsageError(f"argument --size: {args.generator} needs a size of at least "
                         f"{MINIMUM_SIZE[args.generator]}, not {args.size}")
    generate_problem(args.generator, args.size, np.random.default_rng(args.seed),
                     args.output or "-", args.max_file_size)  # refused over the limit, streamed
    if args.output is not None and str(args.output) != "-":
        print(f"wrote {args.output}", file=sys.stderr)
    return 0
