"""The goal-probability and equivalence-query protocols, and Remark 1's observation length."""

from __future__ import annotations

import math

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EquivalenceQuery,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    goal_probability,
    observation_phase,
    resolved_for,
    run,
    teacher_goal_probability,
)
from strips_apprentice.agent.communications import (
    PRACTICAL_OBSERVE_EPISODES,
    hoeffding_episodes,
    model_size,
)
from strips_apprentice.agent.protocols import MAX_EPISODE_STEPS
from strips_apprentice.errors import ProtocolError
from strips_apprentice.language import load_teacher

from .trace_rule import assert_trace_rule, traces


def _world(domain: str, problem: str) -> tuple[LearningEnvironment, Teacher]:
    loaded = load(domain, problem)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0,
                              horizon=loaded.problem.horizon or 100)
    return env, Teacher(env, load_teacher(None, loaded))


@pytest.fixture(scope="module")
def ferry() -> tuple[LearningEnvironment, Teacher]:
    """The goal-reward-only ferry: values are 10 times goal probabilities."""
    return _world("ferry", "p5")


@pytest.fixture(scope="module")
def lock() -> tuple[LearningEnvironment, Teacher]:
    return _world("combination-lock", "p8")


def resolved(env: LearningEnvironment, protocol: str, **fields: object) -> ProtocolSettings:
    return ProtocolSettings(protocol, **fields).resolved(env.bounds)  # type: ignore[arg-type]


