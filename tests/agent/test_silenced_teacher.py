"""A teacher who is not silenced by the default epsilon (issue 17, item 2).

Where failed attempts are free, an agent whose MBP learners believe nothing applies plans to
wait and reports U_A(s0) = 0. With a low goal reward V_T is small beside the value range, the
range's 10% puts the trace threshold below 0, and that agent never gets its trace.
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
    resolve_protocol,
    run,
    settings_warnings,
)
from strips_apprentice.agent.bounds import EPSILON_FRACTION


def test_the_default_epsilon_leaves_the_threshold_above_waiting(
        lift_p5: tuple[LearningEnvironment, Teacher]) -> None:
    env, teacher = lift_p5
    v_t = teacher.value()
    assert env.waiting_value == 0.0
    wide = ProtocolSettings("value").resolved(env.bounds)
    assert wide.trace_threshold(v_t) <= env.waiting_value < v_t  # the range's 10% silences
    settings = resolve_protocol(ProtocolSettings("value"), env, v_t)
    assert settings.epsilon == pytest.approx(EPSILON_FRACTION * (v_t - env.waiting_value))
    threshold = settings.trace_threshold(v_t)
    assert threshold is not None and threshold > env.waiting_value
    assert "waiting" in settings.epsilon_origin(env.bounds)
    assert settings_warnings(env, ProtocolSettings("value"), AgentSettings(), v_t) == []
    # where epsilon is given and silences the teacher, a warning says so
    notes = settings_warnings(env, ProtocolSettings("value", epsilon=wide.tolerance),
                              AgentSettings(), v_t)
    assert len(notes) == 1 and "believes nothing applies" in notes[0]
    # where the range's 10% does not silence it, it stays the default
    assert resolve_protocol(ProtocolSettings("value"), env, 30.0).epsilon == wide.epsilon


@pytest.mark.parametrize("agent_name", ["mbp", "kwik-mbp"])
def test_an_agent_that_believes_nothing_applies_gets_a_trace(
        lift_p5: tuple[LearningEnvironment, Teacher], agent_name: str) -> None:
    env, teacher = lift_p5
    agent = Agent(env, AgentSettings.preset(agent_name))
    records = run(agent, teacher, ProtocolSettings("value"), 2, np.random.default_rng(0))
    assert records[0].expected_utility == env.waiting_value and records[0].trace
