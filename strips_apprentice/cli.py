"""Command line: ``python -m strips_apprentice {solve,check,generate} ...``.

Thin: parses arguments, calls the library, prints. Errors go to stderr; exit status 1 on bad
input, 2 on bad usage; a traceback only with ``--debug``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import shlex
import shutil
import sys
import textwrap
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.agent import (
    AGENTS,
    HIDDEN,
    PROTOCOLS,
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    run,
    settings_warnings,
)
from strips_apprentice.agent.agents import PRECONDITION_LEARNERS
from strips_apprentice.agent.export import export_text
from strips_apprentice.agent.interactive import PERSON, TeachingSession
from strips_apprentice.agent.traces import ReplayTeacher, TraceRecorder, make_teacher
from strips_apprentice.errors import LanguageWarning, StripsApprenticeError
from strips_apprentice.files import write_atomically
from strips_apprentice.generators import GENERATORS, MINIMUM_SIZE, generate_problem
from strips_apprentice.grounding import DEFAULT_MAX_STATES
from strips_apprentice.grounding.budget import DEFAULT_SHARE, parse_size
from strips_apprentice.grounding.grounder import MAX_GROUND_ACTIONS
from strips_apprentice.language import Loaded, load, load_each, load_teacher
from strips_apprentice.language.loader import STDIN
from strips_apprentice.language.source import shorten
from strips_apprentice.language.transformer import DEFAULT_MAX_FILE_SIZE, max_file_size
from strips_apprentice.language.writer import write_condition
from strips_apprentice.learning import GRANULARITIES, OUTCOME_LEARNERS, REWARD_LEARNERS
from strips_apprentice.model import FALSE
from strips_apprentice.planning.fond import FOND_PLANNERS
from strips_apprentice.planning.search import HEURISTICS
from strips_apprentice.planning.ssp import DEAD_END_RULES, DEFAULT_PENALTY, DeadEnds
from strips_apprentice.progress import Phases, progress_bar
from strips_apprentice.resources import shipped_domains
from strips_apprentice.solving import (
    AUTO_MAX_STATES,
    DEFAULT_EPSILON,
    PLANNERS,
    SolveReport,
    planning_settings,
    solve_problem,
)


class UsageError(Exception):
    """Bad usage found after argparse (exit status 2)."""


def _horizon(text: str) -> float:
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


def _number(text: str) -> float:
    """A finite float: 'nan' and 'inf' are no values an option can mean."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not '{shorten(text)}'") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, not {shorten(text)}")
    return value


def _interval(low: float, high: float, open_low: bool = False) -> Any:
    """A number in [low, high], or (low, high] with ``open_low``."""
    def parse(text: str) -> float:
        value = _number(text)
        if not (low < value if open_low else low <= value) or value > high:
            interval = f"{'(' if open_low else '['}{low:g}, {high:g}]"
            raise argparse.ArgumentTypeError(
                f"expected a number in {interval}, not {shorten(text)}")
        return value
    return parse


_fraction = _interval(0, 1)
_probability = _interval(0, 1, open_low=True)


def _below_one(text: str) -> float:
    value = _number(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), not {shorten(text)}")
    return value


def _positive(kind: type) -> Any:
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


def _memory_size(text: str) -> int:
    """--max-memory: a size such as 800M or 4G (binary units) or a number of bytes."""
    try:
        return parse_size(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number, not '{shorten(text)}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, not {shorten(text)}")
    return value


def _hidden(text: str) -> tuple[str, ...]:
    hidden = tuple(h.strip() for h in text.split(",") if h.strip())
    unknown = [h for h in hidden if h not in HIDDEN]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"takes {', '.join(HIDDEN)}, comma separated, not '{shorten(unknown[0])}'")
    return hidden


def _version() -> str:
    from strips_apprentice import __version__

    return __version__


