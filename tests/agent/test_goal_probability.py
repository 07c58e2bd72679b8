"""A goal-probability domain with dead ends, learned near the teacher (issue 17, item 5).

The tireworld of ``tests/fixtures/learning/tireworld``: a flat tyre without a spare is a dead
end, the two spares lie far down the road, and the optimal teacher reaches the goal with
probability V_T(s0) = 0.233 within 100 steps. Its tyre change is stochastic, so KWIK-MBP must
learn that distribution too, and it can only be tried with a flat tyre and a spare in hand:
rare on any path.

Read as the paper's trap (a step into S_max, worth the goal reward at once), the unknown tyre
change makes the agent seek a flat tyre with a spare instead of the goal; it believes it is
above the teacher (U_A > V_T, no trace) while it reaches the goal almost never. Read as its best
outcome (the default), the agent heads for the goal and learns the change where it needs it.
Both keep Algorithm 1's trace rule (line 8) and Definition 5 in every trace (U_T < V_T -
epsilon/k: the model undervalues the teacher). Neither keeps the count of traces against the
pessimistic mistakes observed so far on every seed: a trace is a random path of the teacher, and
here most of them end in a dead end (a flat tyre, no spare) before they reach the part of the
model that is wrong, so they show no mistake (with the trap, seeds 0 and 3 fall short at
episodes 22-26).
"""

from __future__ import annotations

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
    policy_value,
    run,
)
from strips_apprentice.language import load_teacher
from strips_apprentice.solving import planning_settings

from .trace_rule import assert_trace_rule, traces

TIREWORLD = Path(__file__).parent.parent / "fixtures" / "learning" / "tireworld"
EPISODES, SEEDS = 40, range(5)


@pytest.fixture(scope="module")
def tireworld() -> tuple[LearningEnvironment, Teacher]:
    loaded = load(TIREWORLD / "domain.pddl", TIREWORLD / "p11.pddl")
    assert loaded.problem is not None
    gamma, horizon = planning_settings(loaded.problem)
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma, horizon)
    return env, Teacher(env, load_teacher(None, loaded))


def learned(tireworld: tuple[LearningEnvironment, Teacher], reading: str
            ) -> tuple[list[float], list[float], list[int]]:
    """Per seed: the final plan's value on the true model, and the returns of the second
    half; and the traces of each run."""
    env, teacher = tireworld
    settings = ProtocolSettings("value").resolved(env.bounds)
    values, returns, counts = [], [], []
    for seed in SEEDS:
        agent = Agent(env, AgentSettings.preset("kwik-mbp", unknown_outcomes=reading))
        records = run(agent, teacher, ProtocolSettings("value"), EPISODES,
                      np.random.default_rng(seed))
        assert_trace_rule(records, settings, teacher.value(), theorem_2=False)
        values.append(policy_value(agent))
        returns.extend(r.return_ for r in records[EPISODES // 2:])
        counts.append(len(traces(records)))
    return values, returns, counts


@pytest.mark.slow
def test_kwik_mbp_learns_a_goal_probability_domain_near_the_teacher(
        tireworld: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = tireworld
    v_t = teacher.value()
    epsilon = ProtocolSettings("value").resolved(env.bounds).tolerance
    assert v_t == pytest.approx(0.23328) and epsilon == pytest.approx(0.1)
    values, returns, counts = learned(tireworld, "best")
    # the final plan near V_T on 4 of 5 seeds; on seed 1 no trace of 3 came past the first
    # spare, so MBP still holds that a spare is loaded only with a flat tyre (V_A = 0.13)
    assert sum(v >= v_t - epsilon for v in values) >= 4, values
    assert np.mean(returns) >= v_t / 2, np.mean(returns)  # issue 17's target
    assert max(counts) <= 10, counts  # 9, 3, 8, 4, 1
    # the paper's trap on the same seeds: plans that seek the unknown tyre change
    values, returns, _ = learned(tireworld, "trap")
    assert sum(v < v_t - epsilon for v in values) >= 3, values
    assert np.mean(returns) < v_t / 2, np.mean(returns)
