"""The shipped Figure 2 experiments, a few trials of each: every trace satisfies line 8 of
Algorithm 1 and every episode's case of Theorem 2's proof is consistent; and the dead-end
option beyond the paper (``explore_dead_ends``) does what it says."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import Agent, AgentSettings, LearningEnvironment
from strips_apprentice.experiments import (
    CASES,
    Experiment,
    ResultStore,
    load_experiment,
    process_pool,
    run_experiments,
    study_files,
)
from strips_apprentice.experiments.summary import summarize


def reading(experiment: Experiment, unknown_outcomes: str) -> Experiment:
    """The experiment with every agent reading unknown outcome distributions this way."""
    agents = tuple(dataclasses.replace(a, overrides=tuple(
        (k, v) for k, v in a.overrides if k != "unknown_outcomes") + (
        ("unknown_outcomes", unknown_outcomes),)) for a in experiment.agents)
    return dataclasses.replace(experiment, agents=agents)


@pytest.mark.slow
@pytest.mark.parametrize("unknown_outcomes", ["trap", "best"])
def test_figure2_trials_keep_the_trace_rule_and_the_cases_of_theorem_2(
        tmp_path: Path, unknown_outcomes: str) -> None:
    """As shipped (the paper's trap) and with learn's default reading (the best outcome)."""
    experiments = [reading(load_experiment(f).with_trials(1), unknown_outcomes)
                   for f in study_files("figure2")]
    assert experiments
    assert all(a.settings().unknown_outcomes == unknown_outcomes
               for e in experiments for a in e.agents)
    with ResultStore(tmp_path) as store, process_pool(2) as pool:
        run_experiments(experiments, store, pool, show_progress=False)
        summaries = summarize(store, "figure2")
        episodes = store.episodes()
    assert all(row["theorem_case"] in CASES for row in episodes)
    for s in summaries:
        assert s.violations == (), s.violations
        assert sum(s.cases.values()) == s.trials * s.episodes  # one case per episode
        traced = sum(n for case, n in s.cases.items()
                     if case.endswith("-trace") and not case.endswith("-no-trace"))
        assert traced == sum(s.traces)
        assert s.cases.get("explain-no-trace", 0) == 0
        if s.agent == "kwik":
            assert sum(s.traces) == 0  # KWIK never gets a trace (section 4.2)
        else:
            assert min(s.traces) >= 1  # MBP and KWIK-MBP: the first episode's trace


def fresh_agent(explore: bool) -> tuple[LearningEnvironment, Agent]:
    loaded = load("blocksworld", "p3")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 100)
    return env, Agent(env, AgentSettings.preset("kwik-mbp", explore_dead_ends=explore))


def test_dead_end_actions_rotate_through_the_attempts_that_could_change_the_state() -> None:
    env, agent = fresh_agent(True)
    s0 = env.initial_state
    # before any positive example MBP predicts "not applicable" everywhere: s0 is a believed
    # dead end, and the agent tries every attempt that could change it, one after the other
    rows = slice(int(env.layout.state_ptr[s0]), int(env.layout.state_ptr[s0]) + env.n_actions)
    changing_rows = ~agent.row_noop[rows]
    assert np.all(agent.pre_known[rows][changing_rows] & ~agent.pre_holds[rows][changing_rows])
    changing = {a for a in range(env.n_actions) if not env.pair(s0, a).no_op}
    tried = [agent.act(s0, 100) for _ in range(len(changing))]
    assert set(tried) == changing
    # the plan is unchanged by the option
    _, plain = fresh_agent(False)
    assert plain.expected_utility() == agent.expected_utility()
    assert plain.act(s0, 100) not in tried[1:2] or len(changing) == 1


def test_no_dead_end_where_an_action_is_believed_to_apply() -> None:
    env, agent = fresh_agent(True)
    s0 = env.initial_state
    start = int(env.layout.state_ptr[s0])
    applicable = int(env.applicable_actions(s0)[0])
    agent.pre_holds[start + applicable] = True  # believed to apply
    assert agent.dead_end_action(s0) is None
    goal = int(np.flatnonzero(env.goal)[0])
    assert agent.dead_end_action(goal) is None


@pytest.mark.slow
def test_the_dead_end_option_speeds_kwik_mbp_up_at_5_blocks(tmp_path: Path) -> None:
    (path,) = [p for p in study_files("dead-ends")]
    experiment = dataclasses.replace(load_experiment(path).with_trials(3),
                                     problems=("p5",), problem_ids=("p5",))
    assert experiment.problem_ids == ("p5",)
    with ResultStore(tmp_path) as store, process_pool(2) as pool:
        run_experiments([experiment], store, pool, show_progress=False)
        by_agent = {s.agent: s for s in summarize(store)}
    plain, remedy = by_agent["kwik-mbp"], by_agent["kwik-mbp-dead-ends"]
    assert remedy.violations == () and plain.violations == ()
    # measured over 30 trials: the first episode whose plan is worth V_T - epsilon falls
    # from a median of about 28 to about 5 (docs/figure2.md)
    assert all(f is not None for f in remedy.first_near)
    assert np.median(remedy.first_near) + 10 < np.median(
        [40 if f is None else f for f in plain.first_near])
    assert np.mean(remedy.below) < 0.5 * np.mean(plain.below)


def test_the_page_counts_the_trials_the_study_runs() -> None:
    # issue 22: `experiment figure2` runs the Wumpus column too (270 trials) where the page said
    # 180 without saying of what
    page = (Path(__file__).resolve().parents[2] / "docs" / "figure2.md").read_text()
    experiments = [load_experiment(f) for f in study_files("figure2")]
    total = sum(e.trials * len(e.agents) * len(e.problems) for e in experiments)
    blocks = sum(e.trials * len(e.agents) * len(e.problems) for e in experiments
                 if "blocksworld" in str(e.domain))
    assert f"{total} trials in all" in page
    for n in (blocks, total - blocks):
        assert f"({n} trials)" in page or f"({n})" in page
    assert "of the 180 trials" not in page


def test_the_readme_usage_names_every_option_of_experiment_and_plot() -> None:
    # issue 22: the usage line of `experiment` left out --no-plot and --plot
    import argparse

    from strips_apprentice.cli import build_parser

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    usage = readme[readme.index("## Command line"):readme.index("## Command line: input")]
    (commands,) = [a for a in build_parser()._actions
                   if isinstance(a, argparse._SubParsersAction)]
    for name in ("experiment", "plot"):
        lines = usage[usage.index(f"strips_apprentice {name} "):].split("python -m")[0]
        for action in commands.choices[name]._actions:
            if action.option_strings and action.dest not in ("help", "debug"):
                assert any(s in lines for s in action.option_strings), (name, action.dest)