DEFAULT_HIDDEN = ("preconditions", "probabilities")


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

    solve = commands.add_parser(
        "solve", help="ground a problem and solve it exactly",
        description="Ground DOMAIN/PROBLEM, build the reachable MDP and solve it exactly.")
    solve.add_argument("domain", metavar="DOMAIN",
                       help="domain file, or the name of a shipped domain; a file holding both "
                            "a domain and a problem needs no PROBLEM")
    solve.add_argument("problem", metavar="PROBLEM", nargs="?",
                       help="problem file, or the name of a problem in the domain's folder")
    solve.add_argument("--gamma", type=_fraction, help="discount (default: the problem's, else 1)")
    solve.add_argument("--horizon", type=_horizon,
                       help="steps, or 'inf' (default: the problem's, else 100; inf if gamma<1)")
    solve.add_argument("--epsilon", type=_positive(float), default=DEFAULT_EPSILON,
                       help="value-iteration accuracy: the greedy policy is epsilon-optimal "
                            f"(default {DEFAULT_EPSILON:g})")
    solve.add_argument("--simulate", type=_positive(int), metavar="N",
                       help="also run N simulated episodes and report their returns")
    solve.add_argument("--seed", type=_seed,
                       help="seed of the simulated runs and of LRTDP's trials (default 0)")
    _add_limits(solve)
    solve.add_argument("--max-actions", type=_positive(int), default=MAX_GROUND_ACTIONS,
                       metavar="N", help="refuse, before grounding, a problem with more ground "
                                         f"actions (default {MAX_GROUND_ACTIONS:,})")
    solve.add_argument("--format", choices=("text", "json"), default="text",
                       help="text for people (default) or json for programs")
    solve.add_argument("--export-graph", type=Path, metavar="FILE",
                       help="also write the reachable state graph as GraphML (networkx)")
    # planners and stochastic shortest paths (gamma 1, horizon inf)
    solve.add_argument("--planner", choices=(*PLANNERS, *FOND_PLANNERS), default="auto",
                       help="vi: enumerate the reachable MDP and solve it exactly; lao (ILAO*) "
                            "or lrtdp: heuristic search from s0 over lazily grounded states; "
                            f"auto (default): vi up to {AUTO_MAX_STATES:,} reachable states, "
                            "else lao; strong-cyclic: FOND, a policy that reaches the goal "
                            "whatever branch each oneof takes (rewards ignored)")
    solve.add_argument("--heuristic", choices=HEURISTICS, default="hmax",
                       help="admissible heuristic of lao/lrtdp: hmax (h_max of the all-outcomes "
                            "determinization, default) or blind (no distance information)")
    solve.add_argument("--dead-ends", choices=tuple(DEAD_END_RULES), default="penalty",
                       help="SSP dead-end rule (gamma 1, horizon inf): penalty (give up at cost "
                            "D, default) or maxprob (goal probability first, then reward; vi "
                            "only)")
    solve.add_argument("--dead-end-penalty", type=_positive(float), default=DEFAULT_PENALTY,
                       metavar="D", help=f"the penalty D (default {DEFAULT_PENALTY:g})")

    learn = commands.add_parser(
        "learn", help="run a learning agent with a teacher (the apprenticeship protocol)",
        description="Run a model-learning agent on DOMAIN/PROBLEM: it is told the outcomes' "
                    "effects and the rewards, and learns what is hidden (preconditions and "
                    "outcome probabilities by default).")
    learn.add_argument("domain", metavar="DOMAIN", help="domain file, or a shipped domain's name")
    learn.add_argument("problem", metavar="PROBLEM", nargs="?",
                       help="problem file, or the name of a problem beside the domain")
    learn.add_argument("--agent", choices=sorted(AGENTS), default="kwik-mbp",
                       help="kwik, mbp, kwik-mbp (default; the blocks-world mix of Figure 2) or "
                            "kwik-mbp-dbn (MBP factored transitions with KWIK rewards; the "
                            "Wumpus mix)")
    learn.add_argument("--preconditions", choices=PRECONDITION_LEARNERS,
                       help="override the agent's precondition learner (default: the agent's)")
    learn.add_argument("--outcomes", choices=OUTCOME_LEARNERS,
                       help="override the agent's outcome-probability learner (default: the "
                            "agent's)")
    learn.add_argument("--rewards", choices=REWARD_LEARNERS,
                       help="override the agent's reward learner, used with --hidden rewards "
                            "(default: the agent's)")
    learn.add_argument("--granularity", choices=GRANULARITIES,
                       help="outcome parameters per action schema (default), per state and "
                            "ground action (tabular), or per part of an effect, a factor of "
                            "its DBN (factored; the default of kwik-mbp-dbn) (default: the "
                            "agent's)")
    learn.add_argument("--hidden", type=_hidden, default="preconditions,probabilities",
                       help="what the agent must learn, comma separated, of preconditions, "
                            "probabilities and rewards (the amounts; their structure is told) "
                            "(default preconditions,probabilities)")
    learn.add_argument("--teacher", help="teacher file, the name of a teacher beside the "
                                         "domain (default: the domain's only teacher), or a "
                                         "recording FILE.trace to replay")
    learn.add_argument("--protocol", choices=PROTOCOLS, default="value",
                       help="value: the teacher demonstrates when the agent's expected value "
                            "falls short of its own (Algorithm 1, default); no-communication: "
                            "after an episode whose return fell short; observation: after "
                            "watching --observe-episodes episodes; autonomous: no teacher")
    learn.add_argument("--episodes", type=_positive(int), default=20,
                       help="episodes to run (default 20)")
    learn.add_argument("--seed", type=_seed, default=0, help="seed of the run (default 0)")
    learn.add_argument("--epsilon", type=_positive(float), default=None,
                       help="the teacher's tolerance epsilon (default: 10%% of the problem's "
                            "value range V_max - V_min)")
    learn.add_argument("--k", type=_positive(float), default=None,
                       help="accuracy factor k (default 2; 4 for the observation protocol)")
    learn.add_argument("--observe-episodes", type=_positive(int), default=5,
                       help="episodes per observation phase (observation protocol; default 5)")
    learn.add_argument("--samples", type=_positive(int),
                       help="m, samples per outcome parameter (default: Hoeffding of "
                            "--epsilon-t and --delta)")
    learn.add_argument("--epsilon-t", type=_below_one, default=0.2,
                       help="accuracy of the outcome probabilities (default 0.2)")
    learn.add_argument("--delta", type=_below_one, default=0.05,
                       help="confidence: the learners may be wrong with probability delta "
                            "(default 0.05)")
    learn.add_argument("--min-effect-probability", type=_probability, default=0.1,
                       help="smallest probability of an effect, for KWIK negatives (default 0.1)")
    learn.add_argument("--accuracy", choices=("practical", "theory"), default="practical",
                       help="practical defaults, or section 3.2's epsilon_T and m derived from "
                            "--epsilon, --delta, gamma (< 1) and k (default practical)")
    learn.add_argument("--kwik-size", type=_positive(int),
                       help="largest KWIK conjunction (default: as large as 200,000 "
                            "hypotheses allow)")
    learn.add_argument("--rmax", type=_number,
                       help="R_max: the trap pays it on entry and at every step (default: the "
                            "optimistic bound from the rewards, the horizon and gamma)")
    learn.add_argument("--gamma", type=_fraction, help="discount (default: the problem's, else 1)")
    learn.add_argument("--horizon", type=_horizon,
                       help="steps, or 'inf' (default: the problem's, else 100; inf if gamma<1)")
    _add_limits(learn)
    learn.add_argument("--format", choices=("text", "json"), default="text",
                       help="text for people (default) or json for programs")
    learn.add_argument("--export-model", type=Path, metavar="FILE",
                       help="write what the agent learned as a domain file")
    learn.add_argument("--record-traces", type=Path, metavar="FILE",
                       help="write every trace the teacher gives to a trace file (replay it "
                            "later with --teacher FILE)")

    teach = commands.add_parser(
        "teach", help="be the teacher: demonstrate to a learning agent, recorded",
        description="Teach a learning agent yourself. Before each episode the student reports "
                    "what it expects and what it does not know; you decide whether to "
                    "demonstrate, picking actions from a numbered list. Every demonstration is "
                    "recorded to a trace file as it happens (replay it with learn --teacher "
                    "FILE). End of input, Ctrl-C and 'q' end the session, keeping the "
                    "recording.")
    teach.add_argument("domain", metavar="DOMAIN")
    teach.add_argument("problem", metavar="PROBLEM", nargs="?")
    teach.add_argument("--agent", choices=sorted(AGENTS), default="kwik-mbp")
    teach.add_argument("--preconditions", choices=PRECONDITION_LEARNERS)
    teach.add_argument("--outcomes", choices=OUTCOME_LEARNERS)
    teach.add_argument("--granularity", choices=GRANULARITIES)
    teach.add_argument("--hidden", type=_hidden, default="preconditions,probabilities",
                       help="what the agent must learn (default preconditions,probabilities)")
    teach.add_argument("--samples", type=_positive(int),
                       help="m, samples per outcome parameter (default: Hoeffding's)")
    teach.add_argument("--rmax", type=_number)
    teach.add_argument("--gamma", type=_fraction)
    teach.add_argument("--horizon", type=_horizon)
    _add_limits(teach)
    teach.add_argument("--episodes", type=_positive(int),
                       help="stop after N episodes (default: when you quit)")
    teach.add_argument("--seed", type=_seed, default=0)
    teach.add_argument("--record", type=Path, metavar="FILE",
                       help="trace file to write (default: PROBLEM.trace here, never "
                            "overwriting one)")

    check = commands.add_parser(
        "check", help="validate a domain (and problem) without solving",
        description="Parse and check DOMAIN, and every problem of PROBLEM (or of DOMAIN's own "
                    "file when it holds problems too), without grounding: each error is "
                    "reported with its file, line and column. Exit status 1 when any fails.")
    check.add_argument("domain", metavar="DOMAIN",
                       help="domain file, a shipped domain's name, or - (standard input)")
    check.add_argument("problem", metavar="PROBLEM", nargs="?",
                       help="problem file, the name of a problem beside the domain, or -")

    generate = commands.add_parser(
        "generate", help="write a new problem for a shipped domain",
        description="Write a problem of the given size (the combination lock and the Wumpus "
                    "world: a domain and its problem in one file). The same seed writes the "
                    "same bytes.")
    generate.add_argument("generator", metavar="DOMAIN", choices=sorted(GENERATORS),
                          help=f"one of: {', '.join(sorted(GENERATORS))}")
    generate.add_argument("--size", type=_positive(int), required=True,
                          help="blocks, bits or grid side")
    generate.add_argument("--seed", type=_seed, default=0,
                          help="seed of the random layout (default 0)")
    generate.add_argument("-o", "--output", type=Path, metavar="FILE",
                          help="file to write, atomically (default: stdout)")
    _add_experiment_commands(commands)
    for command in commands.choices.values():  # --debug after the command name works too
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks on errors")
        command.set_defaults(subparser=command)  # its usage line for errors found after argparse
    _add_max_file_size(commands)
    return parser


