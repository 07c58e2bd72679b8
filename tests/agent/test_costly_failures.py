"""Observations matched on everything observed (issue 17, item 1).

In the IPPC form a move pays its cost through a reward effect beside its ``probabilistic``
part, so a failed move changes nothing but the reward. Matched on the next state alone, such a
failure looks like the virtual "nothing happens" branch as much as like the told failure, was
dropped as ambiguous, and every such probability was learned as 1.0. The lift fixture
(tests/fixtures/learning/lift) has a rushed twin of each move that succeeds with 0.3.
"""

from __future__ import annotations

import numpy as np
import pytest

from strips_apprentice.agent import AGENTS, Agent, AgentSettings, LearningEnvironment
from strips_apprentice.language import Loaded

AGENT_GRANULARITIES = [(agent, granularity) for agent in AGENTS
                       for granularity in ("schema", "tabular", "factored")
                       if AGENTS[agent].get("granularity", granularity) == granularity]


def lift_env(loaded: Loaded, factored: bool = False,
             hidden: tuple[str, ...] = ("preconditions", "probabilities")
             ) -> LearningEnvironment:
    assert loaded.problem is not None
    return LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=30,
                               hidden=hidden, factored=factored)


def success_probability(agent: Agent, state: int, action: int, success: int) -> float:
    """The agent's predicted probability that ``action`` in ``state`` leads to ``success``."""
    row = agent.env.row(state, action)
    probs, unknown = agent.slot_probabilities(np.array([row]))
    assert not unknown[0], "the learner has m samples: it must predict"
    return float(probs[0][agent.env.successor[row] == success].sum())


@pytest.mark.parametrize("agent_name, granularity", AGENT_GRANULARITIES,
                         ids=[f"{a}-{g}" for a, g in AGENT_GRANULARITIES])
def test_a_rushed_twin_is_learned_at_its_probability(lift_loaded: Loaded, agent_name: str,
                                                     granularity: str) -> None:
    env = lift_env(lift_loaded, factored=granularity == "factored")
    agent = Agent(env, AgentSettings.preset(agent_name, granularity=granularity))
    names = [a.name for a in env.task.actions]
    s0, rng = env.initial_state, np.random.default_rng(7)
    for name, truth in (("(up-rushed f1 f2)", 0.3), ("(up f1 f2)", 0.8)):
        action = names.index(name)
        pair = env.pair(s0, action)
        success = int(pair.successor[pair.probability > 0][0])
        assert success != s0 and env.applies(s0, action)
        for _ in range(2 * agent.samples):  # a teacher's attempts, all from s0
            reward, nxt = env.step(s0, action, rng)
            agent.observe(s0, action, nxt, reward)
        learned = success_probability(agent, s0, action, success)
        assert abs(learned - truth) <= agent.settings.epsilon_t, (name, learned)
    assert agent.counts.ambiguous_outcomes == 0


def test_a_failed_move_that_pays_its_cost_proves_the_precondition(lift_loaded: Loaded) -> None:
    env = lift_env(lift_loaded)
    names = [a.name for a in env.task.actions]
    s0, up = env.initial_state, names.index("(up-rushed f1 f2)")
    assert env.shows_applied(s0, up, s0, -1.0) and not env.shows_applied(s0, up, s0, 0.0)
    consistent = env.consistent_outcomes(s0, up, s0, -1.0)
    assert consistent.sum() == 1 and not env.pair(s0, up).slot_virtual[consistent].any()
    # a failed attempt (free) is explained by no outcome of an applicable move
    assert not env.consistent_outcomes(s0, up, s0, 0.0).any()
    agent = Agent(env, AgentSettings.preset("mbp"))
    row = env.row(s0, up)
    assert agent.pre_known[row] and not agent.pre_holds[row]  # MBP: nothing applies yet
    agent.observe(s0, up, s0, -1.0)  # the move failed, but its cost was paid
    assert agent.pre_holds[row]


def test_with_the_amounts_hidden_the_virtual_branch_still_explains_nothing(
        lift_loaded: Loaded) -> None:
    env = lift_env(lift_loaded, hidden=("preconditions", "probabilities", "rewards"))
    names = [a.name for a in env.task.actions]
    s0, up = env.initial_state, names.index("(up f1 f2)")
    assert not env.shows_applied(s0, up, s0, -1.0)  # the agent does not know the amounts
    consistent = env.consistent_outcomes(s0, up, s0, -1.0)
    assert consistent.sum() == 1 and not env.pair(s0, up).slot_virtual[consistent].any()


def test_outcomes_that_look_alike_are_counted_as_ambiguous(twins_env: LearningEnvironment
                                                           ) -> None:
    env = twins_env
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    flip = [a.name for a in env.task.actions].index("(flip)")
    rng = np.random.default_rng(0)
    for _ in range(20):
        reward, nxt = env.step(env.initial_state, flip, rng)
        agent.observe(env.initial_state, flip, nxt, reward)
    assert agent.counts.ambiguous_outcomes == 20
    assert agent.outcome_learner is not None and agent.outcome_learner.counts.sum() == 0
