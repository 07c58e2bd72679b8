"""The combination lock of section 2.2: a teacher shows the combination in one trace, while an
autonomous (KWIK) agent must try the lock in exponentially many settings of the bits.

Locks are drawn by ``generators.combination_lock`` with seeds 0..19: the combination, and so the
steps KWIK needs, differs from lock to lock; the claims are over all twenty.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    EpisodeRecord,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)
from strips_apprentice.generators import combination_lock
from strips_apprentice.language import load_teacher
from strips_apprentice.resources import shipped_domains

from .trace_rule import assert_trace_rule, traces

LOCKS = range(20)
VALUE = ProtocolSettings("value", epsilon=1.0, k=2)
TEACHER = shipped_domains()["combination-lock"] / "optimal.teacher"


def lock_environment(directory: Path, bits: int, seed: int) -> tuple[LearningEnvironment,
                                                                      Teacher]:
    path = directory / f"lock-{bits}-{seed}.pddl"
    path.write_text(combination_lock(bits, np.random.default_rng(seed)))
    loaded = load(path)
    assert loaded.problem is not None and loaded.problem.horizon == 3 * bits
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0,
                              horizon=loaded.problem.horizon)
    return env, Teacher(env, load_teacher(TEACHER, loaded))


@pytest.mark.parametrize("agent", ["mbp", "kwik-mbp"])
def test_one_trace_then_the_lock_opens_in_every_episode(agent: str, tmp_path: Path) -> None:
    for seed in LOCKS:
        env, teacher = lock_environment(tmp_path, 8, seed)
        learner = Agent(env, AgentSettings.preset(agent))
        records = run(learner, teacher, VALUE, episodes=8, rng=np.random.default_rng(seed))
        assert_trace_rule(records, VALUE, teacher.value())
        assert traces(records) == [1], seed
        # the teacher's optimal return: set the combination's bits, then open, at -1 a step
        assert teacher.value() < -1
        assert all(r.return_ == teacher.value() for r in records), seed
        assert all(r.steps < env.horizon for r in records)  # the goal ended every episode
        assert records[-1].expected_utility == teacher.value()  # and the agent knows its value


def test_the_shipped_lock_and_teacher(tmp_path: Path) -> None:
    loaded = load("combination-lock", "p8")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=24)
    teacher = Teacher(env, load_teacher(None, loaded))
    assert teacher.value() == -6.0  # five bits to set, then open
    for agent in ("mbp", "kwik-mbp"):
        records = run(Agent(env, AgentSettings.preset(agent)), teacher, VALUE, episodes=6,
                      rng=np.random.default_rng(0))
        assert_trace_rule(records, VALUE, teacher.value())
        assert traces(records) == [1]
        assert [r.return_ for r in records] == [-6.0] * 6


def kwik_steps_to_open(env: LearningEnvironment, teacher: Teacher, seed: int,
                       max_episodes: int = 100) -> tuple[int, list[EpisodeRecord]]:
    """The agent's steps (all exploration: it gets no trace) up to the first time it opens the
    lock, and the records of the episodes until then."""
    agent = Agent(env, AgentSettings.preset("kwik", min_effect_probability=1.0))
    opened: list[int] = []
    observe = agent.observe

    def watch(state: int, action: int, next_state: int, reward: float = 0.0) -> None:
        observe(state, action, next_state, reward)
        if env.goal[next_state] and not opened:
            opened.append(agent.counts.steps)

    agent.observe = watch  # type: ignore[method-assign]
    rng = np.random.default_rng(seed)
    records: list[EpisodeRecord] = []
    while not opened and len(records) < max_episodes:  # one episode of the protocol at a time
        (record,) = run(agent, teacher, VALUE, episodes=1, rng=rng)
        records.append(replace(record, episode=len(records) + 1))
    assert opened, f"KWIK did not open the lock in {max_episodes} episodes"
    return opened[0], records


@pytest.fixture(scope="module")
def kwik_exploration(tmp_path_factory: pytest.TempPathFactory) -> dict[int, list[int]]:
    directory = tmp_path_factory.mktemp("locks")
    steps: dict[int, list[int]] = {}
    for bits in (4, 6, 8):
        steps[bits] = []
        for seed in LOCKS:
            env, teacher = lock_environment(directory, bits, seed)
            n, records = kwik_steps_to_open(env, teacher, seed)
            assert_trace_rule(records, VALUE, teacher.value())
            assert not traces(records)  # KWIK is optimistic: its U_A never falls below V_T
            assert all(r.expected_utility >= teacher.value() for r in records)
            assert n >= bits + 1  # at least the teacher's path
            steps[bits].append(n)
    return steps


@pytest.mark.slow
def test_kwik_exploration_grows_exponentially_with_the_bits(
        kwik_exploration: dict[int, list[int]]) -> None:
    mean = {bits: float(np.mean(s)) for bits, s in kwik_exploration.items()}
    # linear growth would give 6/4 = 1.5 and 8/6 = 1.33; 2^n gives 4 for two more bits
    # (measured over the twenty locks: 37.3, 81.1 and 213.5 steps)
    assert mean[6] / mean[4] > 1.9
    assert mean[8] / mean[6] > 1.9
    assert mean[8] / mean[4] > 4.0  # linear: 2
    median = {bits: float(np.median(s)) for bits, s in kwik_exploration.items()}
    assert median[6] / median[4] > 1.9 and median[8] / median[6] > 1.9
    # the teacher needs at most bits + 1 steps; KWIK needs an order of magnitude more at 8 bits
    assert mean[8] > 10 * 9
