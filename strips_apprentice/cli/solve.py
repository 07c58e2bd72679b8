"""``solve``: ground a problem and plan, printing the plan's value, first action and a run."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.cli.options import (
    COMMAND_HELP,
    UsageError,
    add_discounting,
    add_limits,
    add_output,
    count,
    format_horizon,
    naming,
    positive,
    seed_type,
)
from strips_apprentice.files import write_atomically
from strips_apprentice.grounding import MAX_GROUND_ACTIONS
from strips_apprentice.language import Loaded, load
from strips_apprentice.model import FALSE, RewardEffect, walk_effect
from strips_apprentice.planning import (
    DEAD_END_RULES,
    DEFAULT_PENALTY,
    FOND_PLANNERS,
    HEURISTICS,
    PLANNERS,
    DeadEnds,
)
from strips_apprentice.progress import Phases
from strips_apprentice.solving import (
    DEFAULT_EPSILON,
    DEFAULT_HORIZON,
    SolveReport,
    solve_problem,
)


def add_solve(commands: Any) -> None:
    solve = commands.add_parser(
        "solve", help=COMMAND_HELP["solve"],
        description="Ground DOMAIN/PROBLEM, build the reachable MDP and solve it exactly.")
    solve.add_argument("domain", metavar="DOMAIN",
                       help="domain file, or the name of a shipped domain; a file holding both "
                            "a domain and a problem needs no PROBLEM")
    solve.add_argument("problem", metavar="PROBLEM", nargs="?",
                       help="problem file, or the name of a problem in the domain's folder")
    add_discounting(solve)
    solve.add_argument("--epsilon", type=positive(float), default=DEFAULT_EPSILON,
                       help="value-iteration accuracy: the greedy policy is epsilon-optimal "
                            f"(default {DEFAULT_EPSILON:g})")
    solve.add_argument("--simulate", type=positive(int), metavar="N",
                       help="also run N simulated episodes and report their returns")
    solve.add_argument("--seed", type=seed_type,
                       help="seed of the simulated runs and of LRTDP's trials (default 0)")
    add_limits(solve)
    solve.add_argument("--max-actions", type=positive(int), default=MAX_GROUND_ACTIONS,
                       metavar="N", help="refuse, before grounding, a problem with more ground "
                                         f"actions (default {MAX_GROUND_ACTIONS:,})")
    add_output(solve)
    solve.add_argument("--quiet", action="store_true",
                       help="no progress: neither the line on a terminal nor, off one, the "
                            "line on stderr every 10 s of a long run (phase, count, memory)")
    solve.add_argument("--export-graph", type=Path, metavar="FILE",
                       help="also write the reachable state graph as GraphML (networkx)")
    # planners and stochastic shortest paths (gamma 1, horizon inf)
    solve.add_argument("--planner", choices=tuple(PLANNERS), default="auto",
                       help="vi: enumerate the reachable MDP and solve it exactly; lao (ILAO*) "
                            "or lrtdp: heuristic search from s0 over lazily grounded states; "
                            "auto (default): chosen from an estimate of the problem, with the "
                            "reason printed; strong-cyclic: FOND, a policy that reaches the goal "
                            "whatever branch each oneof takes (rewards ignored)")
    solve.add_argument("--heuristic", choices=HEURISTICS, default="hmax",
                       help="admissible heuristic of lao/lrtdp: hmax (h_max of the all-outcomes "
                            "determinization, default) or blind (no distance information)")
    solve.add_argument("--dead-ends", choices=tuple(DEAD_END_RULES), default="penalty",
                       help="SSP dead-end rule (gamma 1, horizon inf): penalty (give up at cost "
                            "D, default) or maxprob (goal probability first, then reward; vi "
                            "only)")
    solve.add_argument("--dead-end-penalty", type=positive(float), default=DEFAULT_PENALTY,
                       metavar="D", help=f"the penalty D (default {DEFAULT_PENALTY:g})")


def cmd_solve(args: argparse.Namespace) -> int:
    if args.planner in FOND_PLANNERS:
        report = solve_problem(args.domain, args.problem, planner=args.planner,
                               max_states=args.max_states, max_actions=args.max_actions,
                               max_memory=args.max_memory)
        rollouts = (report.simulate(args.simulate, np.random.default_rng(args.seed or 0))
                    if args.simulate and report.fond_kind != "none" else None)
        return _print_fond(args, report, rollouts)
    text = args.format == "text"
    quiet = False if args.quiet else None
    with Phases(enabled=quiet, log=quiet, command="solve") as phases:
        phases.phase("parsing")
        started = time.perf_counter()
        loaded = load(args.domain, args.problem)
        parsed = time.perf_counter() - started
        notes = _horizon_notes(args, loaded)
        if text:  # at once: the phases after it may take long
            phases.write(naming(loaded))
            for note in notes:
                phases.write(f"note:         {note}")
        else:  # before the solve, which may take long
            for note in notes:
                print(f"warning: {note}", file=sys.stderr)
        report = solve_problem(loaded, gamma=args.gamma, horizon=args.horizon,
                               epsilon=args.epsilon, max_states=args.max_states,
                               max_actions=args.max_actions,
                               planner=args.planner, heuristic=args.heuristic,
                               dead_ends=DeadEnds(args.dead_ends, args.dead_end_penalty),
                               seed=args.seed or 0, max_memory=args.max_memory,
                               progress=phases)
        report = _with_parsing(report, parsed)
        if args.export_graph is not None:
            phases.phase("writing the graph")
            import networkx as nx  # only here: networkx takes a tenth of a second to import

            from strips_apprentice.grounding.graph import state_graph
            graph = state_graph(report.ground_mdp)
            write_atomically(args.export_graph, "\n".join(nx.generate_graphml(graph)) + "\n")
        if args.simulate:
            phases.phase("simulating")
        rollouts = (report.simulate(args.simulate, np.random.default_rng(args.seed or 0))
                    if args.simulate else None)  # numpy.random (10 ms) only where it draws
    unused = _unused_solve_options(args, report)
    for note in unused:
        print(f"warning: {note}", file=sys.stderr)
    if not text:
        print(json.dumps(report.to_json(rollouts, notes + unused), indent=2))
        return 0
    _print_solve(report, rollouts, args.seed)
    return 0


def _with_parsing(report: SolveReport, parsed: float) -> SolveReport:
    """The report with the parsing done here, before solve_problem, timed in ``parse`` and
    ``total`` (solve_problem, given what was loaded, times no parsing)."""
    seconds = dict(report.seconds)
    seconds["total"] += parsed - seconds["parse"]
    seconds["parse"] = parsed
    return dataclasses.replace(report, seconds=seconds)


def _horizon_notes(args: argparse.Namespace, loaded: Loaded) -> list[str]:
    """What to say before solving a goal-only file with the default finite horizon: its value is
    the chance of the goal within H steps, planned stage by stage, where the user of such a file
    (IPPC goal-probability problems) most likely means the goal with no step limit."""
    problem = loaded.require_problem()
    domain = loaded.domain
    if args.horizon is not None or problem.horizon is not None:
        return []
    gamma = args.gamma if args.gamma is not None else problem.discount
    if gamma is not None and gamma < 1:  # the default horizon is then infinite
        return []
    if (domain.step_reward or 0) != 0 or any(isinstance(e, RewardEffect)
                                             for a in domain.actions
                                             for e in walk_effect(a.effect)):
        return []
    goal = problem.goal_reward if problem.goal_reward is not None else (
        1.0 if domain.step_reward is None else 0.0)  # no reward at all: 1 at the goal
    if goal <= 0:
        return []
    return [f"the goal is the only reward and the horizon is the default {DEFAULT_HORIZON}: "
            f"this plans the best chance of the goal within {DEFAULT_HORIZON} steps, stage by "
            "stage, which is slow on large problems; --horizon inf plans for reaching the goal "
            "with no step limit (a stochastic shortest path, searched from s0)"]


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
    "strong": "strong solution: the goal in at most {steps} whatever the branches",
    "strong-cyclic": "strong-cyclic solution: the goal is reached whatever the branches, as long "
                     "as no branch is starved forever (no bound on the steps)",
    "none": "no strong-cyclic solution: whatever the policy, some branches lead to a dead end",
}


def _print_fond(args: argparse.Namespace, report: SolveReport, rollouts: Any) -> int:
    plan, g = report.fond, report.ground_mdp
    if plan is None:
        raise UsageError(f"--planner {args.planner} gave no FOND plan")
    mdp, kind, steps = g.mdp, report.fond_kind, report.worst_case_steps
    counts = report.fond_counts
    if args.format == "json":
        print(json.dumps(report.to_json(rollouts), indent=2))
        return 0
    print(naming(report.loaded))
    print(f"reachability: {_sizes(mdp)}")
    print(f"planning:     strong-cyclic (FOND: every branch of an action may happen; rewards, "
          f"gamma and horizon ignored): {count(plan.iterations, 'round')} "
          f"({report.seconds['total']:.2f} s in all)")
    print(f"states:       {count(counts['strong_cyclic_states'], 'state')} with a "
          f"strong-cyclic solution, {counts['strong_states']:,} of them strong (goals "
          "included)")
    print(_FOND_ANSWERS[kind or "none"].format(steps=count(steps or 0, "step")))
    print(f"first action: {report.first_action or 'none'}")
    if rollouts is not None:
        print(f"{count(len(rollouts.returns), 'simulated episode')} (branches drawn 1/n): "
              "goal rate "
              f"{rollouts.goal_rate:.3f}, mean steps {np.mean(rollouts.steps):.3g}")
    return 0


def _print_planner(report: SolveReport) -> None:
    s, t, st = report.solution, report.seconds, report.search
    names = {"vi": "value iteration" if math.isinf(report.horizon) else "backward induction",
             "lao": "ILAO*", "lrtdp": "LRTDP"}
    criterion = (f"gamma {report.gamma:g}, horizon {format_horizon(report.horizon)}"
                 + (" (stochastic shortest path)" if report.ssp else ""))
    if st is None:
        print(f"planning:     {names['vi']}, {criterion}: {_sweeps(report)} "
              f"({t['planning']:.2f} s)")
    else:
        print(f"planning:     {names[report.planner]} ({st.heuristic}), {criterion}: "
              f"{count(st.iterations, 'iteration')}, {count(st.backups, 'backup')}, residual "
              f"{st.residual:.3g} {'<=' if st.residual <= st.threshold else '>'} "
              f"{st.threshold:.3g} ({t['search']:.2f} s)")
    if st is not None and st.bounds is not None:  # the goal-probability search
        within = "" if math.isinf(report.horizon) else f" within {int(report.horizon)} steps"
        if st.residual <= st.threshold:
            print(f"certified:    the policy's P(goal{within}) >= "
                  f"{report.goal_probability:.6g}, within {st.threshold:.3g} of the bound "
                  f"{st.bounds[1]:.6g} on any policy's value")
        else:
            print(f"not certified: the policy's P(goal{within}) >= "
                  f"{report.goal_probability:.6g}, any policy's value <= {st.bounds[1]:.6g}: "
                  f"a gap of {st.residual:.3g} > epsilon {st.threshold:.3g} (a stationary "
                  "policy cut short by the horizon; --horizon inf is the goal probability)")
        return
    if s.dead_ends is not None:
        print(f"dead ends:    {s.dead_ends.describe()}")
    if report.goal_probability is not None:
        print(f"P(goal) = {report.goal_probability:.6g} (the maximum)")


def _sweeps(report: SolveReport) -> str:
    """What the exact planner's iterations mean."""
    s = report.solution
    if math.isinf(report.horizon):
        return f"{count(s.iterations, 'iteration')}, residual {s.residual:.3g}"
    horizon = int(report.horizon)
    if s.iterations < horizon:  # backward induction stopped once the values repeated
        others = horizon - s.iterations
        return (f"{s.iterations} of {count(horizon, 'backup')} (converged: backup "
                f"{s.iterations} changed no value, so the other {count(others, 'stage')} "
                f"repeat{'s' * (others == 1)} it)")
    return f"{count(s.iterations, 'backup')}, one per step of the horizon"


