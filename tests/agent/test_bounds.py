"""The optimistic bound of the trap (agent/bounds.py), the value-scale defaults, the warnings,
and the compact models the agents and teachers plan on (agent/compact.py).

The bound is checked where it matters, against exact optimal values: at every steps-to-go, no
state of the true model is worth more than the trap, nor less than the lower bound; and a
"don't know" in the mixed model is worth exactly the bound.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    TeacherSpec,
    give_trace,
    policy_value,
    run,
    settings_warnings,
)
from strips_apprentice.agent.bounds import (
    EPSILON_FRACTION,
    accuracy_warning,
    discounted_steps,
    trace_warning,
    value_bounds,
)
from strips_apprentice.agent.compact import compact_layout
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import ArrayMDP
from strips_apprentice.language import load_teacher
from strips_apprentice.planning import backward_induction, bellman_backup, evaluate_policy
from strips_apprentice.planning.solvers import state_max

FIXTURES = Path(__file__).parent.parent / "fixtures"
PDDLGYM = FIXTURES / "pddlgym"
TRIANGLE = FIXTURES / "ippc" / "ippc2008" / "triangle-tireworld" / "p01.pddl"
REWARDS = FIXTURES / "learning" / "rewards.pddl"
# files from the wild: a repeated initial atom, a requirement used but not declared (expected)
pytestmark = pytest.mark.filterwarnings("ignore::strips_apprentice.errors.LanguageWarning")


def environment(domain: str | Path, problem: str | Path | None, gamma: float = 1.0,
                horizon: float | None = None, **kw: object) -> LearningEnvironment:
    loaded = load(domain, problem)
    assert loaded.problem is not None
    h = horizon if horizon is not None else (loaded.problem.horizon or 100)
    return LearningEnvironment(loaded.domain, loaded.problem, gamma, h, **kw)  # type: ignore


# every kind of reward structure: step cost only, goal reward only, both with reward effects of
# both signs, discounted
CASES = {
    "blocksworld-step-cost": lambda: environment("blocksworld", "p3", horizon=30),
    "triangle-goal-100": lambda: environment(TRIANGLE, None, horizon=30),
    "river-goal-probability": lambda: environment(PDDLGYM / "river" / "domain.pddl",
                                                  PDDLGYM / "river" / "problem1.pddl"),
    "effects-both-signs": lambda: environment(REWARDS, None),
    "effects-discounted": lambda: environment(REWARDS, None, gamma=0.9),
}


def stage_values(mdp: ArrayMDP, horizon: int, gamma: float) -> list[np.ndarray]:
    """V*_t for t = 1..horizon (optimal with t steps to go)."""
    values, out = np.zeros(mdp.n_states), []
    for _ in range(horizon):
        values = state_max(mdp, bellman_backup(mdp, values, gamma))
        out.append(values)
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_trap_bounds_every_state_at_every_steps_to_go(case: str) -> None:
    env = CASES[case]()
    b = env.bounds
    mdp = env.true_mdp
    real = np.flatnonzero(~env.goal)  # the trap (index n_states) is no state of the true model
    worst = ArrayMDP(mdp.state_ptr, mdp.row_action, mdp.row_ptr, mdp.next_state,
                     mdp.probability, -mdp.reward, mdp.action_names)
    horizon = int(env.horizon)
    best, least = stage_values(mdp, horizon, env.gamma), stage_values(worst, horizon, env.gamma)
    for t in range(1, horizon + 1):
        assert best[t - 1][real].max() <= b.upper(t) + 1e-9, (t, best[t - 1][real].max())
        assert -least[t - 1][real].max() >= b.lower(t) - 1e-9, t
    assert b.v_max == b.upper(horizon) and b.v_min == b.lower(horizon)


def test_the_bound_of_each_reward_structure() -> None:
    # a step cost and no goal reward: one step, then the goal, at every steps-to-go
    b = value_bounds(step_reward=-1, goal_reward=0, effect_rewards=None, gamma=1, horizon=100)
    assert [b.upper(t) for t in (1, 2, 50, 100)] == [-1, -1, -1, -1]
    assert (b.trap_entry, b.trap_reward, b.v_min) == (-1, 0, -100)
    # goal probability: the goal reward once
    b = value_bounds(step_reward=0, goal_reward=1, effect_rewards=np.zeros((3, 2, 2)), gamma=1,
                     horizon=100)
    assert [b.upper(t) for t in (1, 100)] == [1, 1] and b.v_min == 0
    assert b.default_epsilon() == pytest.approx(0.1)
    # a reward effect of 2 at most per step, a step cost of 0.5, a goal reward of 4
    b = value_bounds(step_reward=-0.5, goal_reward=4, effect_rewards=np.array([[-3, 0, 2]]),
                     gamma=1, horizon=12)
    assert b.upper(12) == pytest.approx(12 * 1.5 + 4) and b.upper(1) == pytest.approx(5.5)
    assert b.v_min == pytest.approx(12 * -3.5)
    # discounted: S_t = (1 - gamma^t) / (1 - gamma)
    b = value_bounds(step_reward=1, goal_reward=0, effect_rewards=None, gamma=0.5,
                     horizon=math.inf)
    assert b.v_max == pytest.approx(2.0) and b.upper(3) == pytest.approx(1.75)
    assert discounted_steps(0.5, 3) == pytest.approx(1.75) and discounted_steps(1, 0) == 0
    # amounts hidden: the known range [lo, hi] of one transition's reward (R-max)
    b = value_bounds(step_reward=0, goal_reward=0, effect_rewards=None, gamma=1, horizon=10,
                     reward_range=(-2, 3))
    assert (b.v_max, b.v_min) == (30, -20)
    b = value_bounds(step_reward=0, goal_reward=0, effect_rewards=None, gamma=1, horizon=10,
                     reward_range=(-2, -1))
    assert (b.v_max, b.v_min) == (-1, -20)  # the goal may end the episode after one step
    with pytest.raises(ValueError, match="empty"):
        value_bounds(step_reward=0, goal_reward=0, effect_rewards=None, gamma=1, horizon=10,
                     reward_range=(1, 0))
    # nothing to earn or lose: epsilon falls back to 1
    b = value_bounds(step_reward=0, goal_reward=0, effect_rewards=None, gamma=1, horizon=10)
    assert b.value_range == 0 and b.default_epsilon() == 1.0


def test_a_dont_know_is_worth_the_bound_in_the_mixed_model() -> None:
    # KWIK says "don't know" everywhere at first: every state is worth the bound
    for make in (CASES["triangle-goal-100"], CASES["effects-both-signs"],
                 CASES["effects-discounted"]):
        env = make()
        agent = Agent(env, AgentSettings.preset("kwik"))
        agent.plan()
        assert agent.solution is not None
        real = np.flatnonzero(~env.goal)
        assert np.allclose(agent.solution.values[real], env.bounds.v_max)
        assert agent.expected_utility() == pytest.approx(env.bounds.v_max)
    # the R_max override: the paper's trap, R_max at every step
    env = environment(TRIANGLE, None, horizon=30, rmax=2.0)
    assert env.bounds.source == "rmax" and env.bounds.v_max == 60.0
    assert Agent(env, AgentSettings.preset("kwik")).expected_utility() == 60.0


def test_the_default_epsilon_is_a_tenth_of_the_value_range() -> None:
    blocks = environment("blocksworld", "p4")
    assert (blocks.bounds.v_min, blocks.bounds.v_max) == (-100, -1)
    settings = ProtocolSettings("value").resolved(blocks.bounds)
    assert settings.epsilon == pytest.approx(EPSILON_FRACTION * 99)
    assert ProtocolSettings("value", epsilon=0.5).resolved(blocks.bounds).epsilon == 0.5
    with pytest.raises(ProtocolError, match="resolve"):
        _ = ProtocolSettings("value").threshold_margin
    river = CASES["river-goal-probability"]()
    assert ProtocolSettings("value").resolved(river.bounds).epsilon == pytest.approx(0.1)
    # the run uses it: the threshold V_T - epsilon/2
    teacher = Teacher(river, load_teacher(None, load(PDDLGYM / "river" / "domain.pddl",
                                                     PDDLGYM / "river" / "problem1.pddl")))
    records = run(Agent(river, AgentSettings()), teacher, ProtocolSettings("value"), 2,
                  np.random.default_rng(0))
    assert records[0].trace_threshold == pytest.approx(0.65 - 0.05)


def test_warnings_name_settings_that_say_nothing() -> None:
    river = CASES["river-goal-probability"]()
    v_t = 0.65
    # epsilon 2 on values in [0, 1]: V_T - epsilon/2 < 0 <= U_A, the teacher never steps in
    message = trace_warning(v_t, ProtocolSettings("value", epsilon=2.0).threshold_margin,
                            river.bounds)
    assert message is not None and "can never step in" in message and "-0.35" in message
    assert trace_warning(v_t, 0.05, river.bounds) is None
    assert settings_warnings(river, ProtocolSettings("value"), AgentSettings(), v_t) == []
    assert settings_warnings(river, ProtocolSettings("autonomous", epsilon=9.0),
                             AgentSettings(), v_t) == []
    # epsilon_T 0.2 against an outcome of 0.04 (zenotravel's complete-flying): never a mistake
    zeno = np.array([[1 / 25, 0.0], [0.5, 0.5], [1.0, 0.0]])
    message = accuracy_warning(zeno, 0.2, ("(fly)", "(board)", "(debark)"))
    assert message is not None and "0.04" in message and "(fly)" in message
    assert accuracy_warning(zeno, 0.03) is None
    # the paper's blocks world: 0.8 / 0.2 at epsilon_T 0.2 is borderline, not below
    assert accuracy_warning(np.array([[0.8], [0.2]]), 0.2) is None
    # per (state, action, outcome): the action is named from the second-to-last axis
    per_state = np.zeros((2, 3, 2))
    per_state[1, 2] = [0.05, 0.0]
    message = accuracy_warning(per_state, 0.2, ("(a)", "(b)", "(c)"))
    assert message is not None and "(c)" in message
    assert accuracy_warning(np.ones((2, 1)), 0.5) is None  # nothing stochastic
    notes = settings_warnings(river, ProtocolSettings("value", epsilon=2.0),
                              AgentSettings(epsilon_t=0.3), v_t)
    assert len(notes) == 2 and "0.2 (an outcome of swim-island)" in notes[1]


def test_compact_models_plan_as_the_full_layout_does() -> None:
    """Bitwise the same values at every stage, and where waiting is not free, the same
    actions."""
    env = environment("blocksworld", "p4")
    loaded = load("blocksworld", "p4")
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    give_trace(Teacher(env, load_teacher(None, loaded)), agent, np.random.default_rng(2))
    for probability in (agent.mixed_probabilities(), env.true_probabilities()):
        full = env.layout.mdp(probability)
        compact = compact_layout(env.layout, probability)
        assert compact.mdp.n_rows < full.n_rows / 3
        a = backward_induction(full, 100, 1.0)
        b = backward_induction(compact.mdp, 100, 1.0)
        assert np.array_equal(a.values, b.values)
        assert a.stages is not None and b.stages is not None
        assert len(a.stages) == len(b.stages)
        for stage_a, stage_b in zip(a.stages, b.stages, strict=True):
            states = np.flatnonzero(stage_a >= 0)
            action_a = full.row_action[stage_a[states]]
            action_b = compact.mdp.row_action[stage_b[states]]
            rows_b = compact.layout_rows(stage_b[states])
            assert np.array_equal(rows_b, env.layout.row_of(states, action_b))
            assert np.array_equal(action_a, action_b)  # a step costs -1: the layout's order


def test_teacher_values_over_its_own_rows_equal_the_full_evaluation() -> None:
    env = environment("blocksworld", "p4")
    loaded = load("blocksworld", "p4")
    teacher = Teacher(env, load_teacher(None, loaded))
    optimal = Teacher(env, TeacherSpec("optimal", loaded.domain.name))
    stages = np.stack([optimal.stage(t) for t in range(1, 101)])
    full = evaluate_policy(env.true_mdp, stages, 1.0, 100)
    assert np.allclose(optimal.values(), full)
    # U_T, once per model: the same array gives the cached number, a new one a new number
    agent = Agent(env, AgentSettings.preset("mbp"))
    agent.plan()
    assert agent.mixed is not None
    first = teacher.value_in(agent.mixed)
    assert first == pytest.approx(float(teacher.values(agent.mixed)[0]))
    assert teacher.value_in(agent.mixed) == first
    assert teacher.value_in(env.true_probabilities()) == pytest.approx(teacher.value())


def test_policy_value_is_the_agents_plan_on_the_true_model() -> None:
    env = environment("blocksworld", "p4", hidden=())
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    assert policy_value(agent) == pytest.approx(agent.expected_utility())
    # the pessimistic MBP agent plans to wait: worth -100 in truth too
    env = environment("blocksworld", "p4")
    assert policy_value(Agent(env, AgentSettings.preset("mbp"))) == -100.0
    # an infinite horizon: the linear solve
    env = environment("gridworld", "p3", gamma=0.9, horizon=math.inf,
                      hidden=("probabilities",))
    agent = Agent(env, AgentSettings.preset("kwik-mbp", granularity="tabular"))
    assert policy_value(agent) < agent.expected_utility()  # optimism: U_A above V_A


def test_where_steps_are_free_the_teacher_acts_rather_than_waits() -> None:
    # the triangle tireworld: no step cost and a safe path, so waiting 90 steps and then
    # driving is worth as much as driving now; the teacher drives now (and reaches the goal)
    env = environment(TRIANGLE, None)
    teacher = Teacher(env, TeacherSpec("optimal", "triangle-tire"))
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    for seed in range(5):
        assert give_trace(teacher, agent, np.random.default_rng(seed)) <= 10
    # and so does the agent with the true model
    told = Agent(environment(TRIANGLE, None, hidden=()), AgentSettings.preset("kwik-mbp"))
    record = run(told, None, ProtocolSettings("autonomous"), 1, np.random.default_rng(0))[0]
    assert record.return_ == 100.0 and record.steps <= 10


@pytest.mark.parametrize("problem", ["blocksworld", "explodingblocks"])
def test_schema_literals_gathered_by_column_equal_the_row_gather(problem: str) -> None:
    env = (environment("blocksworld", "p4") if problem == "blocksworld" else
           environment(PDDLGYM / "explodingblocks" / "domain.pddl",
                       PDDLGYM / "explodingblocks" / "problem1.pddl"))
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    for name, rows in agent.schema_rows.items():
        fast = agent._schema_literals(name, env.layout.row_states)
        assert np.array_equal(fast, agent._literals(name, agent.row_state[rows],
                                                    agent.row_action[rows])), name


@pytest.mark.parametrize("hidden", [("preconditions", "probabilities"), ("probabilities",),
                                    ("preconditions",)])
def test_the_mixed_model_by_group_equals_the_one_by_row(hidden: tuple[str, ...]) -> None:
    loaded = load("blocksworld", "p4")
    env = environment("blocksworld", "p4", hidden=hidden)
    teacher = Teacher(env, load_teacher(None, loaded))
    for name in ("kwik-mbp", "mbp", "kwik"):
        agent = Agent(env, AgentSettings.preset(name))
        run(agent, teacher, ProtocolSettings("value"), 6, np.random.default_rng(1))
        grouped = agent.mixed_probabilities()
        agent._outcome_groups = None  # every row its own group: the formula row by row
        assert np.array_equal(grouped, agent.mixed_probabilities()), name