# ---------------------------------------------------------------------- --max-file-size
def _file_size(text: str) -> int | None:
    """``200M``, ``2G``, ``500k`` or a number of bytes; ``0`` for no limit."""
    units = {"k": 10**3, "m": 10**6, "g": 10**9}
    number, unit = (text[:-1], units[text[-1].lower()]) if text[-1:].lower() in units else (
        text, 1)
    try:
        value = float(number)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a size such as 200M, 2G or 0 (no limit), not '{text}'") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"a size is a number >= 0, not '{text}'")
    return int(value * unit) or None


def _add_limits(command: argparse.ArgumentParser) -> None:
    """--max-states and --max-memory: the limits of building the reachable MDP (or the search's
    graph)."""
    command.add_argument("--max-states", type=_positive(int), default=DEFAULT_MAX_STATES,
                         help="stop when more states are reachable "
                              f"(default {DEFAULT_MAX_STATES:,})")
    command.add_argument("--max-memory", type=_memory_size, metavar="SIZE",
                         help="memory budget of the reachable MDP or of the search graph, "
                              "e.g. 800M or 4G (default: "
                              f"{round(DEFAULT_SHARE * 100)}%% of the available memory)")


def _add_max_file_size(commands: Any) -> None:
    for name in ("solve", "learn", "teach", "check", "generate"):
        commands.choices[name].add_argument(
            "--max-file-size", type=_file_size, default=DEFAULT_MAX_FILE_SIZE, metavar="SIZE",
            help=f"refuse to write a file above SIZE (default {DEFAULT_MAX_FILE_SIZE // 10**6}M;"
                 " 0: no limit)" if name == "generate" else
            f"refuse to parse a file above SIZE (default {DEFAULT_MAX_FILE_SIZE // 10**6}M;"
            " parsing holds up to 50 bytes of memory per byte of input; 0: no limit)")


# ---------------------------------------------------------------------- commands
def _format_horizon(h: float) -> str:
    return "inf" if math.isinf(h) else str(int(h))


def _check_horizon(args: argparse.Namespace) -> None:
    if args.horizon is not None and math.isinf(args.horizon) and args.gamma is not None \
            and args.gamma >= 1:
        raise UsageError("--horizon inf needs --gamma below 1")


