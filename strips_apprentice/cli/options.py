"""The argparse types and the option groups of the commands, each written once: the problem,
discounting, the learner, the limits and the output.

Light on purpose: every command imports it, so the agent and learning layers are imported only
where the learner's options are built (:func:`add_learner`, :func:`hidden_type`), by ``learn``
and ``teach``, never by ``solve``."""

from __future__ import annotations

import argparse
import math
from typing import Any

from strips_apprentice.grounding import DEFAULT_MAX_STATES, DEFAULT_SHARE, parse_size
from strips_apprentice.language import DEFAULT_MAX_FILE_SIZE, Loaded, shorten

COMMAND_HELP = {
    "solve": "ground a problem and solve it exactly",
    "learn": "run a learning agent with a teacher (the apprenticeship protocol)",
    "teach": "be the teacher: demonstrate to a learning agent, recorded",
    "check": "validate a domain (and problem) without solving",
    "generate": "write a new problem for a shipped domain",
    "experiment": "run experiment files: seeded trials in parallel, into SQLite",
    "plot": "redraw the figure of a results folder",
}
"""Each command's line in the program's help, here so that the help lists every command without
importing the modules of the others (:func:`strips_apprentice.cli.build_parser`)."""


class UsageError(Exception):
    """Bad usage found after argparse (exit status 2)."""


def horizon_type(text: str) -> float:
    if text.lower() in ("inf", "infinite", "infinity"):
        return math.inf
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number or 'inf', not '{shorten(text)}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"the horizon must be >= 0, not {shorten(text)}")
    return value


