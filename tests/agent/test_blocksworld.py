"""The paper's blocks-world experiment (section 4.2, Figure 2, left column): p4 with the shipped
teacher, who uses the unreliable twin of its action half of the time (V_T(s0) = -16 where the
optimum is -10), over 20 seeds.

- KWIK-MBP: one trace teaches it the preconditions; it explores the probabilities alone and then
  does better than its teacher.
- MBP: pessimistic about the probabilities too, it keeps asking for traces for many episodes.
- KWIK: optimistic everywhere, it never gets a trace and explores for tens of episodes before
  its returns reach the teacher's.
"""

from __future__ import annotations

import numpy as np
import pytest

from strips_apprentice import solve_problem
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
)

from .conftest import learn
from .trace_rule import traces

SEEDS = range(20)
VALUE = ProtocolSettings("value", epsilon=1.0, k=2)


@pytest.fixture(scope="module")
def world(blocks_p4: tuple[LearningEnvironment, Teacher]
          ) -> tuple[LearningEnvironment, Teacher]:
    return blocks_p4


def first_near_teacher(records: list[EpisodeRecord], v_t: float) -> int | None:
    return next((r.episode for r in records if r.return_ >= v_t - VALUE.epsilon), None)


@pytest.fixture(scope="module")
def kwik_mbp(world: tuple[LearningEnvironment, Teacher]
             ) -> list[tuple[Agent, list[EpisodeRecord]]]:
    return [learn(*world, AgentSettings.preset("kwik-mbp"), VALUE, 30, seed) for seed in SEEDS]


def test_the_teacher_and_the_optimum(world: tuple[LearningEnvironment, Teacher]) -> None:
    _, teacher = world
    assert teacher.value() == pytest.approx(-16.0)
    # optimal: 8 reliable actions at 1/0.8 attempts each
    assert solve_problem("blocksworld", "p4").value == pytest.approx(-10.0)


def test_kwik_mbp_gets_one_trace_in_most_seeds(kwik_mbp: list[tuple[Agent, list[
        EpisodeRecord]]]) -> None:
    counts = [len(traces(records)) for _, records in kwik_mbp]
    assert all(traces(records)[:1] == [1] for _, records in kwik_mbp)  # the first episode
    assert sum(c == 1 for c in counts) >= 15, counts  # the paper: 28 of 30 trials
    assert max(counts) <= 3, counts


def test_kwik_mbp_learns_the_probabilities_alone(world: tuple[LearningEnvironment, Teacher],
                                                 kwik_mbp: list[tuple[Agent, list[
                                                     EpisodeRecord]]]) -> None:
    env, teacher = world
    last: list[float] = []
    for agent, records in kwik_mbp:
        learned = agent.learned_probabilities()
        for schema in ("pickup", "putdown"):
            estimate = learned[schema]
            assert estimate is not None, schema  # m samples, most from its own steps
            assert abs(estimate[0] - 0.8) <= 0.2 + 1e-9
        assert agent.counts.steps > 10 * 16  # far more of its own steps than one trace
        last.extend(r.return_ for r in records[-10:])
    # it ends better than its noisy teacher, close to the optimum
    assert np.mean(last) > teacher.value() + 3
    assert np.mean(last) > -10.0 - 2


def test_mbp_keeps_getting_traces(world: tuple[LearningEnvironment, Teacher],
                                  kwik_mbp: list[tuple[Agent, list[EpisodeRecord]]]) -> None:
    _, teacher = world
    mbp_counts, mbp_first = [], []
    for seed in SEEDS:
        _, records = learn(*world, AgentSettings.preset("mbp"), VALUE, 30, seed)
        episodes = traces(records)
        # from the first episode, and in nearly every episode until it settles
        assert episodes[0] == 1 and len(episodes) >= 0.8 * episodes[-1], episodes
        mbp_counts.append(len(episodes))
        mbp_first.append(first_near_teacher(records, teacher.value()))
    kwik_mbp_counts = [len(traces(records)) for _, records in kwik_mbp]
    assert min(mbp_counts) >= 10, mbp_counts  # "several episodes" (measured: 13 to 17)
    assert np.mean(mbp_counts) > 5 * np.mean(kwik_mbp_counts)
    # until then it cannot even reach the goal in its own episodes: its model says nothing works
    assert all(f is not None and f > 10 for f in mbp_first)


@pytest.mark.slow
def test_kwik_explores_far_longer_without_any_trace(
        world: tuple[LearningEnvironment, Teacher],
        kwik_mbp: list[tuple[Agent, list[EpisodeRecord]]]) -> None:
    _, teacher = world
    v_t = teacher.value()
    kwik_first = []
    for seed in SEEDS:
        _, records = learn(*world, AgentSettings.preset("kwik"), VALUE, 100, seed)
        assert not traces(records)
        assert records[-1].pessimistic == 0  # KWIK's "don't know" is never pessimistic
        first = first_near_teacher(records, v_t)
        assert first is not None, seed
        assert np.mean([r.return_ for r in records[-10:]]) >= v_t  # it does get there
        kwik_first.append(first)
    kwik_mbp_first = [first_near_teacher(records, v_t) for _, records in kwik_mbp]
    assert all(f is not None for f in kwik_mbp_first)
    # measured: KWIK first reaches V_T - epsilon around episode 64, KWIK-MBP around episode 3
    assert min(kwik_first) > 30
    assert np.median(kwik_first) > 10 * np.median(kwik_mbp_first)  # type: ignore[arg-type]


@pytest.mark.slow
def test_kwik_keeps_running_after_it_has_learned(world: tuple[LearningEnvironment,
                                                              Teacher]) -> None:
    learn(*world, AgentSettings.preset("kwik"), VALUE, 250, 1)
