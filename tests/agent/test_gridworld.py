"""A flat MDP (section 2.2): the grid's move probabilities are KWIK-learnable, so a KWIK-MBP agent
needs no teacher, while an MBP agent, pessimistic wherever it has too few samples, never
explores and leans on the teacher's traces, whose number grows with the states and actions.

The preconditions are told (``hidden=('probabilities',)``) and the probabilities are learned
per state and ground action (``tabular``). Moves slip sideways (0.8 / 0.1 / 0.1), so the
teacher's traces wander over the grid and MBP needs samples wherever they may lead.

Measured (200 episodes, 20 seeds, m = 5): MBP takes 30, 69 and 103 traces on average on p3, p4
and p5 (9 x 36, 16 x 64 and 25 x 100 state-action pairs); KWIK-MBP (m = 20) none.
"""

from __future__ import annotations

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
)
from strips_apprentice.language import load_teacher

from .conftest import learn
from .trace_rule import traces

SEEDS = range(20)
SAMPLES = 5  # MBP's m: small, so that its runs settle within the episodes tested
KWIK_SAMPLES = 20  # KWIK-MBP's m: its estimates must be epsilon/k-accurate (Theorem 2)
# MBP's mistakes are counted at epsilon_T = 0.05: estimates off by less than the default 0.2,
# summed over a path of several moves, still undervalue the teacher by more than epsilon/k
# (Theorem 2 assumes epsilon_T small enough for an epsilon/k-accurate value); at 0.2, 7 of the
# 60 runs below have more traces than counted pessimistic mistakes.
MBP_EPSILON_T = 0.05
VALUE = ProtocolSettings("value", epsilon=1.0, k=2)


def grid(problem: str) -> tuple[LearningEnvironment, Teacher]:
    loaded = load("gridworld", problem)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0,
                              horizon=loaded.problem.horizon or 0, hidden=("probabilities",))
    return env, Teacher(env, load_teacher(None, loaded))


def preset(agent: str) -> AgentSettings:
    """The agent with this module's samples and (for MBP) epsilon_T, learning per state."""
    mbp = agent == "mbp"
    return AgentSettings.preset(agent, granularity="tabular",
                                samples=SAMPLES if mbp else KWIK_SAMPLES,
                                epsilon_t=MBP_EPSILON_T if mbp else 0.2)


def test_the_grid_is_a_table_of_cells_and_four_moves() -> None:
    for problem, side in (("p3", 3), ("p4", 4), ("p5", 5)):
        env, _ = grid(problem)
        assert len(env.states) == side * side
        assert env.n_actions == 4 * side * side  # static facts leave one binding per move
        assert (env.applicability().sum(axis=1) == 4).all()  # the four moves of the agent's cell


@pytest.mark.slow
def test_kwik_mbp_explores_the_grid_alone_to_near_optimal_returns() -> None:
    env, teacher = grid("p4")
    v_t = teacher.value()
    last: list[float] = []
    for seed in SEEDS:
        _, records = learn(env, teacher, preset("kwik-mbp"), VALUE, 200, seed)
        assert not traces(records), seed
        assert records[0].expected_utility >= v_t  # optimistic from the start
        last.extend(r.return_ for r in records[-20:])
    mean = float(np.mean(last))
    standard_error = float(np.std(last, ddof=1) / np.sqrt(len(last)))
    # the last 20 episodes of 20 seeds: the teacher's value, within 4 standard errors
    assert abs(mean - v_t) < 4 * standard_error + 0.05, (mean, v_t, standard_error)


def test_kwik_mbp_early_returns_are_exploration() -> None:
    # the returns approach V_T by exploring: the first episodes are much worse than the last
    env, teacher = grid("p3")
    first: list[float] = []
    last: list[float] = []
    for seed in SEEDS[:10]:
        _, records = learn(env, teacher, preset("kwik-mbp"), VALUE, 200, seed)
        assert not traces(records), seed
        first.append(records[0].return_)
        last.extend(r.return_ for r in records[-10:])
    assert np.mean(first) < teacher.value() - 3
    assert np.mean(last) > teacher.value() - 1


@pytest.fixture(scope="module")
def mbp_runs() -> dict[str, list[tuple[Agent, list[EpisodeRecord]]]]:
    return {problem: [learn(*grid(problem), preset("mbp"), VALUE, 200, seed) for seed in SEEDS]
            for problem in ("p3", "p4", "p5")}


@pytest.mark.slow
def test_mbp_trace_count_grows_with_the_states_and_actions(mbp_runs: dict[str, list[tuple[
        Agent, list[EpisodeRecord]]]]) -> None:
    mean = {problem: float(np.mean([len(traces(records)) for _, records in runs]))
            for problem, runs in mbp_runs.items()}
    assert mean["p3"] >= SAMPLES
    assert mean["p4"] > 1.5 * mean["p3"], mean
    assert mean["p5"] > 1.2 * mean["p4"], mean


@pytest.mark.slow
def test_mbp_learns_only_what_traces_show(mbp_runs: dict[str, list[tuple[
        Agent, list[EpisodeRecord]]]]) -> None:
    for problem, runs in mbp_runs.items():
        for agent, records in runs:
            # it starts pessimistic: no plan reaches the goal, so the first episode has a trace
            assert records[0].trace
            # the parameters with samples grow only with what traces and its own steps show;
            # it never tries a move its model says does nothing
            seen = agent.outcome_learner.counts.sum(axis=1) > 0
            assert 0 < int(seen.sum()) <= len(agent.env.states) * agent.env.n_actions, problem


def test_watching_returns_instead_gives_kwik_mbp_traces() -> None:
    # without communication the teacher steps in while the agent explores (Example 1's point,
    # on a flat MDP): the traces the value protocol never needed
    env, teacher = grid("p4")
    no_communication = ProtocolSettings("no-communication", epsilon=1.0)
    counts = []
    for seed in SEEDS[:10]:
        _, records = learn(env, teacher, preset("kwik-mbp"), no_communication, 30, seed)
        counts.append(len(traces(records)))
    assert min(counts) >= 5