# ---------------------------------------------------------------------- goal probability
def test_the_teachers_goal_probability_is_the_value_over_the_goal_reward(
        ferry: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = ferry
    assert env.task.goal_reward == 10
    assert teacher_goal_probability(teacher, MAX_EPISODE_STEPS) == pytest.approx(
        teacher.value() / 10)


def test_goal_only_rewards_make_the_goal_probability_the_value_protocol(
        ferry: tuple[LearningEnvironment, Teacher]) -> None:
    """Where the goal reward G is the only reward (gamma 1), P_A = U_A / G (the trap is worth G:
    counted as the goal), so the two protocols trace in the same episodes when epsilon_G is
    epsilon / G: Theorem 2 carries over."""
    env, teacher = ferry
    value = resolved(env, "value", epsilon=1.0)
    goal = resolved(env, "goal-probability", epsilon=1.0, goal_epsilon=0.1)
    for seed in range(3):
        by_value = run(Agent(env, AgentSettings.preset("kwik-mbp")), teacher, value, 12,
                       np.random.default_rng(seed))
        by_goal = run(Agent(env, AgentSettings.preset("kwik-mbp")), teacher, goal, 12,
                      np.random.default_rng(seed))
        assert_trace_rule(by_goal, goal, teacher.value())
        for v, g in zip(by_value, by_goal, strict=True):
            assert g.goal_probability == pytest.approx(v.expected_utility / 10)
            assert g.trace == v.trace
        assert traces(by_goal) == traces(by_value)


def test_with_step_costs_the_goal_probability_is_not_the_value(
        lock: tuple[LearningEnvironment, Teacher]) -> None:
    """The lock pays -1 per step and nothing for the goal: an agent that reaches the goal by a
    long route has its full goal probability and is not traced, while the value protocol
    would trace it (the docstring's 'what does not carry over')."""
    env, teacher = lock
    settings = resolved(env, "goal-probability")
    agent, = [Agent(env, AgentSettings.preset("kwik-mbp"))]
    records = run(agent, teacher, settings, 8, np.random.default_rng(0))
    assert_trace_rule(records, settings, teacher.value())
    assert records[0].trace and records[0].goal_probability == 0.0  # MBP: nothing applies
    assert all(r.teacher_goal_probability == pytest.approx(1.0) for r in records)


def test_the_trap_counts_as_the_goal(lock: tuple[LearningEnvironment, Teacher]) -> None:
    """A KWIK agent's first plan runs into don't-knows: it announces it reaches the goal."""
    env, _ = lock
    agent = Agent(env, AgentSettings.preset("kwik"))
    assert goal_probability(agent, MAX_EPISODE_STEPS) == pytest.approx(1.0)
    assert agent.expected_utility() > -24  # it plans for the trap, not the worst value


def test_a_larger_margin_gives_fewer_traces(ferry: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = ferry
    counts = []
    for margin in (0.01, 1.0):
        settings = resolved(env, "goal-probability", goal_epsilon=margin)
        records = run(Agent(env, AgentSettings.preset("kwik-mbp")), teacher, settings, 12,
                      np.random.default_rng(4))
        assert_trace_rule(records, settings, teacher.value())
        counts.append(len(traces(records)))
    assert counts[1] <= counts[0]
    assert counts[1] == 1  # only P_A = 0 (MBP's first plan) is below P_T - 0.5


@pytest.mark.parametrize("margin", [0.0, -0.1, 1.5])
def test_the_goal_margin_is_checked(margin: float) -> None:
    with pytest.raises(ProtocolError, match="epsilon_G"):
        ProtocolSettings("goal-probability", goal_epsilon=margin)


def test_the_goal_margin_defaults_to_a_tenth_of_a_probability() -> None:
    settings = ProtocolSettings("goal-probability", epsilon=1.0)
    assert settings.goal_epsilon is None
    resolved_settings = settings.resolved(_world("ferry", "p5")[0].bounds)
    assert resolved_settings.goal_epsilon == 0.1
    assert resolved_settings.goal_threshold(0.9) == pytest.approx(0.85)  # k = 2


# ---------------------------------------------------------------------- equivalence query
@pytest.mark.parametrize("agent", ["mbp", "kwik-mbp", "kwik"])
def test_the_equivalence_query_rule(agent: str, ferry: tuple[LearningEnvironment, Teacher],
                                    lock: tuple[LearningEnvironment, Teacher]) -> None:
    for env, teacher in (ferry, lock):
        settings = resolved(env, "equivalence-query")
        records = run(Agent(env, AgentSettings.preset(agent)), teacher, settings, 10,
                      np.random.default_rng(2))
        assert_trace_rule(records, settings, teacher.value())


def test_no_trace_when_the_model_does_not_undervalue_the_teacher(
        ferry: tuple[LearningEnvironment, Teacher], monkeypatch: pytest.MonkeyPatch) -> None:
    """U_T >= V_T - epsilon/k: no trace, however poor the agent's plan (Definition 5)."""
    env, teacher = ferry
    settings = resolved(env, "equivalence-query")
    monkeypatch.setattr(teacher, "value_in", lambda *args: teacher.value())
    records = run(Agent(env, AgentSettings.preset("mbp")), teacher, settings, 8,
                  np.random.default_rng(0))
    assert records[0].agent_value is not None
    assert records[0].agent_value < teacher.value() - settings.tolerance  # a poor plan
    assert not traces(records)


def test_no_trace_when_the_plan_is_within_epsilon(
        ferry: tuple[LearningEnvironment, Teacher], monkeypatch: pytest.MonkeyPatch) -> None:
    """Even a model that undervalues the teacher gets no trace once V_A >= V_T - epsilon."""
    env, teacher = ferry
    settings = resolved(env, "equivalence-query")
    monkeypatch.setattr(teacher, "value_in", lambda *args: -1e6)  # always undervalued
    records = run(Agent(env, AgentSettings.preset("kwik-mbp")), teacher, settings, 12,
                  np.random.default_rng(0))
    assert records[0].trace  # MBP's first plan does nothing
    for r in records:
        assert r.agent_value is not None
        assert r.trace == (r.agent_value < teacher.value() - settings.tolerance)
    assert not all(r.trace for r in records)


def test_u_t_is_computed_once_per_model(lock: tuple[LearningEnvironment, Teacher],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    env, teacher = lock
    calls: list[int] = []
    values = teacher.values

    def counted(*args: object, **kwargs: object) -> np.ndarray:
        calls.append(1)
        return values(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(teacher, "values", counted)
    monkeypatch.setattr(teacher, "_value_in", None)
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    settings = resolved(env, "equivalence-query")
    query = EquivalenceQuery(teacher, settings.tolerance, settings.k)
    for _ in range(3):
        query.ask(agent)  # the same model: one evaluation
    assert query.evaluations == 1 and len(calls) == 1
    run(agent, teacher, settings, 6, np.random.default_rng(0))
    models = agent.counts.replans
    assert len(calls) <= models + 1  # one U_T per model the agent planned on (+ V_T once)


def test_the_teacher_reads_the_whole_model(lock: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = lock
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    records = run(agent, teacher, resolved(env, "equivalence-query"), 3,
                  np.random.default_rng(0))
    assert records[-1].told == model_size(agent) > len(env.states)
    value = run(Agent(env, AgentSettings.preset("kwik-mbp")), teacher, resolved(env, "value"),
                3, np.random.default_rng(0))
    assert all(r.told == 1 for r in value)


# ---------------------------------------------------------------------- observation length
@pytest.mark.parametrize("value_range,tolerance,delta", [(23.0, 0.575, 0.05), (1.0, 0.25, 0.1),
                                                         (99.0, 2.475, 0.01)])
def test_hoeffding_episodes_is_the_least_that_suffices(value_range: float, tolerance: float,
                                                       delta: float) -> None:
    n = hoeffding_episodes(value_range, tolerance, delta)

    def failure(m: int) -> float:
        return 2 * math.exp(-2 * m * tolerance ** 2 / value_range ** 2)

    assert failure(n) <= delta < failure(n - 1)


def test_auto_falls_back_to_the_practical_length_and_says_so(
        lock: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = lock
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    settings = ProtocolSettings("observation", observe_episodes="auto")
    length = observation_phase(agent, settings.resolved(env.bounds), 30)
    assert length.a2 == hoeffding_episodes(23.0, 2.3 / 4, 0.05) > 30
    assert length.practical and length.episodes == PRACTICAL_OBSERVE_EPISODES
    assert "never speak" in length.describe() and "A_2 = 2,952" in length.describe()
    assert resolved_for(agent, settings, 30).observe_episodes == PRACTICAL_OBSERVE_EPISODES


def test_auto_uses_m_when_the_run_is_long_enough(
        ferry: tuple[LearningEnvironment, Teacher]) -> None:
    """epsilon the whole value range and k = 4: A_2 = 16 ln(40) / 2 = 30 episodes; MBP
    preconditions and outcomes give no don't-knows (A_1 = 0)."""
    env, teacher = ferry
    agent = Agent(env, AgentSettings.preset("mbp"))
    settings = ProtocolSettings("observation", epsilon=10.0, observe_episodes="auto")
    length = observation_phase(agent, settings, 100)
    assert (length.a1, length.a2, length.episodes) == (0.0, 30, 30)
    assert not length.practical
    records = run(agent, teacher, settings, 60, np.random.default_rng(0))
    assert_trace_rule(records, resolved_for(agent, settings, 100), teacher.value())
    assert all(not r.trace for r in records if r.episode % 30)


def test_kwik_learners_state_their_dont_know_bounds(
        ferry: tuple[LearningEnvironment, Teacher]) -> None:
    env, _ = ferry
    agent = Agent(env, AgentSettings.preset("kwik"))
    parts = dict(observation_phase(agent, ProtocolSettings("observation").resolved(env.bounds),
                                   20).a1_parts)
    assert set(parts) == {"outcomes", "preconditions"}
    unknown = int((~agent.outcome_learner.predict(  # type: ignore[union-attr]
        np.arange(agent.outcome_learner.n_keys)).known).sum())  # type: ignore[union-attr]
    assert parts["outcomes"] == unknown * agent.samples > 0
    assert parts["preconditions"] > 0


@pytest.mark.parametrize("bad", ["automatic", "5"])
def test_observe_episodes_is_a_number_or_auto(bad: str) -> None:
    with pytest.raises(ProtocolError, match="'auto'"):
        ProtocolSettings("observation", observe_episodes=bad)