def cmd_solve(args: argparse.Namespace) -> int:
    if args.planner in FOND_PLANNERS:
        return _solve_fond(args)
    text = args.format == "text"
    with Phases() as phases:
        phases.phase("parsing")
        loaded = load(args.domain, args.problem)
        problem = loaded.require_problem()
        if text:  # at once: the phases after it may take long
            path = loaded.problem_source.path if loaded.problem_source else "?"
            phases.write(f"domain {loaded.domain.name}, problem {problem.name} ({path})")
        report = solve_problem(loaded, gamma=args.gamma, horizon=args.horizon,
                               epsilon=args.epsilon, max_states=args.max_states,
                               max_actions=args.max_actions,
                               planner=args.planner, heuristic=args.heuristic,
                               dead_ends=DeadEnds(args.dead_ends, args.dead_end_penalty),
                               seed=args.seed or 0, max_memory=args.max_memory,
                               progress=phases)
        if args.export_graph is not None:
            phases.phase("writing the graph")
            import networkx as nx  # only here: networkx takes a tenth of a second to import

            from strips_apprentice.grounding.graph import state_graph
            graph = state_graph(report.ground_mdp)
            write_atomically(args.export_graph, "\n".join(nx.generate_graphml(graph)) + "\n")
        if args.simulate:
            phases.phase("simulating")
        rng = np.random.default_rng(args.seed or 0)
        rollouts = report.simulate(args.simulate, rng) if args.simulate else None
    for note in _unused_solve_options(args, report):
        print(f"warning: {note}", file=sys.stderr)
    if not text:
        print(json.dumps(_solve_json(report, rollouts), indent=2))
        return 0
    _print_solve(report, rollouts, args.seed)
    return 0


def _unused_solve_options(args: argparse.Namespace, report: SolveReport) -> list[str]:
    """Options given that the solve did not use (they would otherwise be silently ignored)."""
    notes = []
    if not report.ssp and (args.dead_ends != "penalty" or args.dead_end_penalty != DEFAULT_PENALTY):
        notes.append("--dead-ends and --dead-end-penalty apply to stochastic shortest paths only "
                     "(gamma 1, horizon inf): not used")
    if report.planner == "vi" and args.heuristic != "hmax":
        notes.append("--heuristic guides lao and lrtdp only: not used by vi")
    return notes


# ---------------------------------------------------------------------- --planner strong-cyclic
_FOND_ANSWERS = {
    "goal": "s0 is a goal state",
    "strong": "strong solution: the goal in at most {steps} steps whatever the branches",
    "strong-cyclic": "strong-cyclic solution: the goal is reached whatever the branches, as long "
                     "as no branch is starved forever (no bound on the steps)",
    "none": "no strong-cyclic solution: whatever the policy, some branches lead to a dead end",
}


def _solve_fond(args: argparse.Namespace) -> int:
    import time

    from strips_apprentice.grounding import ground, reachable_mdp
    from strips_apprentice.planning import simulate
    from strips_apprentice.planning.fond import UNSOLVED, strong_cyclic_plan

    start = time.perf_counter()
    loaded = load(args.domain, args.problem)
    problem = loaded.require_problem()
    g = reachable_mdp(ground(loaded.domain, problem, max_actions=args.max_actions),
                      max_states=args.max_states)
    mdp = g.mdp
    plan = strong_cyclic_plan(mdp)
    s0 = mdp.initial_state
    kind = plan.kind(s0)
    steps = int(plan.worst_case_steps[s0]) if plan.worst_case_steps[s0] != UNSOLVED else None
    row = int(plan.policy[s0])
    first = None if row < 0 else mdp.action_names[mdp.row_action[row]]
    seconds = time.perf_counter() - start
    rollouts = None
    if args.simulate and kind != "none":
        # the branches drawn with the probabilities the loader gives them (1/n for oneof)
        rollouts = simulate(mdp, plan.policy, np.random.default_rng(args.seed or 0),
                            episodes=args.simulate)
    counts = {"strong_cyclic_states": int(plan.strong_cyclic.sum()),
              "strong_states": int((plan.worst_case_steps != UNSOLVED).sum())}
    if args.format == "json":
        out: dict[str, Any] = {
            "domain": loaded.domain.name, "problem": problem.name, "planner": args.planner,
            "states": mdp.n_states, "ground_actions": len(g.task.actions),
            "state_action_pairs": mdp.n_rows, "transitions": mdp.n_entries,
            "solution": kind, "worst_case_steps": steps, **counts,
            "iterations": plan.iterations, "first_action": first, "seconds": seconds}
        if rollouts is not None:
            out.update(episodes=len(rollouts.returns), goal_rate=rollouts.goal_rate,
                       mean_steps=float(np.mean(rollouts.steps)))
        print(json.dumps(out, indent=2))
        return 0
    print(f"domain {loaded.domain.name}, problem {problem.name}")
    print(f"reachability: {mdp.n_states:,} states, {mdp.n_rows:,} state-action pairs, "
          f"{mdp.n_entries:,} transitions")
    print(f"planning:     strong-cyclic (FOND: every branch of an action may happen; rewards, "
          f"gamma and horizon ignored): {plan.iterations} rounds ({seconds:.2f} s in all)")
    print(f"states:       {counts['strong_cyclic_states']:,} with a strong-cyclic solution, "
          f"{counts['strong_states']:,} of them strong (goals included)")
    print(_FOND_ANSWERS[kind].format(steps=steps))
    print(f"first action: {first or 'none'}")
    if rollouts is not None:
        print(f"{len(rollouts.returns)} simulated episodes (branches drawn 1/n): goal rate "
              f"{rollouts.goal_rate:.3f}, mean steps {np.mean(rollouts.steps):.3g}")
    return 0


