"""Helpers shared by the agent tests: one protocol run, checked as every run must be."""

from __future__ import annotations

import numpy as np

from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)

from .trace_rule import assert_trace_rule


def learn(env: LearningEnvironment, teacher: Teacher, agent: AgentSettings,
          settings: ProtocolSettings, episodes: int, seed: int, *,
          checked: ProtocolSettings | None = None, theorem_2: bool = True
          ) -> tuple[Agent, list[EpisodeRecord]]:
    """A new agent after ``episodes`` episodes of ``settings``' protocol with ``teacher``, drawn
    from ``seed``, and its episode records, which must follow the protocol's trace rule
    (:func:`~tests.agent.trace_rule.assert_trace_rule`). ``checked``: the settings the rule is
    checked against when ``settings`` leaves defaults for the run to resolve (the resolved
    ones); ``theorem_2=False`` skips the count of traces against pessimistic mistakes."""
    learner = Agent(env, agent)
    records = run(learner, teacher, settings, episodes, np.random.default_rng(seed))
    assert_trace_rule(records, checked or settings, teacher.value(), theorem_2)
    return learner, records
