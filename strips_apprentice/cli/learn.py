"""``learn``: run a learning agent with a teacher (the apprenticeship protocol), printing one
line per episode or the JSON report."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from strips_apprentice.agent import (
    PROTOCOL_TABLE,
    PROTOCOLS,
    EpisodeRecord,
    LearningRun,
    ProtocolSettings,
    ReplayTeacher,
    TraceRecorder,
    describe_saved,
    export_text,
    learning_run,
    observation_phase,
    run,
    settings_warnings,
    teacher_goal_probability,
)
from strips_apprentice.agent.protocols import AUTO, MAX_EPISODE_STEPS
from strips_apprentice.cli.options import (
    COMMAND_HELP,
    UsageError,
    add_discounting,
    add_learner,
    add_limits,
    add_output,
    below_one,
    check_horizon,
    count,
    format_horizon,
    ground_actions,
    naming,
    number,
    positive,
    probability,
    seed_type,
)
from strips_apprentice.files import write_atomically
from strips_apprentice.language import Loaded, load
from strips_apprentice.progress import Phases, progress_bar
from strips_apprentice.solving import planning_settings


def add_learn(commands: Any) -> None:
    learn = commands.add_parser(
        "learn", help=COMMAND_HELP["learn"],
        description="Run a model-learning agent on DOMAIN/PROBLEM: it is told the outcomes' "
                    "effects and the rewards, and learns what is hidden (preconditions and "
                    "outcome probabilities by default).")
    learn.add_argument("domain", metavar="DOMAIN", help="domain file, or a shipped domain's name")
    learn.add_argument("problem", metavar="PROBLEM", nargs="?",
                       help="problem file, or the name of a problem beside the domain")
    add_learner(learn, rewards=True)
    learn.add_argument("--teacher", help="teacher file, the name of a teacher beside the "
                                         "domain (default: the domain's only teacher), or a "
                                         "recording FILE.trace to replay")
    learn.add_argument("--protocol", choices=PROTOCOLS, default="value",
                       help="; ".join(f"{name}: {what}" for name, what in
                                      PROTOCOL_TABLE.items()).replace("%", "%%"))
    learn.add_argument("--episodes", type=positive(int), default=20,
                       help="episodes to run (default 20)")
    learn.add_argument("--seed", type=seed_type, default=0, help="seed of the run (default 0)")
    learn.add_argument("--epsilon", type=positive(float), default=None,
                       help="the teacher's tolerance epsilon (default: 10%% of the problem's "
                            "value range V_max - V_min)")
    learn.add_argument("--k", type=positive(float), default=None,
                       help="accuracy factor k (default 2; 4 for the observation protocol)")
    learn.add_argument("--observe-episodes", type=_observe_episodes, default=5,
                       help="episodes per observation phase (observation protocol; default "
                            "5), or 'auto': Remark 1's m = A_1 + A_2 from the learners' "
                            "bounds and Hoeffding, printed with its parts")
    learn.add_argument("--goal-epsilon", type=probability, default=None,
                       help="the goal-probability protocol's tolerance on a probability "
                            "(default 0.1: 10%% of the probability range, as epsilon is of "
                            "the value range); a trace when the agent's is below the "
                            "teacher's by more than ((k-1)/k) of it")
    learn.add_argument("--samples", type=positive(int),
                       help="m, samples per outcome parameter (default: Hoeffding of "
                            "--epsilon-t and --delta)")
    learn.add_argument("--epsilon-t", type=below_one, default=0.2,
                       help="accuracy of the outcome probabilities (default 0.2)")
    learn.add_argument("--delta", type=below_one, default=0.05,
                       help="confidence: the learners may be wrong with probability delta "
                            "(default 0.05)")
    learn.add_argument("--min-effect-probability", type=probability, default=0.1,
                       help="smallest probability of an effect, for KWIK negatives (default 0.1)")
    learn.add_argument("--accuracy", choices=("practical", "theory"), default="practical",
                       help="practical defaults, or section 3.2's epsilon_T and m derived from "
                            "--epsilon, --delta, gamma (< 1) and k (default practical)")
    learn.add_argument("--kwik-size", type=positive(int),
                       help="largest KWIK conjunction (default: as large as 200,000 "
                            "hypotheses allow)")
    learn.add_argument("--rmax", type=number,
                       help="R_max: the trap pays it on entry and at every step (default: the "
                            "optimistic bound from the rewards, the horizon and gamma)")
    add_discounting(learn)
    add_limits(learn)
    add_output(learn)
    learn.add_argument("--export-model", type=Path, metavar="FILE",
                       help="write what the agent learned as a domain file")
    learn.add_argument("--record-traces", type=Path, metavar="FILE",
                       help="write every trace the teacher gives to a trace file (replay it "
                            "later with --teacher FILE)")
    learn.add_argument("--save-learners", type=Path, metavar="FILE",
                       help="write what the learners know to FILE (JSON) after every episode, "
                            "atomically, and at the end")
    learn.add_argument("--load-learners", type=Path, metavar="FILE",
                       help="start from learners saved by --save-learners, on any problem of "
                            "the same domain")


def _observe_episodes(text: str) -> int | str:
    if text == AUTO:
        return text
    return positive(int)(text)  # type: ignore[no-any-return]


def _warn_unused(args: argparse.Namespace) -> None:
    if args.protocol == "observation" and args.k is not None and args.k < 4:
        raise UsageError("the observation protocol needs --k 4 or more (section 5)")
    if args.protocol == "autonomous" and args.teacher is not None:
        print("warning: --teacher is not used by the autonomous protocol", file=sys.stderr)
    if args.protocol == "autonomous" and args.record_traces is not None:
        print("warning: the autonomous protocol gives no traces to record", file=sys.stderr)


def _set_up(args: argparse.Namespace) -> tuple[LearningRun, Loaded]:
    """The run (with V_T(s0), None without a teacher) and the files loaded, under phases shown
    on a terminal: the set-up takes seconds on larger problems."""
    with Phases(log=False) as phases:
        phases.phase("parsing")
        loaded = load(args.domain, args.problem)
        problem = loaded.require_problem()
        gamma, _ = planning_settings(problem, args.gamma, args.horizon)
        if args.accuracy == "theory" and not 0 < gamma < 1:
            raise UsageError("--accuracy theory needs a discount below 1 (--gamma)")
        phases.phase("building the learning environment")
        protocol = ProtocolSettings(args.protocol, args.epsilon, args.k, args.observe_episodes,
                                    args.goal_epsilon)
        setup = learning_run(
            loaded, args.agent, protocol, teacher=args.teacher, gamma=args.gamma,
            horizon=args.horizon, hidden=args.hidden, accuracy=args.accuracy,
            environment={"max_states": args.max_states, "rmax": args.rmax,
                         "max_memory": args.max_memory},
            preconditions=args.preconditions, outcomes=args.outcomes, rewards=args.rewards,
            granularity=args.granularity, samples=args.samples, delta=args.delta,
            min_effect_probability=args.min_effect_probability, epsilon_t=args.epsilon_t,
            kwik_size=args.kwik_size, explore_dead_ends=args.explore_dead_ends,
            unknown_outcomes=args.unknown_outcomes,
            phase=phases.phase)
    return setup, loaded


def _print_header(args: argparse.Namespace, setup: LearningRun, loaded: Loaded, samples: int,
                  saved: Any, phase: Any) -> None:
    env, settings, protocol, v_t = setup.env, setup.settings, setup.protocol, setup.teacher_value
    print(f"{naming(loaded)}: {count(len(env.states), 'state')}, "
          f"{ground_actions(env.n_actions, env.hidden)}; agent "
          f"{args.agent} ({settings.preconditions} preconditions, {settings.outcomes} "
          f"{settings.granularity} probabilities, {settings.rewards} rewards, m = "
          f"{samples}); hidden {','.join(env.hidden)}; protocol {args.protocol}, k "
          f"{protocol.k:g}; gamma {env.gamma:g}, horizon {format_horizon(env.horizon)}")
    if saved is not None:
        print(f"starting from the learners saved in {args.load_learners}, learned on "
              f"{'; '.join(describe_saved(saved))}")
    if setup.teacher is not None:
        print(f"teacher {setup.teacher.spec.name}: V_T(s0) = {v_t:.4g}")
    print(f"optimistic bound: {env.bounds.describe()}; an unknown outcome distribution: "
          + ("its best outcome (beyond the paper)" if settings.unknown_outcomes == "best"
             else "the trap (the paper)"))
    origin = "given" if args.epsilon is not None else protocol.epsilon_origin(env.bounds)
    line = f"epsilon {protocol.tolerance:.4g} ({origin}), epsilon_T {settings.epsilon_t:g}"
    threshold = protocol.trace_threshold(v_t)
    if threshold is not None:
        line += f"; trace threshold {threshold:.4g}"
    print(line)
    _print_communication(args, setup, phase)
    print(f"{'episode':>7} {'U_A(s0)':>10} {'V_T(s0)':>10} {'trace':>5} {'return':>9} "
          f"{'steps':>6} {'K':>6} {'M':>6} {'P':>6}")


def _print_communication(args: argparse.Namespace, setup: LearningRun, phase: Any) -> None:
    """The goal-probability margin and threshold, the equivalence query's rule, the observation
    phase's length with its parts (``phase``, for ``--observe-episodes auto``)."""
    protocol, teacher = setup.protocol, setup.teacher
    if args.protocol == "goal-probability" and teacher is not None:
        p_t = teacher_goal_probability(teacher, MAX_EPISODE_STEPS)
        origin = "given" if args.goal_epsilon is not None else "10% of a probability's range"
        print(f"goal probability: P_T(s0) = {p_t:.4g}; epsilon_G {protocol.goal_epsilon:g} "
              f"({origin}); a trace when the agent's P_A (the trap counted as the goal: "
              f"optimistic) is below {protocol.goal_threshold(p_t):.4g}")
    if args.protocol == "equivalence-query":
        print("equivalence query: a trace when U_T(s0) < V_T - epsilon/k and V_A(s0) < V_T - "
              "epsilon; the agent exposes its whole model")
    if phase is not None:
        print(phase.describe())