def _solve_json(report: SolveReport, rollouts: Any) -> dict[str, Any]:
    g = report.ground_mdp
    out: dict[str, Any] = {
        "domain": report.loaded.domain.name,
        "problem": report.loaded.problem.name if report.loaded.problem else None,
        "gamma": report.gamma,
        "horizon": None if math.isinf(report.horizon) else int(report.horizon),
        "states": g.mdp.n_states,
        "ground_actions": len(g.task.actions),
        "state_action_pairs": g.mdp.n_rows,
        "transitions": g.mdp.n_entries,
        "iterations": report.solution.iterations,
        "residual": report.solution.residual,
        "value": report.value,
        "first_action": report.first_action,
        "seconds": report.seconds["total"],
        "timings": report.seconds,
        "planner": report.planner,
    }
    out.update(_planner_json(report))
    if rollouts is not None:
        out.update(episodes=len(rollouts.returns), mean_return=rollouts.mean_return,
                   return_std=rollouts.return_std, goal_rate=rollouts.goal_rate)
    return out


def _planner_json(report: SolveReport) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if report.solution.dead_ends is not None:
        out["dead_ends"] = report.solution.dead_ends.rule
        out["dead_end_penalty"] = (report.solution.dead_ends.penalty
                                   if report.solution.dead_ends.rule == "penalty" else None)
    if report.goal_probability is not None:
        out["goal_probability"] = report.goal_probability
    if report.search is not None:
        st = report.search
        out.update(heuristic=st.heuristic, states_expanded=st.states_expanded,
                   states_generated=st.states_generated, nodes=st.nodes,
                   threshold=st.threshold)
    return out


def _print_planner(report: SolveReport) -> None:
    s, t, st = report.solution, report.seconds, report.search
    names = {"vi": "value iteration" if math.isinf(report.horizon) else "backward induction",
             "lao": "ILAO*", "lrtdp": "LRTDP"}
    criterion = (f"gamma {report.gamma:g}, horizon {_format_horizon(report.horizon)}"
                 + (" (stochastic shortest path)" if report.ssp else ""))
    if st is None:
        print(f"planning:     {names['vi']}, {criterion}: {_sweeps(report)} "
              f"({t['planning']:.2f} s)")
    else:
        print(f"planning:     {names[report.planner]} ({st.heuristic}), {criterion}: "
              f"{st.iterations} iterations, {st.backups:,} backups, residual "
              f"{st.residual:.3g} <= {st.threshold:.3g} ({t['search']:.2f} s)")
    if st is not None and st.bounds is not None:  # the goal-probability search: certified
        print(f"certified:    the policy's P(goal) >= {report.goal_probability:.6g}, within "
              f"{st.threshold:.3g} of the bound {st.bounds[1]:.6g} on any policy's value")
        return
    if s.dead_ends is not None:
        print(f"dead ends:    {s.dead_ends.describe()}")
    if report.goal_probability is not None:
        print(f"P(goal) = {report.goal_probability:.6g} (the maximum)")


def _sweeps(report: SolveReport) -> str:
    """What the exact planner's iterations mean."""
    s = report.solution
    if math.isinf(report.horizon):
        return f"{_count(s.iterations, 'iteration')}, residual {s.residual:.3g}"
    horizon = int(report.horizon)
    if s.iterations < horizon:  # backward induction stopped once the values repeated
        return (f"{s.iterations} of {horizon} backups (converged: backup {s.iterations} "
                f"changed no value, so the other {horizon - s.iterations} stages repeat it)")
    return f"{_count(s.iterations, 'backup')}, one per step of the horizon"


def _print_solve(report: SolveReport, rollouts: Any, seed: int | None) -> None:
    g, t = report.ground_mdp, report.seconds
    loaded = report.loaded
    rng = np.random.default_rng(seed or 0)
    print(f"grounding:    {len(g.task.actions):,} ground actions, {len(g.task.atoms):,} fluent "
          f"atoms ({t['parse'] + t['ground']:.2f} s)")
    if report.search is None:
        print(f"reachability: {g.mdp.n_states:,} states, {g.mdp.n_rows:,} state-action pairs, "
              f"{g.mdp.n_entries:,} transitions, depth {g.depth} ({t['reachability']:.2f} s)")
    else:
        st = report.search
        nodes = "" if st.nodes == st.states_generated else f", {st.nodes:,} (state, steps) nodes"
        print(f"search:       {st.states_expanded:,} states expanded of {st.states_generated:,} "
              f"generated{nodes}; {g.mdp.n_entries:,} transitions")
    _print_planner(report)
    bounds = report.search.bounds if report.search is not None else None
    print(f"V*(s0) = {report.value:.6g}" if bounds is None else
          f"V*(s0) >= {report.value:.6g} (and <= {bounds[1]:.6g})")
    none = "none (horizon 0)" if report.horizon == 0 else "none (s0 is terminal)"
    print(f"best first action: {report.first_action or none}")
    run = report.simulate(1, rng, record=True)
    has_goal = loaded.problem is not None and loaded.problem.goal != FALSE
    reached = ("reached" if run.reached_goal[0] else "not reached") if has_goal else "none"
    origin = f"--seed {seed}" if seed is not None else "seed 0, the default"
    print(f"one simulated run ({origin}): return {run.returns[0]:.6g}, "
          f"{run.steps[0]} steps, goal {reached}")
    shown = run.trajectory[:30]
    for i, step in enumerate(shown, 1):
        print(f"  {i:3d}  {step.action:<40s} reward {step.reward:g}")
    if len(run.trajectory) > len(shown):
        print(f"  ... {len(run.trajectory) - len(shown)} more steps")
    if rollouts is not None:
        n = len(rollouts.returns)
        print(f"{n} simulated episodes: mean return {rollouts.mean_return:.6g} "
              f"(std {rollouts.return_std:.3g}, standard error "
              f"{rollouts.return_std / math.sqrt(n):.3g})"
              + (f", goal rate {rollouts.goal_rate:.3f}" if has_goal else ""))


