"""The learning environment and the mixed model of section 3.2: "don't know" becomes the R_max
trap, a possible mistake is trusted, nothing hidden means the true model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from strips_apprentice import solve_problem
from strips_apprentice.agent import (
    AGENTS,
    DEFAULT_HIDDEN,
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    give_trace,
    run,
)
from strips_apprentice.errors import ProtocolError
from strips_apprentice.language import Loaded, load_teacher


@pytest.fixture(scope="module")
def loaded(blocks_p4_loaded: Loaded) -> Loaded:
    return blocks_p4_loaded


JOINT = [n for n, s in AGENTS.items() if s.get("granularity") != "factored"]


def environment(loaded: Loaded, hidden: tuple[str, ...] = DEFAULT_HIDDEN, horizon: float = 100,
                rmax: float | None = None) -> LearningEnvironment:
    assert loaded.problem is not None
    return LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=horizon,
                               hidden=hidden, rmax=rmax)


def test_environment_settings_are_checked(loaded: Loaded) -> None:
    with pytest.raises(ProtocolError, match="cannot hide"):
        environment(loaded, hidden=("costs",))
    with pytest.raises(ProtocolError, match="finite horizon or a discount"):
        environment(loaded, horizon=math.inf)
    env = environment(loaded, hidden=("probabilities", "preconditions"))
    assert env.hidden == ("preconditions", "probabilities")


def test_the_simulator_follows_the_true_model(loaded: Loaded) -> None:
    env = environment(loaded)
    rng = np.random.default_rng(0)
    s0 = env.initial_state
    names = [a.name for a in env.task.actions]
    inapplicable = names.index("(pickup b2 table)")  # b3 is on b2
    assert not env.applies(s0, inapplicable)
    assert env.step(s0, inapplicable, rng) == (-1.0, s0)  # nothing happens, the step costs
    pickup = names.index("(pickup b1 b4)")
    outcomes = [env.step(s0, pickup, rng)[1] for _ in range(4000)]
    assert abs(np.mean([s != s0 for s in outcomes]) - 0.8) < 4 * math.sqrt(0.16 / 4000)
    prob = env.true_probabilities()
    assert np.allclose(prob.sum(axis=1), 1.0) and prob.min() >= 0


def test_initial_expected_utilities(loaded: Loaded) -> None:
    env = environment(loaded)
    # KWIK: every action is "don't know", a step into the trap worth the optimistic bound: no
    # goal reward and -1 a step, so no state is worth more than -1 (one step, then the goal)
    assert env.bounds.v_max == -1.0
    assert Agent(env, AgentSettings.preset("kwik")).expected_utility() == -1.0
    # MBP preconditions start false everywhere: the agent can only wait, -1 a step
    assert Agent(env, AgentSettings.preset("mbp")).expected_utility() == -100.0
    assert Agent(env, AgentSettings.preset("kwik-mbp")).expected_utility() == -100.0
    rich = environment(loaded, rmax=2.0)
    assert Agent(rich, AgentSettings.preset("kwik")).expected_utility() == 200.0
    for name in JOINT:
        prob = Agent(env, AgentSettings.preset(name)).mixed_probabilities()
        assert np.allclose(prob.sum(axis=1), 1.0) and prob.min() >= 0


def test_nothing_hidden_is_the_true_model(loaded: Loaded) -> None:
    env = environment(loaded, hidden=())
    optimum = solve_problem("blocksworld", "p4").value
    for name in JOINT:
        agent = Agent(env, AgentSettings.preset(name))
        assert agent.expected_utility() == pytest.approx(optimum)
        assert np.allclose(agent.mixed_probabilities(), env.true_probabilities())


@pytest.mark.parametrize(("reading", "utility"), [("trap", -1.0), ("best", -8.0)])
def test_one_trace_makes_kwik_mbp_optimistic_about_probabilities(
        loaded: Loaded, reading: str, utility: float) -> None:
    env = environment(loaded)
    teacher = Teacher(env, load_teacher(None, loaded))
    agent = Agent(env, AgentSettings.preset("kwik-mbp", unknown_outcomes=reading))
    give_trace(teacher, agent, np.random.default_rng(0))
    # the preconditions the trace showed are trusted; the probabilities are unknown. The
    # paper's trap (worth -1: one step, then the goal) is entered by the first action; read
    # as their best outcomes (the default), the unknown actions all succeed: the shortest plan,
    # b1 to the table, b3 onto b4, b2 onto b3, b1 onto b2, is 8 steps
    assert agent.expected_utility() == utility
    assert agent.counts.precondition.pessimistic > 0  # MBP's "false" where the teacher acted
    assert agent.counts.outcome.dont_knows > 0 and agent.counts.outcome.pessimistic == 0
    records = run(agent, teacher, ProtocolSettings("value"), 1, np.random.default_rng(1))
    assert not records[0].trace  # U_A >= V_T - epsilon/2
    assert records[0].teacher_in_model is not None
    assert records[0].teacher_in_model <= utility  # U_T <= U_A, the teacher read the same way


def test_agent_settings_are_checked() -> None:
    for field, value in (("preconditions", "perceptron"), ("outcomes", "bayes"),
                         ("rewards", "gp"), ("granularity", "lifted")):
        with pytest.raises(ProtocolError, match="unknown"):
            AgentSettings(**{field: value})  # type: ignore[arg-type]
    with pytest.raises(ProtocolError, match="unknown agent"):
        AgentSettings.preset("kwk")
    assert AgentSettings.preset("kwik", samples=3).samples == 3
    presets = {n: AgentSettings.preset(n) for n in AGENTS}
    assert {n: (s.preconditions, s.outcomes, s.rewards, s.granularity)
            for n, s in presets.items()} == {
        "kwik": ("kwik", "kwik", "kwik", "schema"), "mbp": ("mbp", "mbp", "mbp", "schema"),
        "kwik-mbp": ("mbp", "kwik", "kwik", "schema"),
        "kwik-mbp-dbn": ("mbp", "mbp", "kwik", "factored")}
    with pytest.raises(ProtocolError, match="unknown agent setting"):
        AgentSettings.preset("kwik", sample=3)


def test_theory_settings_follow_section_3_2() -> None:
    t = AgentSettings.theory(epsilon=1.0, delta=0.05, gamma=0.9, k=2, v_max=10.0, n_outcomes=2)
    assert t["epsilon_r"] == pytest.approx(1.0 * 0.1 / 32)
    assert t["epsilon_t"] == pytest.approx(1.0 * 0.01 / (32 * 0.9 * 10.0))
    e = t["epsilon_t"]
    assert t["samples"] == math.ceil(math.log(4 / 0.05) / (2 * e**2))
    with pytest.raises(ProtocolError):
        AgentSettings.theory(1.0, 0.05, 1.0, 2, 10.0, 2)