def _episodes(args: argparse.Namespace, setup: LearningRun, agent: Any,
              recorder: TraceRecorder | None) -> list[EpisodeRecord]:
    """The run's episodes, each printed as it ends (text) above a progress bar."""
    text = args.format == "text"
    bar = progress_bar(args.episodes, "episode", "episodes")  # after the header: below it

    def show(record: EpisodeRecord) -> None:
        if text:  # above the bar, not into its line
            v_t = "-" if record.teacher_value is None else f"{record.teacher_value:.4g}"
            bar.write(f"{record.episode:>7} {record.expected_utility:>10.4g} {v_t:>10} "
                      f"{'yes' if record.trace else 'no':>5} {record.return_:>9.4g} "
                      f"{record.steps:>6} {record.dont_knows:>6} {record.mistakes:>6} "
                      f"{record.pessimistic:>6}", file=sys.stdout)
        if args.save_learners is not None:  # a killed run keeps its last complete episode
            agent.save_learners(args.save_learners)
        bar.update(1)

    try:
        with bar:
            return run(agent, setup.teacher, setup.protocol, args.episodes,
                       np.random.default_rng(args.seed), show,
                       recorder.demonstration if recorder is not None else None)
    finally:
        if recorder is not None:
            recorder.close()


def cmd_learn(args: argparse.Namespace) -> int:
    check_horizon(args)
    _warn_unused(args)
    setup, loaded = _set_up(args)
    v_t = setup.teacher_value
    agent = setup.agent()
    saved = agent.load_learners(args.load_learners) if args.load_learners else None
    phase = None
    if setup.protocol.observe_episodes == AUTO:  # Remark 1's m, once, for the agent that runs
        phase = observation_phase(agent, setup.protocol, args.episodes)
        setup = replace(setup, protocol=replace(setup.protocol, observe_episodes=phase.episodes))
    recorder = None
    if args.record_traces is not None and setup.teacher is not None:
        recorder = TraceRecorder(args.record_traces, setup.env, setup.teacher.spec.name)
    notes = settings_warnings(setup.env, setup.protocol, setup.settings, v_t)
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    if args.format == "text":
        _print_header(args, setup, loaded, agent.samples, saved, phase)
    records = _episodes(args, setup, agent, recorder)
    if recorder is not None:
        print(f"{count(recorder.demonstrations, 'trace')} ({count(recorder.steps, 'step')}) "
              f"recorded in {args.record_traces}", file=sys.stderr)
    if isinstance(setup.teacher, ReplayTeacher):
        print(f"{setup.teacher.replayed} of {len(setup.teacher.demonstrations)} recorded "
              "demonstrations replayed", file=sys.stderr)
    if args.export_model is not None:
        write_atomically(args.export_model, export_text(agent))
    if args.save_learners is not None:
        agent.save_learners(args.save_learners)
    if args.format == "text":
        traces = sum(r.trace for r in records)
        print(f"{count(traces, 'trace')} in {count(len(records), 'episode')}; "
              f"{count(agent.counts.replans, 'replan')} over "
              f"{count(agent.counts.steps, 'observed step')}"
              + (f"; {count(agent.counts.ambiguous_outcomes, 'ambiguous observation')} of "
                 "outcomes (two outcomes explain them alike)"
                 if agent.counts.ambiguous_outcomes else ""))
        return 0
    print(json.dumps(setup.to_json(agent, records, seed=args.seed, episodes=args.episodes,
                                   teacher_value=v_t, warnings=notes,
                                   learners_from=None if saved is None else {
                                       "file": str(args.load_learners),
                                       "learned_on": saved.learned_on}), indent=2))
    return 0