def _learning_environment(args: argparse.Namespace, loaded: Loaded, hidden: tuple[str, ...],
                          gamma: float, horizon: float
                          ) -> tuple[LearningEnvironment, dict[str, Any]]:
    """The learning environment, and the agent settings the options override (a factored
    granularity, chosen or the agent's own, needs a factored environment)."""
    overrides = {name: getattr(args, name) for name in
                 ("preconditions", "outcomes", "rewards", "granularity")
                 if getattr(args, name, None) is not None}
    granularity = overrides.get("granularity", AGENTS[args.agent].get("granularity", "schema"))
    assert loaded.problem is not None  # the callers checked
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon, hidden,
                              args.max_states, args.rmax, factored=granularity == "factored",
                              max_memory=args.max_memory)
    return env, overrides


def cmd_learn(args: argparse.Namespace) -> int:
    _check_horizon(args)
    hidden = args.hidden
    if args.protocol == "observation" and args.k is not None and args.k < 4:
        raise UsageError("the observation protocol needs --k 4 or more (section 5)")
    if args.protocol == "autonomous" and args.teacher is not None:
        print("warning: --teacher is not used by the autonomous protocol", file=sys.stderr)
    if args.protocol == "autonomous" and args.record_traces is not None:
        print("warning: the autonomous protocol gives no traces to record", file=sys.stderr)
    with Phases() as phases:  # on a terminal: the set-up takes seconds on larger problems
        phases.phase("parsing")
        loaded = load(args.domain, args.problem)
        problem = loaded.require_problem()
        gamma, horizon = planning_settings(problem, args.gamma, args.horizon)
        k = args.k if args.k is not None else (4.0 if args.protocol == "observation" else 2.0)
        phases.phase("building the learning environment")
        env, overrides = _learning_environment(args, loaded, hidden, gamma, horizon)
        protocol = ProtocolSettings(args.protocol, args.epsilon, k,
                                    args.observe_episodes).resolved(env.bounds)
        epsilon_t, samples = args.epsilon_t, args.samples
        if args.accuracy == "theory":
            if not 0 < gamma < 1:
                raise UsageError("--accuracy theory needs a discount below 1 (--gamma)")
            v_max = max(abs(env.bounds.v_max), abs(env.bounds.v_min))
            theory = AgentSettings.theory(protocol.tolerance, args.delta, gamma, k, v_max,
                                          env.max_outcomes)
            epsilon_t, samples = theory["epsilon_t"], int(theory["samples"])
        settings = AgentSettings.preset(
            args.agent, **overrides, samples=samples, delta=args.delta,
            min_effect_probability=args.min_effect_probability, epsilon_t=epsilon_t,
            kwik_size=args.kwik_size)
        teacher = None
        if args.protocol != "autonomous":
            teacher = make_teacher(env, load_teacher(args.teacher, loaded))
        agent = Agent(env, settings)
        recorder = None
        if args.record_traces is not None and teacher is not None:
            recorder = TraceRecorder(args.record_traces, env, teacher.spec.name)
        rng = np.random.default_rng(args.seed)
        text = args.format == "text"
        v_t = None
        if teacher is not None:
            phases.phase("planning the teacher's value")
            v_t = teacher.value()
    threshold = protocol.trace_threshold(v_t)
    notes = settings_warnings(env, protocol, settings, v_t)
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    if text:
        print(f"domain {loaded.domain.name}, problem {problem.name}: "
              f"{len(env.states):,} states, {env.n_actions} ground actions; agent "
              f"{args.agent} ({settings.preconditions} preconditions, {settings.outcomes} "
              f"{settings.granularity} probabilities, {settings.rewards} rewards, m = "
              f"{agent.samples}); hidden {','.join(env.hidden)}; protocol {args.protocol}, k "
              f"{protocol.k:g}; gamma {gamma:g}, horizon {_format_horizon(horizon)}")
        if teacher is not None:
            print(f"teacher {teacher.spec.name}: V_T(s0) = {v_t:.4g}")
        print(f"optimistic bound: {env.bounds.describe()}")
        origin = "given" if args.epsilon is not None else "10% of the value range"
        line = f"epsilon {protocol.tolerance:.4g} ({origin}), epsilon_T {settings.epsilon_t:g}"
        if threshold is not None:
            line += f"; trace threshold {threshold:.4g}"
        print(line)
        print(f"{'episode':>7} {'U_A(s0)':>10} {'V_T(s0)':>10} {'trace':>5} {'return':>9} "
              f"{'steps':>6} {'K':>6} {'M':>6} {'P':>6}")

    bar = progress_bar(args.episodes, "episode", "episodes")  # after the header: below it

    def show(record: EpisodeRecord) -> None:
        if text:  # above the bar, not into its line
            v_t = "-" if record.teacher_value is None else f"{record.teacher_value:.4g}"
            bar.write(f"{record.episode:>7} {record.expected_utility:>10.4g} {v_t:>10} "
                  f"{'yes' if record.trace else 'no':>5} {record.return_:>9.4g} "
                  f"{record.steps:>6} {record.dont_knows:>6} {record.mistakes:>6} "
                  f"{record.pessimistic:>6}", file=sys.stdout)
        bar.update(1)

    try:
        with bar:
            records = run(agent, teacher, protocol, args.episodes, rng, show,
                          recorder.demonstration if recorder is not None else None)
    finally:
        if recorder is not None:
            recorder.close()
    if recorder is not None:
        print(f"{_count(recorder.demonstrations, 'trace')} ({_count(recorder.steps, 'step')}) "
              f"recorded in "
              f"{args.record_traces}", file=sys.stderr)
    if isinstance(teacher, ReplayTeacher):
        print(f"{teacher.replayed} of {len(teacher.demonstrations)} recorded demonstrations "
              "replayed", file=sys.stderr)
    if args.export_model is not None:
        write_atomically(args.export_model, export_text(agent))
    if text:
        traces = sum(r.trace for r in records)
        print(f"{_count(traces, 'trace')} in {_count(len(records), 'episode')}; "
              f"{_count(agent.counts.replans, 'replan')} over "
              f"{_count(agent.counts.steps, 'observed step')}")
        return 0
    print(json.dumps({
        "domain": loaded.domain.name, "problem": problem.name,
        "settings": {"agent": args.agent, "preconditions": settings.preconditions,
                     "outcomes": settings.outcomes, "granularity": settings.granularity,
                     "rewards": settings.rewards,
                     "hidden": list(env.hidden), "protocol": args.protocol,
                     "teacher": teacher.spec.name if teacher else None,
                     "epsilon": protocol.epsilon, "k": protocol.k, "samples": agent.samples,
                     "trace_threshold": threshold,
                     "bound": {"v_max": env.bounds.v_max, "v_min": env.bounds.v_min,
                               "trap_entry": env.bounds.trap_entry,
                               "trap_reward": env.bounds.trap_reward,
                               "source": env.bounds.source},
                     "epsilon_t": settings.epsilon_t, "delta": settings.delta,
                     "gamma": gamma, "horizon": None if math.isinf(horizon) else int(horizon),
                     "seed": args.seed, "episodes": args.episodes},
        "teacher_value": v_t,
        "warnings": notes,
        "replans": agent.counts.replans,
        "episodes": [r.as_json() for r in records],
    }, indent=2))
    return 0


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


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _free_path(name: str) -> Path:
    path = Path(f"{name}.trace")
    number = 2
    while path.exists():
        path = Path(f"{name}-{number}.trace")
        number += 1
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
    words += ["--teacher", str(path), "--seed", str(args.seed)]
    return " ".join(shlex.quote(w) if i > 0 else w for i, w in enumerate(words))


