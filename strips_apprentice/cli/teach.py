"""``teach``: be the teacher of a learning agent, every demonstration recorded."""

from __future__ import annotations

import argparse
import shlex
import shutil
import sys
import textwrap
from pathlib import Path
from typing import Any

from strips_apprentice.agent import (
    COMMAND_LINE_EXPLORE_DEAD_ENDS,
    DEFAULT_HIDDEN,
    PERSON,
    ProtocolSettings,
    TeachingSession,
    TraceRecorder,
    learning_run,
)
from strips_apprentice.cli.options import (
    COMMAND_HELP,
    UsageError,
    add_discounting,
    add_learner,
    add_limits,
    check_horizon,
    count,
    format_horizon,
    ground_actions,
    naming,
    number,
    positive,
    seed_type,
)
from strips_apprentice.language import STDIN, load, write_condition
from strips_apprentice.model import FALSE


def add_teach(commands: Any) -> None:
    teach = commands.add_parser(
        "teach", help=COMMAND_HELP["teach"],
        description="Teach a learning agent yourself. Before each episode the student reports "
                    "what it expects and what it does not know; you decide whether to "
                    "demonstrate, picking actions from a numbered list. Every demonstration is "
                    "recorded to a trace file as it happens (replay it with learn --teacher "
                    "FILE). End of input, Ctrl-C and 'q' end the session, keeping the "
                    "recording.")
    teach.add_argument("domain", metavar="DOMAIN",
                       help="domain file, or a shipped domain's name (not -: your answers "
                            "come on standard input)")
    teach.add_argument("problem", metavar="PROBLEM", nargs="?",
                       help="problem file, or the name of a problem beside the domain")
    add_learner(teach, rewards=False)
    teach.add_argument("--samples", type=positive(int), metavar="M",
                       help="m, samples per outcome parameter (default: Hoeffding's of "
                            "epsilon_T 0.2 and delta 0.05)")
    teach.add_argument("--rmax", type=number,
                       help="R_max: the trap pays it on entry and at every step (default: the "
                            "optimistic bound from the rewards, the horizon and gamma)")
    add_discounting(teach)
    add_limits(teach)
    teach.add_argument("--episodes", type=positive(int), metavar="N",
                       help="stop after N episodes (default: when you quit)")
    teach.add_argument("--seed", type=seed_type, default=0,
                       help="seed of the episodes' outcomes (default 0)")
    teach.add_argument("--record", type=Path, metavar="FILE",
                       help="trace file to write (default: PROBLEM.trace here, never "
                            "overwriting one)")
    teach.add_argument("--load-learners", type=Path, metavar="FILE",
                       help="the student starts from learners saved by learn --save-learners")


class _Terminal:
    """The console of a ``teach`` session: stdout and line input (with line editing on a
    terminal)."""

    def __init__(self) -> None:
        if sys.stdin.isatty():
            import readline  # noqa: F401  (arrow keys and history for input())

    def show(self, text: str) -> None:
        if sys.stdout.isatty():  # wrap long lines under their indent
            width = shutil.get_terminal_size().columns - 1
            text = "\n".join(
                line if len(line) <= width else textwrap.fill(
                    line, width, subsequent_indent=" " * (len(line) - len(line.lstrip()) + 4))
                for line in text.split("\n"))
        print(text, flush=True)

    def ask(self, prompt: str) -> str:
        return input(prompt)


def _free_path(name: str) -> Path:
    path = Path(f"{name}.trace")
    suffix = 2
    while path.exists():
        path = Path(f"{name}-{suffix}.trace")
        suffix += 1
    return path


def _replay_command(args: argparse.Namespace, path: Path) -> str:
    """The ``learn`` command that replays a ``teach`` session's recording with its settings."""
    words = [f"{args.prog} learn", args.domain,
             *([args.problem] if args.problem else []), "--agent", args.agent]
    for option in ("preconditions", "outcomes", "samples", "rmax", "gamma", "horizon"):
        if getattr(args, option) is not None:
            words += [f"--{option}", str(getattr(args, option))]
    if args.granularity is not None:
        words += ["--granularity", args.granularity]
    if args.hidden != DEFAULT_HIDDEN:
        words += ["--hidden", ",".join(args.hidden)]
    if args.load_learners is not None:
        words += ["--load-learners", str(args.load_learners)]
    if args.unknown_outcomes != "best":
        words += ["--unknown-outcomes", args.unknown_outcomes]
    if args.explore_dead_ends != COMMAND_LINE_EXPLORE_DEAD_ENDS:
        words.append("--explore-dead-ends" if args.explore_dead_ends else "--no-explore-dead-ends")
    words += ["--teacher", str(path), "--seed", str(args.seed)]
    return " ".join(shlex.quote(w) if i > 0 else w for i, w in enumerate(words))


def cmd_teach(args: argparse.Namespace) -> int:
    check_horizon(args)
    if STDIN in (args.domain, args.problem):
        raise UsageError("teach reads your answers from standard input: give DOMAIN and PROBLEM "
                         "as files, not '-'")
    loaded = load(args.domain, args.problem)
    problem = loaded.require_problem()
    setup = learning_run(
        loaded, args.agent, ProtocolSettings("autonomous"), gamma=args.gamma,
        horizon=args.horizon, hidden=args.hidden,
        environment={"max_states": args.max_states, "rmax": args.rmax,
                     "max_memory": args.max_memory},
        preconditions=args.preconditions, outcomes=args.outcomes,
        granularity=args.granularity, samples=args.samples,
        explore_dead_ends=args.explore_dead_ends, unknown_outcomes=args.unknown_outcomes)
    env, agent, gamma, horizon = setup.env, setup.agent(), setup.env.gamma, setup.env.horizon
    if args.load_learners is not None:
        agent.load_learners(args.load_learners)
    path = args.record if args.record is not None else _free_path(problem.name)
    console = _Terminal()
    console.show(f"{naming(loaded)}: {count(len(env.states), 'state')}, "
                 f"{ground_actions(env.n_actions, env.hidden)}; student "
                 f"{args.agent} ({agent.settings.preconditions} preconditions, "
                 f"{agent.settings.outcomes} probabilities, m = {agent.samples}); gamma "
                 f"{gamma:g}, horizon {format_horizon(horizon)}")
    console.show(f"goal: {write_condition(problem.goal) if problem.goal != FALSE else 'none'}")
    console.show(f"recording to {path}")
    with TraceRecorder(path, env, PERSON) as recorder:
        summary = TeachingSession(agent, console, recorder, args.seed, args.episodes).run()
    if summary.ended_by in ("interrupt", "end of input"):  # the cursor is after a prompt
        console.show("")
    recorded = (f"{count(recorder.demonstrations, 'demonstration')} "
                f"({count(recorder.steps, 'step')}) recorded in {path}"
                if recorder.demonstrations else "nothing recorded (no file written)")
    console.show(f"Session over ({summary.ended_by}) after "
                 f"{count(len(summary.episodes), 'episode')}: {recorded}.")
    if recorder.demonstrations:
        console.show(f"Replay them: {_replay_command(args, path)}")
    return 130 if summary.ended_by == "interrupt" else 0
