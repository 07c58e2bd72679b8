"""The paper's pattern on two domains of the IPPC form (issue 17, item 6), over 20 seeds with
the default settings: KWIK gets no trace, MBP several, KWIK-MBP about one and ends on a plan
within epsilon of V* (or above V_T).

- the gripper (tests/fixtures/learning/gripper): every action pays its cost through a reward
  effect beside its ``probabilistic`` part (a failed pick changes nothing but the reward);
- the lift on 5 floors (tests/fixtures/learning/lift/p5.pddl): failed attempts are free and the
  goal reward is low beside the value range (the default epsilon must not silence the teacher).
"""

from __future__ import annotations

import numpy as np
import pytest

from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    policy_value,
    resolve_protocol,
    run,
)
from strips_apprentice.planning import backward_induction

SEEDS = 20
EPISODES = 20


def pattern(world: tuple[LearningEnvironment, Teacher], agent_name: str
            ) -> tuple[list[int], list[float], float, float, float]:
    """Per seed the traces and the value of the last plan on the true model; V*, V_T, epsilon."""
    env, teacher = world
    v_t = teacher.value()
    epsilon = resolve_protocol(ProtocolSettings("value"), env, v_t).tolerance
    v_star = float(backward_induction(env.true_mdp, int(env.horizon), env.gamma).values[
        env.initial_state])
    traces, final = [], []
    for seed in range(SEEDS):
        agent = Agent(env, AgentSettings.preset(agent_name))
        records = run(agent, teacher, ProtocolSettings("value"), EPISODES,
                      np.random.default_rng(seed))
        traces.append(sum(r.trace for r in records))
        final.append(policy_value(agent))
    return traces, final, v_star, v_t, epsilon


WORLDS = ["gripper_p2", "lift_p5"]


@pytest.mark.slow
@pytest.mark.parametrize("world", WORLDS)
def test_kwik_gets_no_trace(world: str, request: pytest.FixtureRequest) -> None:
    traces, *_ = pattern(request.getfixturevalue(world), "kwik")
    assert sum(traces) == 0


@pytest.mark.slow
@pytest.mark.parametrize("world", WORLDS)
def test_mbp_gets_several_traces(world: str, request: pytest.FixtureRequest) -> None:
    traces, final, v_star, v_t, epsilon = pattern(request.getfixturevalue(world), "mbp")
    assert np.mean(traces) >= 2 and min(traces) >= 1


@pytest.mark.slow
@pytest.mark.parametrize("world", WORLDS)
def test_kwik_mbp_gets_about_one_trace_and_ends_near_the_best(
        world: str, request: pytest.FixtureRequest) -> None:
    traces, final, v_star, v_t, epsilon = pattern(request.getfixturevalue(world), "kwik-mbp")
    assert np.median(traces) == 1 and np.mean(traces) <= 1.5
    good = [v >= v_star - epsilon or v >= v_t for v in final]
    assert sum(good) >= 0.9 * SEEDS, (final, v_star, v_t, epsilon)