def cmd_teach(args: argparse.Namespace) -> int:
    _check_horizon(args)
    if STDIN in (args.domain, args.problem):
        raise UsageError("teach reads your answers from standard input: give DOMAIN and PROBLEM "
                         "as files, not '-'")
    hidden = args.hidden
    loaded = load(args.domain, args.problem)
    problem = loaded.require_problem()
    gamma, horizon = planning_settings(problem, args.gamma, args.horizon)
    env, overrides = _learning_environment(args, loaded, hidden, gamma, horizon)
    agent = Agent(env, AgentSettings.preset(args.agent, **overrides, samples=args.samples))
    path = args.record if args.record is not None else _free_path(problem.name)
    console = _Terminal()
    console.show(f"domain {loaded.domain.name}, problem {problem.name}: "
                 f"{len(env.states):,} states, {env.n_actions} ground actions; student "
                 f"{args.agent} ({agent.settings.preconditions} preconditions, "
                 f"{agent.settings.outcomes} probabilities, m = {agent.samples}); gamma "
                 f"{gamma:g}, horizon {_format_horizon(horizon)}")
    console.show(f"goal: {write_condition(problem.goal) if problem.goal != FALSE else 'none'}")
    console.show(f"recording to {path}")
    with TraceRecorder(path, env, PERSON) as recorder:
        summary = TeachingSession(agent, console, recorder, args.seed, args.episodes).run()
    if summary.ended_by in ("interrupt", "end of input"):  # the cursor is after a prompt
        console.show("")
    recorded = (f"{_count(recorder.demonstrations, 'demonstration')} "
                f"({_count(recorder.steps, 'step')}) recorded in {path}"
                if recorder.demonstrations else "nothing recorded (no file written)")
    console.show(f"Session over ({summary.ended_by}) after "
                 f"{_count(len(summary.episodes), 'episode')}: {recorded}.")
    if recorder.demonstrations:
        console.show(f"Replay them: {_replay_command(args, path)}")
    return 130 if summary.ended_by == "interrupt" else 0


def cmd_check(args: argparse.Namespace) -> int:
    domain, problems = load_each(args.domain, args.problem)
    d = domain.as_written[0] if domain.as_written else domain.domain  # the file's own words
    print(f"{domain.domain_source.path}: domain {d.name}: {len(d.types)} types, "
          f"{len(d.predicates)} predicates, {len(d.actions)} actions: ok")
    failed = 0
    for each in problems:
        if isinstance(each, StripsApprenticeError):
            failed += 1
            print(str(each), file=sys.stderr)
        elif each.problem_source is not None:
            p = each.as_written[1] if each.as_written else each.problem
            assert p is not None
            print(f"{each.problem_source.path}: problem {p.name}: {len(p.objects)} objects, "
                  f"{len(p.init)} initial atoms: ok")
    if failed:
        print(f"{failed} of {len(problems)} problems failed their checks", file=sys.stderr)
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


