"""Command line: ``python -m strips_apprentice {solve,check,generate} ...``.

Thin: parses arguments, calls the library, prints. Errors go to stderr; exit status 1 on bad
input, 2 on bad usage; a traceback only with ``--debug``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import networkx as nx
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
    Teacher,
    run,
)
from strips_apprentice.agent.agents import OUTCOME_LEARNERS, PRECONDITION_LEARNERS
from strips_apprentice.agent.export import export_text
from strips_apprentice.errors import InputFileError, LanguageWarning, StripsApprenticeError
from strips_apprentice.generators import GENERATORS
from strips_apprentice.grounding import DEFAULT_MAX_STATES
from strips_apprentice.grounding.graph import state_graph
from strips_apprentice.language import load, load_teacher
from strips_apprentice.learning import GRANULARITIES
from strips_apprentice.planning.search import HEURISTICS
from strips_apprentice.planning.ssp import DEAD_END_RULES, DEFAULT_PENALTY, DeadEnds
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
            f"expected a whole number or 'inf', not '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"the horizon must be >= 0, not {value}")
    return value


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not '{text}'") from None
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], not {text}")
    return value


def _positive(kind: type) -> Any:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {kind.__name__}, not '{text}'") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, not {text}")
        return value
    return parse


def build_parser() -> argparse.ArgumentParser:
    shipped = ", ".join(shipped_domains()) or "none"
    parser = argparse.ArgumentParser(
        prog="python -m strips_apprentice",
        description="Stochastic STRIPS (PPDDL) planning and apprenticeship learning.",
        epilog=f"shipped domains: {shipped}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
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
    solve.add_argument("--seed", type=int, default=0, help="seed of the simulations (default 0)")
    solve.add_argument("--max-states", type=_positive(int), default=DEFAULT_MAX_STATES,
                       help=f"stop when more states are reachable (default {DEFAULT_MAX_STATES:,})")
    solve.add_argument("--format", choices=("text", "json"), default="text")
    solve.add_argument("--export-graph", type=Path, metavar="FILE",
                       help="also write the reachable state graph as GraphML (networkx)")
    # planners and stochastic shortest paths (gamma 1, horizon inf)
    solve.add_argument("--planner", choices=PLANNERS, default="auto",
                       help="vi: enumerate the reachable MDP and solve it exactly; lao (ILAO*) "
                            "or lrtdp: heuristic search from s0 over lazily grounded states; "
                            f"auto (default): vi up to {AUTO_MAX_STATES:,} reachable states, "
                            "else lao")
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
    learn.add_argument("domain", metavar="DOMAIN")
    learn.add_argument("problem", metavar="PROBLEM", nargs="?")
    learn.add_argument("--agent", choices=sorted(AGENTS), default="kwik-mbp",
                       help="kwik, mbp or kwik-mbp (default), the three agents of Figure 2")
    learn.add_argument("--preconditions", choices=PRECONDITION_LEARNERS,
                       help="override the agent's precondition learner")
    learn.add_argument("--outcomes", choices=OUTCOME_LEARNERS,
                       help="override the agent's outcome-probability learner")
    learn.add_argument("--granularity", choices=GRANULARITIES, default="schema",
                       help="outcome parameters per action schema (default) or per state and "
                            "ground action (tabular)")
    learn.add_argument("--hidden", default="preconditions,probabilities",
                       help="what the agent must learn (comma separated; default both)")
    learn.add_argument("--teacher", help="teacher file, or the name of a teacher beside the "
                                         "domain (default: the domain's only teacher)")
    learn.add_argument("--protocol", choices=PROTOCOLS, default="value")
    learn.add_argument("--episodes", type=_positive(int), default=20)
    learn.add_argument("--seed", type=int, default=0)
    learn.add_argument("--epsilon", type=_positive(float), default=1.0,
                       help="the teacher's tolerance epsilon (default 1)")
    learn.add_argument("--k", type=_positive(float), default=None,
                       help="accuracy factor k (default 2; 4 for the observation protocol)")
    learn.add_argument("--observe-episodes", type=_positive(int), default=5,
                       help="episodes per observation phase (observation protocol)")
    learn.add_argument("--samples", type=_positive(int),
                       help="m, samples per outcome parameter (default: Hoeffding of "
                            "--epsilon-t and --delta)")
    learn.add_argument("--epsilon-t", type=_fraction, default=0.2,
                       help="accuracy of the outcome probabilities (default 0.2)")
    learn.add_argument("--delta", type=_fraction, default=0.05)
    learn.add_argument("--min-effect-probability", type=_fraction, default=0.1,
                       help="smallest probability of an effect, for KWIK negatives (default 0.1)")
    learn.add_argument("--accuracy", choices=("practical", "theory"), default="practical",
                       help="practical defaults, or section 3.2's epsilon_T and m derived from "
                            "--epsilon, --delta, gamma (< 1) and k")
    learn.add_argument("--kwik-size", type=_positive(int),
                       help="largest KWIK conjunction (default: as large as 200,000 "
                            "hypotheses allow)")
    learn.add_argument("--rmax", type=float, help="reward of the trap state (default: the "
                                                  "largest reward, at least 0)")
    learn.add_argument("--gamma", type=_fraction)
    learn.add_argument("--horizon", type=_horizon)
    learn.add_argument("--max-states", type=_positive(int), default=DEFAULT_MAX_STATES)
    learn.add_argument("--format", choices=("text", "json"), default="text")
    learn.add_argument("--export-model", type=Path, metavar="FILE",
                       help="write what the agent learned as a domain file")

    check = commands.add_parser("check", help="validate a domain (and problem) without solving")
    check.add_argument("domain", metavar="DOMAIN")
    check.add_argument("problem", metavar="PROBLEM", nargs="?")

    generate = commands.add_parser("generate", help="write a new problem for a shipped domain")
    generate.add_argument("generator", metavar="DOMAIN", choices=sorted(GENERATORS),
                          help=f"one of: {', '.join(sorted(GENERATORS))}")
    generate.add_argument("--size", type=_positive(int), required=True,
                          help="blocks, bits or grid side")
    generate.add_argument("--seed", type=int, default=0)
    generate.add_argument("-o", "--output", type=Path, help="file to write (default: stdout)")
    for command in commands.choices.values():  # --debug after the command name works too
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help=argparse.SUPPRESS)
    return parser


# ---------------------------------------------------------------------- commands
def _format_horizon(h: float) -> str:
    return "inf" if math.isinf(h) else str(int(h))


def _check_horizon(args: argparse.Namespace) -> None:
    if args.horizon is not None and math.isinf(args.horizon) and args.gamma is not None \
            and args.gamma >= 1:
        raise UsageError("--horizon inf needs --gamma below 1")


def cmd_solve(args: argparse.Namespace) -> int:
    report = solve_problem(args.domain, args.problem, gamma=args.gamma, horizon=args.horizon,
                           epsilon=args.epsilon, max_states=args.max_states,
                           planner=args.planner, heuristic=args.heuristic,
                           dead_ends=DeadEnds(args.dead_ends, args.dead_end_penalty),
                           seed=args.seed)
    if args.export_graph is not None:
        graph = state_graph(report.ground_mdp)
        _write_atomically(args.export_graph, "\n".join(nx.generate_graphml(graph)) + "\n")
    rng = np.random.default_rng(args.seed)
    rollouts = report.simulate(args.simulate, rng) if args.simulate else None
    if args.format == "json":
        print(json.dumps(_solve_json(report, rollouts), indent=2))
        return 0
    _print_solve(report, rollouts, np.random.default_rng(args.seed))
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
        residual = f", residual {s.residual:.3g}" if math.isinf(report.horizon) else ""
        print(f"planning:     {names['vi']}, {criterion}: {s.iterations} iterations{residual} "
              f"({t['planning']:.2f} s)")
    else:
        print(f"planning:     {names[report.planner]} ({st.heuristic}), {criterion}: "
              f"{st.iterations} iterations, {st.backups:,} backups, residual "
              f"{st.residual:.3g} <= {st.threshold:.3g} ({t['search']:.2f} s)")
    if s.dead_ends is not None:
        print(f"dead ends:    {s.dead_ends.describe()}")
    if report.goal_probability is not None:
        print(f"P(goal) = {report.goal_probability:.6g} (the maximum)")


def _print_solve(report: SolveReport, rollouts: Any, rng: np.random.Generator) -> None:
    g, t = report.ground_mdp, report.seconds
    loaded = report.loaded
    problem_path = loaded.problem_source.path if loaded.problem_source else "?"
    print(f"domain {loaded.domain.name}, problem {loaded.problem.name if loaded.problem else '?'}"
          f" ({problem_path})")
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
    print(f"V*(s0) = {report.value:.6g}")
    print(f"best first action: {report.first_action or 'none (s0 is terminal)'}")
    run = report.simulate(1, rng, record=True)
    print(f"one simulated run (seed from --seed): return {run.returns[0]:.6g}, "
          f"{run.steps[0]} steps, goal {'reached' if run.reached_goal[0] else 'not reached'}")
    shown = run.trajectory[:30]
    for i, step in enumerate(shown, 1):
        print(f"  {i:3d}  {step.action:<40s} reward {step.reward:g}")
    if len(run.trajectory) > len(shown):
        print(f"  ... {len(run.trajectory) - len(shown)} more steps")
    if rollouts is not None:
        n = len(rollouts.returns)
        print(f"{n} simulated episodes: mean return {rollouts.mean_return:.6g} "
              f"(std {rollouts.return_std:.3g}, standard error "
              f"{rollouts.return_std / math.sqrt(n):.3g}), goal rate {rollouts.goal_rate:.3f}")


def cmd_learn(args: argparse.Namespace) -> int:
    _check_horizon(args)
    hidden = tuple(h.strip() for h in args.hidden.split(",") if h.strip())
    unknown = [h for h in hidden if h not in HIDDEN]
    if unknown:
        raise UsageError(f"--hidden takes {', '.join(HIDDEN)}, not '{unknown[0]}'")
    if args.protocol == "observation" and args.k is not None and args.k < 4:
        raise UsageError("the observation protocol needs --k 4 or more (section 5)")
    if args.protocol == "autonomous" and args.teacher is not None:
        print("warning: --teacher is not used by the autonomous protocol", file=sys.stderr)
    loaded = load(args.domain, args.problem)
    if loaded.problem is None:
        raise InputFileError(f"{loaded.domain_source.path} holds no problem: name one")
    gamma, horizon = planning_settings(loaded.problem, args.gamma, args.horizon)
    pre, out = AGENTS[args.agent]
    k = args.k if args.k is not None else (4.0 if args.protocol == "observation" else 2.0)
    protocol = ProtocolSettings(args.protocol, args.epsilon, k, args.observe_episodes)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon, hidden,
                              args.max_states, args.rmax)
    epsilon_t, samples = args.epsilon_t, args.samples
    if args.accuracy == "theory":
        if not 0 < gamma < 1:
            raise UsageError("--accuracy theory needs a discount below 1 (--gamma)")
        v_max = max(float(np.abs(env.outcome_reward).max(initial=0.0)), abs(env.rmax),
                    abs(env.step_reward)) / (1 - gamma)
        theory = AgentSettings.theory(args.epsilon, args.delta, gamma, k, v_max,
                                      env.max_outcomes)
        epsilon_t, samples = theory["epsilon_t"], int(theory["samples"])
    settings = AgentSettings(
        preconditions=args.preconditions or pre, outcomes=args.outcomes or out,
        granularity=args.granularity, samples=samples, delta=args.delta,
        min_effect_probability=args.min_effect_probability, epsilon_t=epsilon_t,
        kwik_size=args.kwik_size)
    teacher = None
    if args.protocol != "autonomous":
        teacher = Teacher(env, load_teacher(args.teacher, loaded))
    agent = Agent(env, settings)
    rng = np.random.default_rng(args.seed)
    text = args.format == "text"
    bar = _progress_bar(args.episodes) if sys.stderr.isatty() else None
    if text:
        print(f"domain {loaded.domain.name}, problem {loaded.problem.name}: "
              f"{len(env.states):,} states, {env.n_actions} ground actions; agent "
              f"{args.agent} ({settings.preconditions} preconditions, {settings.outcomes} "
              f"probabilities, m = {agent.samples}); protocol {args.protocol}, epsilon "
              f"{protocol.epsilon:g}, k {protocol.k:g}; gamma {gamma:g}, horizon "
              f"{_format_horizon(horizon)}")
        if teacher is not None:
            print(f"teacher {teacher.spec.name}: V_T(s0) = {teacher.value():.4g}")
        print(f"{'episode':>7} {'U_A(s0)':>10} {'V_T(s0)':>10} {'trace':>5} {'return':>9} "
              f"{'steps':>6} {'K':>6} {'M':>6} {'P':>6}")

    def show(record: EpisodeRecord) -> None:
        if bar is not None:
            bar(record.episode)
        if text:
            v_t = "-" if record.teacher_value is None else f"{record.teacher_value:.4g}"
            print(f"{record.episode:>7} {record.expected_utility:>10.4g} {v_t:>10} "
                  f"{'yes' if record.trace else 'no':>5} {record.return_:>9.4g} "
                  f"{record.steps:>6} {record.dont_knows:>6} {record.mistakes:>6} "
                  f"{record.pessimistic:>6}")

    records = run(agent, teacher, protocol, args.episodes, rng, show)
    if bar is not None:
        print(file=sys.stderr)
    if args.export_model is not None:
        _write_atomically(args.export_model, export_text(agent))
    if text:
        traces = sum(r.trace for r in records)
        print(f"{traces} traces in {len(records)} episodes; {agent.counts.replans} replans "
              f"over {agent.counts.steps} observed steps")
        return 0
    print(json.dumps({
        "domain": loaded.domain.name, "problem": loaded.problem.name,
        "settings": {"agent": args.agent, "preconditions": settings.preconditions,
                     "outcomes": settings.outcomes, "granularity": settings.granularity,
                     "hidden": list(env.hidden), "protocol": args.protocol,
                     "teacher": teacher.spec.name if teacher else None,
                     "epsilon": protocol.epsilon, "k": protocol.k, "samples": agent.samples,
                     "epsilon_t": settings.epsilon_t, "delta": settings.delta,
                     "gamma": gamma, "horizon": None if math.isinf(horizon) else int(horizon),
                     "seed": args.seed, "episodes": args.episodes},
        "teacher_value": teacher.value() if teacher else None,
        "replans": agent.counts.replans,
        "episodes": [r.as_json() for r in records],
    }, indent=2))
    return 0


def _progress_bar(total: int) -> Any:
    def update(done: int) -> None:
        width = 30
        filled = int(width * done / total)
        print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} episodes",
              end="", file=sys.stderr, flush=True)
    return update


def cmd_check(args: argparse.Namespace) -> int:
    loaded = load(args.domain, args.problem)
    d = loaded.domain
    print(f"{loaded.domain_source.path}: domain {d.name}: {len(d.types)} types, "
          f"{len(d.predicates)} predicates, {len(d.actions)} actions: ok")
    if loaded.problem is not None and loaded.problem_source is not None:
        p = loaded.problem
        print(f"{loaded.problem_source.path}: problem {p.name}: {len(p.objects)} objects, "
              f"{len(p.init)} initial atoms: ok")
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    text = GENERATORS[args.generator](args.size, np.random.default_rng(args.seed))
    if args.output is None:
        sys.stdout.write(text)
        return 0
    _write_atomically(args.output, text)
    print(f"wrote {args.output}", file=sys.stderr)
    return 0


def _write_atomically(path: Path, text: str) -> None:
    """Write through a temporary file beside ``path``: nothing half-written is left behind."""
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise InputFileError(f"{path}: the folder {directory} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise InputFileError(f"{path}: cannot write there: {error.strerror}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except OSError as error:
        Path(tmp).unlink(missing_ok=True)
        raise InputFileError(f"{path}: cannot write: {error.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


COMMANDS = {"solve": cmd_solve, "learn": cmd_learn, "check": cmd_check,
            "generate": cmd_generate}


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    if isinstance(message, LanguageWarning):
        print(str(message), file=sys.stderr)
    else:
        print(f"warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _show_warning
    try:
        return COMMANDS[args.command](args)
    except StripsApprenticeError as error:
        if args.debug:
            raise
        print(str(error), file=sys.stderr)
        return 1
    except UsageError as error:
        print(f"{parser.prog}: error: {error}", file=sys.stderr)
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
        print("error: out of memory; lower --max-states or solve a smaller problem",
              file=sys.stderr)
        return 1