def number(text: str) -> float:
    """A finite float: 'nan' and 'inf' are no values an option can mean."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not '{shorten(text)}'") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, not {shorten(text)}")
    return value


def interval(low: float, high: float, open_low: bool = False) -> Any:
    """A number in [low, high], or (low, high] with ``open_low``."""
    def parse(text: str) -> float:
        value = number(text)
        if not (low < value if open_low else low <= value) or value > high:
            written = f"{'(' if open_low else '['}{low:g}, {high:g}]"
            raise argparse.ArgumentTypeError(
                f"expected a number in {written}, not {shorten(text)}")
        return value
    return parse


fraction = interval(0, 1)
probability = interval(0, 1, open_low=True)


def below_one(text: str) -> float:
    value = number(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), not {shorten(text)}")
    return value


def positive(kind: type) -> Any:
    noun = "whole number" if kind is int else "finite number"

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            value = _whole(text) if kind is int else None  # 1e6 for a count
            if value is None:
                raise argparse.ArgumentTypeError(
                    f"expected a {noun}, not '{shorten(text)}'") from None
        if not value > 0 or not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a positive {noun}, not {shorten(text)}")
        return value
    return parse


def _whole(text: str) -> int | None:
    """A whole number written as a float (``1e6``), else None."""
    try:
        value = float(text)
    except ValueError:
        return None
    return int(value) if math.isfinite(value) and value.is_integer() else None


def memory_size(text: str) -> int:
    """--max-memory: a size by :func:`~strips_apprentice.grounding.parse_size`'s rule."""
    try:
        return parse_size(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def file_size(text: str) -> int | None:
    """--max-file-size: a size by the same rule; ``0`` for no limit (None)."""
    try:
        return parse_size(text, minimum=0) or None
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


SIZE_RULE = "K, M, G binary (or KiB, MiB, GiB), kB, MB, GB decimal"
"""The units of every SIZE option, as their help says."""


def seed_type(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number, not '{shorten(text)}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, not {shorten(text)}")
    return value


def hidden_type(text: str) -> tuple[str, ...]:
    from strips_apprentice.agent import HIDDEN

    parts = tuple(h.strip() for h in text.split(",") if h.strip())
    unknown = [h for h in parts if h not in HIDDEN]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"takes {', '.join(HIDDEN)}, comma separated, not '{shorten(unknown[0])}'")
    return parts


# ---------------------------------------------------------------------- option groups
def add_discounting(command: argparse.ArgumentParser) -> None:
    command.add_argument("--gamma", type=fraction,
                         help="discount (default: the problem's, else 1)")
    command.add_argument("--horizon", type=horizon_type,
                         help="steps, or 'inf' (default: the problem's, else 100; inf if "
                              "gamma<1)")


def add_learner(command: argparse.ArgumentParser, rewards: bool) -> None:
    """The student: its preset and the learners that override the preset's."""
    from strips_apprentice.agent import (
        AGENTS,
        COMMAND_LINE_EXPLORE_DEAD_ENDS,
        DEFAULT_HIDDEN,
        PRECONDITION_LEARNERS,
        UNKNOWN_OUTCOMES,
    )
    from strips_apprentice.learning import GRANULARITIES, OUTCOME_LEARNERS, REWARD_LEARNERS

    command.add_argument("--agent", choices=sorted(AGENTS), default="kwik-mbp",
                         help="kwik, mbp, kwik-mbp (default; the blocks-world mix of Figure 2) "
                              "or kwik-mbp-dbn (MBP factored transitions with KWIK rewards; the "
                              "Wumpus mix)")
    command.add_argument("--preconditions", choices=PRECONDITION_LEARNERS,
                         help="override the agent's precondition learner (default: the agent's)")
    command.add_argument("--outcomes", choices=OUTCOME_LEARNERS,
                         help="override the agent's outcome-probability learner (default: the "
                              "agent's)")
    if rewards:
        command.add_argument("--rewards", choices=REWARD_LEARNERS,
                             help="override the agent's reward learner, used with --hidden "
                                  "rewards (default: the agent's)")
    command.add_argument("--granularity", choices=GRANULARITIES,
                         help="outcome parameters per action schema (default), per state and "
                              "ground action (tabular), or per part of an effect, a factor of "
                              "its DBN (factored; the default of kwik-mbp-dbn) (default: the "
                              "agent's)")
    command.add_argument("--hidden", type=hidden_type, default=",".join(DEFAULT_HIDDEN),
                         help="what the agent must learn, comma separated, of preconditions, "
                              "probabilities and rewards (the amounts; their structure is "
                              "told) (default preconditions,probabilities)")
    command.add_argument("--explore-dead-ends", action=argparse.BooleanOptionalAction,
                         default=COMMAND_LINE_EXPLORE_DEAD_ENDS,
                         help="in a believed dead end, try its actions in turn (beyond the "
                              "paper; default: on here, off for the paper's agent in the "
                              "library and the Figure 2 experiments)")
    command.add_argument("--unknown-outcomes", choices=UNKNOWN_OUTCOMES, default="best",
                         help="an outcome distribution not yet known, where the precondition is "
                              "known to hold: worth its best outcome (best, default; beyond the "
                              "paper) or a step into the trap S_max (trap, the paper's section "
                              "3.2)")


def add_limits(command: argparse.ArgumentParser) -> None:
    """--max-states and --max-memory: the limits of building the reachable MDP (or the search's
    graph)."""
    command.add_argument("--max-states", type=positive(int), default=DEFAULT_MAX_STATES,
                         help="stop when more states are reachable "
                              f"(default {DEFAULT_MAX_STATES:,})")
    command.add_argument("--max-memory", type=memory_size, metavar="SIZE",
                         help="memory budget of the reachable MDP or of the search graph, "
                              f"e.g. 800M or 4G ({SIZE_RULE}) (default: "
                              f"{round(DEFAULT_SHARE * 100)}%% of the available memory)")


def add_output(command: argparse.ArgumentParser) -> None:
    command.add_argument("--format", choices=("text", "json"), default="text",
                         help="text for people (default) or json for programs")


def add_shared(commands: Any) -> None:
    """The options every command takes, and --max-file-size of those that parse files."""
    for command in commands.choices.values():  # --debug after the command name works too
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks on errors")
        command.set_defaults(subparser=command)  # its usage line for errors found after argparse
    for name in ("solve", "learn", "teach", "check", "generate"):
        commands.choices[name].add_argument(
            "--max-file-size", type=file_size, default=DEFAULT_MAX_FILE_SIZE, metavar="SIZE",
            help=f"refuse to write a file above SIZE, e.g. 200MB or 2G ({SIZE_RULE}; 0: no "
                 f"limit) (default {DEFAULT_MAX_FILE_SIZE // 10**6}MB)" if name == "generate" else
            f"refuse to parse a file above SIZE, e.g. 200MB or 2G ({SIZE_RULE}; 0: no "
            f"limit) (default {DEFAULT_MAX_FILE_SIZE // 10**6}MB; parsing holds up to 50 "
            "bytes of memory per byte of input)")


# ---------------------------------------------------------------------- shared by the commands
def format_horizon(h: float) -> str:
    return "inf" if math.isinf(h) else str(int(h))


def check_horizon(args: argparse.Namespace) -> None:
    if args.horizon is not None and math.isinf(args.horizon) and args.gamma is not None \
            and args.gamma >= 1:
        raise UsageError("--horizon inf needs --gamma below 1")


def count(n: int, noun: str, plural: str | None = None) -> str:
    """``1 step``, ``2 steps``, ``1,000 states``: a number and its noun, singular for one."""
    return f"{n:,} {noun if n == 1 else plural or noun + 's'}"


def naming(loaded: Loaded) -> str:
    """``domain D, problem P (FILE)``: the names the files declare, and the problem's file as
    the user named it (``p3`` is ``problem blocksworld-3 (domains/blocksworld/p3.pddl)``)."""
    problem = loaded.require_problem()
    source = loaded.problem_source
    return (f"domain {loaded.domain.name}, problem {problem.name}"
            + (f" ({source.path})" if source is not None else ""))


def ground_actions(n: int, hidden: tuple[str, ...]) -> str:
    """The ground actions of a learning environment, and why they may be more than solve's."""
    if "preconditions" not in hidden:
        return count(n, "ground action")
    return (f"{count(n, 'ground action')} (every typed binding: the preconditions are hidden; "
            "solve counts only those that static facts allow)")