# ---------------------------------------------------------------------- experiments
def _add_experiment_commands(commands: Any) -> None:
    experiment = commands.add_parser(
        "experiment", help="run experiment files: seeded trials in parallel, into SQLite",
        description="Run every trial of the experiment FILEs not yet in DIR/results.sqlite "
                    "(a run stopped at any moment resumes), then plot them. FILE may be the "
                    "name of a shipped study, such as figure2.")
    experiment.add_argument("files", metavar="FILE", nargs="+",
                            help="experiment file (TOML), or the name of a shipped study")
    experiment.add_argument("--out", type=Path, metavar="DIR",
                            help="results folder (default: results/NAME, NAME the study or "
                                 "the first file's name)")
    experiment.add_argument("--trials", type=_positive(int),
                            help="trials per agent and problem (default: each file's)")
    experiment.add_argument("--workers", type=_positive(int),
                            help="processes of the local pool (default: every core)")
    dask = experiment.add_mutually_exclusive_group()
    dask.add_argument("--dask-scheduler", metavar="ADDRESS",
                      help="run the trials on a running Dask distributed cluster")
    dask.add_argument("--dask-local", type=_positive(int), metavar="N",
                      help="start a local Dask cluster of N workers and run on it")
    experiment.add_argument("--export-csv", type=Path, metavar="FILE",
                            help="also write every stored episode as one flat CSV table")
    experiment.add_argument("--no-plot", action="store_true", help="do not draw the figure")
    experiment.add_argument("--plot", type=Path, metavar="FILE",
                            help="figure file (default: DIR/NAME.png)")

    plot = commands.add_parser("plot", help="redraw the figure of a results folder",
                               description="Draw the Figure 2 plot matrix of the results in "
                                           "DIR/results.sqlite.")
    plot.add_argument("out", type=Path, metavar="DIR")
    plot.add_argument("-o", "--output", type=Path, metavar="FILE",
                      help="figure file (default: DIR/NAME.png, NAME the stored study)")
    plot.add_argument("--study", help="plot only the experiments of this study")
    plot.add_argument("--export-csv", type=Path, metavar="FILE",
                      help="also write every stored episode as one flat CSV table")


def _experiment_files(names: list[str]) -> tuple[list[Path], str]:
    """Files, with shipped study names expanded; and the name of the run."""
    from strips_apprentice.experiments import shipped_studies, study_files

    files: list[Path] = []
    label = ""
    for name in names:
        path = Path(name)
        if path.exists() or path.suffix == ".toml" or os.sep in name:
            files.append(path)
            label = label or path.stem
            continue
        found = study_files(name)
        if not found:
            studies = shipped_studies()
            raise UsageError(f"'{name}' is no file and no shipped study (shipped: "
                             f"{', '.join(studies) or 'none'})")
        files.extend(found)
        label = label or name
    return files, label


def cmd_experiment(args: argparse.Namespace) -> int:
    from strips_apprentice.experiments import (
        ResultStore,
        dask_executor,
        load_experiment,
        process_pool,
        run_experiments,
    )
    from strips_apprentice.experiments.summary import format_summary, summarize

    if args.workers is not None and (args.dask_local or args.dask_scheduler):
        raise UsageError("--workers sets the local process pool: not with Dask "
                         "(--dask-local N sets its workers)")
    files, label = _experiment_files(args.files)
    if args.plot is not None and not args.no_plot:  # an unknown suffix before the trials
        from strips_apprentice.experiments.plot import figure_format
        figure_format(args.plot)
    experiments = [load_experiment(f) for f in files]
    if args.trials is not None:
        experiments = [e.with_trials(args.trials) for e in experiments]
    studies = {e.study for e in experiments}
    study = next(iter(studies)) if len(studies) == 1 else None
    label = study or label
    out = args.out or Path("results") / label
    if args.dask_scheduler or args.dask_local:
        executor = dask_executor(args.dask_scheduler, args.dask_local)
        where = (f"the Dask cluster at {args.dask_scheduler}" if args.dask_scheduler
                 else f"a local Dask cluster of {args.dask_local} workers")
    else:
        executor = process_pool(args.workers)
        workers = args.workers or os.cpu_count() or 1
        where = f"a pool of {workers} process{'es' if workers > 1 else ''}"
    with ResultStore(out) as store:
        pending = sum(e.trials * len(e.agents) * len(e.problems) for e in experiments)
        print(f"{len(experiments)} experiment(s), {pending} trials, on {where}; results in "
              f"{store.path}", file=sys.stderr)
        try:
            with executor as pool:
                summary = run_experiments(experiments, store, pool)
        except KeyboardInterrupt:
            done = sum(len(store.finished(e.name)) for e in experiments)
            print(f"interrupted: {done} of {pending} trials are in {store.path}; run the same "
                  "command again to resume", file=sys.stderr)
            raise
        print(f"{summary.ran} trials run, {summary.skipped} already there, in "
              f"{summary.seconds:.1f} s", file=sys.stderr)
        print(format_summary(summarize(store)))
        figure = None if args.no_plot else args.plot or out / f"{label}.png"
        if figure is not None and importlib.util.find_spec("matplotlib") is None:
            print("warning: no figure, matplotlib is not installed (pip install "
                  "'strips_apprentice[plot]'; then: plot DIR)", file=sys.stderr)
            figure = None
        _export_and_plot(store, args.export_csv, figure, None)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from strips_apprentice.experiments import ResultStore

    with ResultStore(args.out, create=False) as store:
        studies = {e["study"] for e in store.experiments()}
        name = args.study or (next(iter(studies)) if len(studies) == 1 else None) or "results"
        _export_and_plot(store, args.export_csv, args.output or args.out / f"{name}.png",
                         args.study)
    return 0


def _export_and_plot(store: Any, csv_path: Path | None, figure: Path | None,
                     study: str | None) -> None:
    import csv
    import io

    from strips_apprentice.experiments import EPISODE_COLUMNS
    from strips_apprentice.experiments.plot import plot_results

    if csv_path is not None:
        text = io.StringIO()
        writer = csv.DictWriter(text, EPISODE_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(store.episodes())
        write_atomically(csv_path, text.getvalue())
        print(f"wrote {csv_path}", file=sys.stderr)
    if figure is not None:
        print(f"wrote {plot_results(store, figure, study)}", file=sys.stderr)


COMMANDS = {"solve": cmd_solve, "learn": cmd_learn, "check": cmd_check,
            "generate": cmd_generate, "teach": cmd_teach, "experiment": cmd_experiment,
            "plot": cmd_plot}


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
