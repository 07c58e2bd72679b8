"""What every protocol run must satisfy, checked on its episode records.

- ``value`` (Algorithm 1, lines 7-10): a trace in exactly the episodes where the agent's
  expected utility U_A(s0) fell below V_T(s0) - ((k-1)/k) epsilon. Theorem 2: only pessimistic
  mistakes cause traces. Checked two ways: the teacher's policy, evaluated exactly in the
  agent's model, is worth U_T <= U_A (U_A is optimal there), so every trace episode has
  U_T < V_T - epsilon/k, a pessimistic mistake by Definition 5; and at every episode the
  traces so far are at most the pessimistic mistakes the learners counted so far (P <= M).
- ``no-communication`` (Example 1): a trace after exactly the episodes whose return fell short of
  V_T(s0) - epsilon.
- ``observation`` (section 5): traces only at the end of a phase of ``observe_episodes``
  episodes, exactly when the phase's mean return is below V_T(s0) - ((k-1)/k) epsilon.
- ``goal-probability``: P_A and P_T are probabilities, the threshold is P_T - ((k-1)/k)
  epsilon_G, and a trace comes in exactly the episodes where P_A fell below it.
- ``equivalence-query``: a trace in exactly the episodes where U_T < V_T - epsilon/k
  (Definition 5) and V_A < V_T - epsilon; so every trace shows a pessimistic mistake, and
  Theorem 2's count holds as for ``value``. The teacher reads the whole model (``told``).
- ``autonomous``: no teacher, no trace.
"""

from __future__ import annotations

import numpy as np
import pytest

from strips_apprentice.agent import EpisodeRecord, ProtocolSettings


def assert_trace_rule(records: list[EpisodeRecord], settings: ProtocolSettings,
                      teacher_value: float | None, theorem_2: bool = True) -> None:
    """``theorem_2=False`` skips the count of traces against pessimistic mistakes, for the runs
    where a test shows separately that it fails."""
    assert [r.episode for r in records] == list(range(1, len(records) + 1))
    for before, after in zip(records, records[1:], strict=False):  # the counts only grow
        assert after.dont_knows >= before.dont_knows
        assert after.mistakes >= before.mistakes
        assert after.pessimistic >= before.pessimistic
        assert after.replans >= before.replans
    for r in records:
        assert r.pessimistic <= r.mistakes  # P <= M
        assert r.steps >= 0
    if settings.protocol == "autonomous":
        assert not any(r.trace for r in records)
        assert all(r.teacher_value is None and r.trace_threshold is None for r in records)
        return
    assert teacher_value is not None
    assert all(r.teacher_value == teacher_value for r in records)
    margin = (settings.k - 1) / settings.k * settings.epsilon
    if settings.protocol == "value":
        for r in records:
            assert r.trace_threshold == pytest.approx(teacher_value - margin)
            assert r.trace == (r.expected_utility < teacher_value - margin), r
            assert r.teacher_in_model is not None
            assert r.teacher_in_model <= r.expected_utility + 1e-9, r  # U_T <= U_A
            if r.trace:
                assert r.undervalued, r  # Definition 5: pi_T undervalued by more than eps/k
        if theorem_2:
            assert_traces_within_pessimistic_mistakes(records)
    elif settings.protocol == "no-communication":
        for r in records:
            assert r.trace_threshold == pytest.approx(teacher_value - settings.epsilon)
            assert r.trace == (r.return_ < teacher_value - settings.epsilon), r
    elif settings.protocol == "observation":
        phase = settings.observe_episodes
        for r in records:
            if r.episode % phase:
                assert not r.trace, r
            else:
                mean = np.mean([q.return_ for q in records[r.episode - phase: r.episode]])
                assert r.trace == (mean < teacher_value - margin), r
    elif settings.protocol == "goal-probability":
        goal_epsilon = settings.goal_epsilon if settings.goal_epsilon is not None else 0.1
        for r in records:
            assert r.goal_probability is not None and r.teacher_goal_probability is not None
            assert -1e-9 <= r.goal_probability <= 1 + 1e-9, r
            assert -1e-9 <= r.teacher_goal_probability <= 1 + 1e-9, r
            threshold = r.teacher_goal_probability - (settings.k - 1) / settings.k * goal_epsilon
            assert r.trace_threshold == pytest.approx(threshold)
            assert r.trace == (r.goal_probability < r.trace_threshold), r
            assert r.told == 1
    elif settings.protocol == "equivalence-query":
        for r in records:
            assert r.teacher_in_model is not None and r.agent_value is not None, r
            assert r.teacher_in_model <= r.expected_utility + 1e-9, r  # U_T <= U_A
            wanted = (r.teacher_in_model < teacher_value - settings.epsilon / settings.k
                      and r.agent_value < teacher_value - settings.epsilon)
            assert r.trace == wanted, r
            assert r.undervalued == (r.teacher_in_model
                                     < teacher_value - settings.epsilon / settings.k)
            assert r.told > 1  # the whole model, not one number
        if theorem_2:
            assert_traces_within_pessimistic_mistakes(records)
    else:  # pragma: no cover - a protocol this helper does not know
        raise AssertionError(f"unknown protocol {settings.protocol}")


def assert_traces_within_pessimistic_mistakes(records: list[EpisodeRecord]) -> None:
    """Theorem 2: at every episode, the traces so far are at most the pessimistic mistakes."""
    traces = np.cumsum([r.trace for r in records])
    pessimistic = np.array([r.pessimistic for r in records])
    assert np.all(traces <= pessimistic), (traces.tolist(), pessimistic.tolist())


def traces(records: list[EpisodeRecord]) -> list[int]:
    """The episodes that had a trace."""
    return [r.episode for r in records if r.trace]