def _print_solve(report: SolveReport, rollouts: Any, seed: int | None) -> None:
    g, t = report.ground_mdp, report.seconds
    loaded = report.loaded
    rng = np.random.default_rng(seed or 0)
    print(f"grounding:    {count(len(g.task.actions), 'ground action')}, "
          f"{count(len(g.task.atoms), 'fluent atom')} ({t['parse'] + t['ground']:.2f} s)")
    if report.planner_reason:
        print(f"planner:      auto chose {report.planner}: {report.planner_reason} "
              f"({t.get('choice', 0.0):.2f} s)")
    if report.search is None:
        print(f"reachability: {_sizes(g.mdp)}, depth {g.depth} ({t['reachability']:.2f} s)")
    else:
        st = report.search
        nodes = ("" if st.nodes == st.states_generated
                 else f", {count(st.nodes, '(state, steps) node')}")
        print(f"search:       {count(st.states_expanded, 'state')} expanded of "
              f"{st.states_generated:,} generated{nodes}; "
              f"{count(g.mdp.n_entries, 'transition')}")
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
          f"{count(run.steps[0], 'step')}, goal {reached}")
    shown = run.trajectory[:30]
    for i, step in enumerate(shown, 1):
        print(f"  {i:3d}  {step.action:<40s} reward {step.reward:g}")
    if len(run.trajectory) > len(shown):
        print(f"  ... {count(len(run.trajectory) - len(shown), 'more step')}")
    if rollouts is not None:
        n = len(rollouts.returns)
        print(f"{count(n, 'simulated episode')}: mean return {rollouts.mean_return:.6g} "
              f"(std {rollouts.return_std:.3g}, standard error "
              f"{rollouts.return_std / math.sqrt(n):.3g})"
              + (f", goal rate {rollouts.goal_rate:.3f}" if has_goal else ""))


def _sizes(mdp: Any) -> str:
    return (f"{count(mdp.n_states, 'state')}, {count(mdp.n_rows, 'state-action pair')}, "
            f"{count(mdp.n_entries, 'transition')}")
