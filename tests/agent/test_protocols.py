"""The interaction protocols: their settings, their trace rules, and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    PROTOCOLS,
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    give_trace,
    run,
    run_episode,
)
from strips_apprentice.errors import ProtocolError
from strips_apprentice.language import load_teacher

from .trace_rule import assert_trace_rule, traces


@pytest.fixture(scope="module")
def blocks(blocks_p4: tuple[LearningEnvironment, Teacher]
           ) -> tuple[LearningEnvironment, Teacher]:
    return blocks_p4


@pytest.fixture(scope="module")
def grid() -> tuple[LearningEnvironment, Teacher]:
    loaded = load("gridworld", "p4")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=16,
                              hidden=("probabilities",))
    return env, Teacher(env, load_teacher(None, loaded))


def grid_agent(env: LearningEnvironment) -> Agent:
    return Agent(env, AgentSettings.preset("kwik-mbp", granularity="tabular", samples=5))


# ---------------------------------------------------------------------- settings
@pytest.mark.parametrize("k", [1.0, 2.0, 3.0, 3.99])
def test_the_observation_protocol_needs_k_at_least_4(k: float) -> None:
    with pytest.raises(ProtocolError, match="k >= 4"):
        ProtocolSettings("observation", k=k)
    ProtocolSettings("observation", k=4.0)


def test_protocol_settings_are_checked() -> None:
    with pytest.raises(ProtocolError, match="k >= 2"):
        ProtocolSettings("value", k=1.5)
    for epsilon in (0.0, -1.0):
        with pytest.raises(ProtocolError, match="epsilon must be positive"):
            ProtocolSettings("value", epsilon=epsilon)
    with pytest.raises(ProtocolError, match="value, no-communication, observation, "
                                            "goal-probability, equivalence-query, autonomous"):
        ProtocolSettings("valu")
    with pytest.raises(ProtocolError, match="at least one episode"):
        ProtocolSettings("observation", k=4, observe_episodes=0)
    assert set(PROTOCOLS) == {"value", "no-communication", "observation", "goal-probability",
                              "equivalence-query", "autonomous"}
    assert ProtocolSettings("value", epsilon=2.0, k=4).threshold_margin == pytest.approx(1.5)


def test_every_protocol_but_autonomous_needs_a_teacher(
        blocks: tuple[LearningEnvironment, Teacher]) -> None:
    env, _ = blocks
    for protocol in ("value", "no-communication"):
        with pytest.raises(ProtocolError, match="needs a teacher"):
            run(Agent(env, AgentSettings()), None, ProtocolSettings(protocol), 1,
                np.random.default_rng(0))
    with pytest.raises(ProtocolError, match="needs a teacher"):
        run(Agent(env, AgentSettings()), None, ProtocolSettings("observation", k=4), 1,
            np.random.default_rng(0))


# ---------------------------------------------------------------------- the trace rules
@pytest.mark.parametrize("agent", ["mbp", "kwik-mbp"])
def test_observation_gives_traces_only_after_whole_phases(
        blocks: tuple[LearningEnvironment, Teacher], agent: str) -> None:
    env, teacher = blocks
    settings = ProtocolSettings("observation", epsilon=1.0, k=4, observe_episodes=3)
    for seed in range(3):
        records = run(Agent(env, AgentSettings.preset(agent)), teacher, settings, 24,
                      np.random.default_rng(seed))
        assert_trace_rule(records, settings, teacher.value())
        assert traces(records), "the pessimistic agent is shown the task"
        assert all(e % 3 == 0 for e in traces(records))
        assert traces(records)[0] == 3  # the teacher waits a whole phase first


def test_observation_lets_an_explorer_explore() -> None:
    # a KWIK-MBP agent on the 3 x 3 grid: the teacher may step in after the first phase, while
    # the agent explores; phases long enough to learn alone need no trace after that (80
    # episodes: with the tight trap, a don't-know only ties with a goal one step nearer, so the
    # agent explores less eagerly and 60-episode phases sometimes still hold exploration)
    loaded = load("gridworld", "p3")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=12,
                              hidden=("probabilities",))
    teacher = Teacher(env, load_teacher(None, loaded))
    settings = ProtocolSettings("observation", epsilon=1.0, k=4, observe_episodes=80)
    for seed in range(5):
        agent = Agent(env, AgentSettings.preset("kwik-mbp", granularity="tabular", samples=10))
        records = run(agent, teacher, settings, 240, np.random.default_rng(seed))
        assert_trace_rule(records, settings, teacher.value())
        assert traces(records) in ([], [80]), traces(records)


def test_autonomous_never_gives_a_trace(blocks: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = blocks
    settings = ProtocolSettings("autonomous")
    for agent in ("mbp", "kwik-mbp", "kwik"):
        for with_teacher in (None, teacher):
            records = run(Agent(env, AgentSettings.preset(agent)), with_teacher, settings, 5,
                          np.random.default_rng(0))
            assert_trace_rule(records, settings, None)
    # the pessimistic MBP agent alone never leaves s0's value: nothing works in its model
    alone = run(Agent(env, AgentSettings.preset("mbp")), None, settings, 3,
                np.random.default_rng(0))
    assert [r.expected_utility for r in alone] == [-100.0] * 3


@pytest.mark.slow  # over 10 s
def test_no_communication_traces_follow_the_returns(grid: tuple[LearningEnvironment, Teacher]
                                                    ) -> None:
    env, teacher = grid
    settings = ProtocolSettings("no-communication", epsilon=1.0)
    given = []
    for seed in range(20):
        records = run(grid_agent(env), teacher, settings, 25, np.random.default_rng(seed))
        assert_trace_rule(records, settings, teacher.value())
        given.append(len(traces(records)))
    assert min(given) > 0  # the exploring agent's returns fall short while it explores
    value = ProtocolSettings("value", epsilon=1.0)
    records = run(grid_agent(env), teacher, value, 25, np.random.default_rng(0))
    assert_trace_rule(records, value, teacher.value())
    assert not traces(records)  # told U_A, the teacher stands back


def test_the_value_protocol_rule_on_all_three_agents(blocks: tuple[LearningEnvironment,
                                                                   Teacher]) -> None:
    env, teacher = blocks
    for k, epsilon in ((2.0, 1.0), (4.0, 3.0), (8.0, 0.5)):
        settings = ProtocolSettings("value", epsilon=epsilon, k=k)
        for agent in ("mbp", "kwik-mbp", "kwik"):
            records = run(Agent(env, AgentSettings.preset(agent)), teacher, settings, 6,
                          np.random.default_rng(1))
            assert_trace_rule(records, settings, teacher.value())


# ---------------------------------------------------------------------- episodes and traces
def test_give_trace_feeds_every_step_to_the_agent(blocks: tuple[LearningEnvironment, Teacher]
                                                  ) -> None:
    env, teacher = blocks
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    steps = give_trace(teacher, agent, np.random.default_rng(0))
    assert 8 <= steps < env.horizon  # at least the 8 actions; the teacher reaches the goal
    assert agent.counts.steps == steps
    ret, n = run_episode(agent, np.random.default_rng(1))
    assert agent.counts.steps == steps + n
    assert -n - 1e-9 <= ret <= -n + 1e-9  # -1 per step, nothing else


def records_of(env: LearningEnvironment, teacher: Teacher, agent: str, protocol: str,
               seed: int) -> list[EpisodeRecord]:
    k = 4.0 if protocol == "observation" else 2.0
    settings = ProtocolSettings(protocol, k=k, observe_episodes=2)
    return run(Agent(env, AgentSettings.preset(agent)), teacher, settings, 6,
               np.random.default_rng(seed))


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_same_seed_same_records(blocks: tuple[LearningEnvironment, Teacher],
                                grid: tuple[LearningEnvironment, Teacher],
                                protocol: str) -> None:
    env, teacher = blocks
    for agent in ("mbp", "kwik-mbp", "kwik"):
        first = records_of(env, teacher, agent, protocol, 7)
        assert first == records_of(env, teacher, agent, protocol, 7)
    # and the seed matters: the grid's stochastic moves differ from seed to seed
    env, teacher = grid
    k = 4.0 if protocol == "observation" else 2.0
    settings = ProtocolSettings(protocol, k=k, observe_episodes=2)
    runs = {tuple(run(grid_agent(env), teacher, settings, 6, np.random.default_rng(seed)))
            for seed in range(4)}
    assert len(runs) > 1


def test_records_serialise_with_return_not_return_() -> None:
    record = EpisodeRecord(1, -3.0, -2.0, True, -4.0, 4, 0, 1, 0, 2, -2.5)
    data = record.as_json()
    assert data["return"] == -4.0 and "return_" not in data
    assert set(data) == {"episode", "expected_utility", "teacher_value", "trace", "return",
                         "steps", "dont_knows", "mistakes", "pessimistic", "replans",
                         "trace_threshold", "teacher_in_model", "undervalued", "agent_value",
                         "trace_steps", "goal_probability", "teacher_goal_probability",
                         "told"}
    assert not math.isnan(data["expected_utility"])  # type: ignore[arg-type]
