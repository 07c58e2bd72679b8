"""The paper's Wumpus experiment (section 4.2, Figure 2, right column), over 20 seeds.

The probabilities and the reward amounts are hidden; the agents are given the DBN structure (the
effect parts, ``granularity="factored"``) and learn the conditional probability tables and the
reward weights. The teacher, ``optimal-hunting``, hunts well but never picks berries.

- KWIK-MBP (``kwik-mbp-dbn``: MBP factored transitions trusting a CPT row after a few samples,
  KWIK linear-regression rewards) explores the rewards, believes at first that berries are all it
  can get, asks for a few traces, then hunts and picks berries: better than its teacher.
- MBP (MBP transitions, least-squares rewards) learns to hunt from the traces but its rewards
  never separate the berry from the wumpus penalty, so it rarely picks berries.
- KWIK (KWIK transitions with the Hoeffding m, KWIK rewards) never gets a trace and explores the
  CPT rows for the whole run.

These are the paper's agents: an unknown outcome distribution is a step into the trap
(``unknown_outcomes="trap"``, as in ``domains/wumpus/experiments/figure2.toml``). With the
toolkit's default reading (its best outcome) KWIK, still without a trace, no longer explores
fruitlessly: its mean cumulative reward after 20 episodes is -169 over these 20 seeds, above
MBP's -649 (measured when the default changed, issue 17).
"""

from __future__ import annotations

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
from strips_apprentice.language import load_teacher

from .trace_rule import assert_trace_rule

SEEDS = range(20)
EPISODES = 20
VALUE = ProtocolSettings("value", epsilon=1.0, k=2)
HIDDEN = ("probabilities", "rewards")
FEW = 3  # "only a few data points": the MBP learners trust a CPT row after three samples
AGENTS = {"kwik-mbp": ("kwik-mbp-dbn", FEW), "mbp": ("mbp", FEW), "kwik": ("kwik", None)}

pytestmark = pytest.mark.slow

World = tuple[LearningEnvironment, Teacher]
Runs = dict[str, list[tuple[Agent, list[EpisodeRecord]]]]


@pytest.fixture(scope="module")
def world() -> World:
    loaded = load("wumpus", "p5")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=20,
                              hidden=HIDDEN, factored=True)
    teacher = Teacher(env, load_teacher(None, loaded))
    assert teacher.spec.name == "optimal-hunting"
    return env, teacher


@pytest.fixture(scope="module")
def runs(world: World) -> Runs:
    env, teacher = world
    out: Runs = {}
    for label, (preset, samples) in AGENTS.items():
        out[label] = []
        for seed in SEEDS:
            agent = Agent(env, AgentSettings.preset(preset, granularity="factored",
                                                    samples=samples, unknown_outcomes="trap"))
            records = run(agent, teacher, VALUE, EPISODES, np.random.default_rng(seed))
            assert_trace_rule(records, VALUE, teacher.value())
            out[label].append((agent, records))
    return out


def returns(runs: Runs, label: str) -> np.ndarray:
    return np.array([[r.return_ for r in records] for _, records in runs[label]])


def greedy_behaviour(agent: Agent, seed: int, episodes: int = 20) -> tuple[float, float]:
    """Rolling out the agent's final policy without learning: (fraction of episodes that kill
    the wumpus, berries picked per episode after the kill)."""
    env = agent.env
    alive = env.task.bit_of[next(a for a in env.task.atoms if a.predicate == "alive")]
    pick = next(i for i, a in enumerate(env.task.actions) if a.schema == "pick")
    rng = np.random.default_rng(seed)
    kills = berries = 0
    for _ in range(episodes):
        state = env.initial_state
        for t in range(int(env.horizon)):
            action = agent.act(state, int(env.horizon) - t)
            dead = not env.states[state, alive // 64] >> np.uint64(alive % 64) & np.uint64(1)
            berries += int(dead and action == pick)
            _, state = env.step(state, action, rng)
        kills += not env.states[state, alive // 64] >> np.uint64(alive % 64) & np.uint64(1)
    return kills / episodes, berries / episodes


def test_the_teacher_hunts_and_ignores_berries(world: World) -> None:
    env, teacher = world
    assert -30 < teacher.value() < -15  # a few steps to the kill, then nothing
    optimum = Teacher(env, load_teacher("optimal", load("wumpus", "p5"))).value()
    assert optimum > teacher.value() + 25  # the berries are worth much more than nothing


def test_kwik_mbp_beats_its_teacher_and_mbp(world: World, runs: Runs) -> None:
    _, teacher = world
    kwik_mbp, mbp = returns(runs, "kwik-mbp"), returns(runs, "mbp")
    last = kwik_mbp[:, -5:].mean()
    assert last > teacher.value() + 10
    assert last > mbp[:, -5:].mean() + 10
    # its average cumulative reward passes MBP's by episode 10 and stays ahead
    ahead = kwik_mbp.cumsum(axis=1).mean(axis=0) > mbp.cumsum(axis=1).mean(axis=0)
    assert ahead[9:].all(), ahead.tolist()
    kills, berries = zip(*(greedy_behaviour(agent, seed)
                           for seed, (agent, _) in enumerate(runs["kwik-mbp"])), strict=True)
    assert np.mean(kills) > 0.8  # it learned to kill the wumpus
    assert np.mean(berries) > 5  # and to pick berries once it is dead


def test_kwik_mbp_asks_early_and_stops(world: World, runs: Runs) -> None:
    first_drop, first_trace, late = [], [], []
    for _, records in runs["kwik-mbp"]:
        utilities = [r.expected_utility for r in records]
        # optimistic about the unknown rewards first, then berries seem all it can do
        first_drop.append(min(utilities[1:4]) < utilities[0] - 50)
        traced = [r.episode for r in records if r.trace]
        first_trace.append(traced[0] if traced else None)
        late.append(any(r.trace for r in records[-8:]))
    assert all(first_drop)
    assert all(t is not None and t <= 4 for t in first_trace), first_trace
    assert sum(late) <= 2  # the traces stop once the CPT rows it needs are filled


def test_mbp_hunts_but_rarely_picks_berries(world: World, runs: Runs) -> None:
    _, teacher = world
    mbp = returns(runs, "mbp")
    assert mbp[:, -5:].mean() > teacher.value() - 5  # it hunts about as well as its teacher
    kills, berries = zip(*(greedy_behaviour(agent, seed)
                           for seed, (agent, _) in enumerate(runs["mbp"])), strict=True)
    assert np.mean(kills) > 0.8
    assert np.mean(berries) < 1  # the least-squares rewards split berry and penalty


def test_kwik_never_gets_a_trace_and_stays_lowest(runs: Runs) -> None:
    assert not any(r.trace for _, records in runs["kwik"] for r in records)
    cumulative = {label: returns(runs, label).cumsum(axis=1).mean(axis=0) for label in AGENTS}
    assert np.all(cumulative["kwik"] < cumulative["mbp"])
    assert np.all(cumulative["kwik"] < cumulative["kwik-mbp"])


def test_the_reward_regression_keeps_its_bound_and_is_accurate(world: World,
                                                               runs: Runs) -> None:
    env, _ = world
    truth = dict(zip(env.reward_names, env.reward_weights, strict=True))
    for label in ("kwik-mbp", "kwik"):
        for agent, _ in runs[label]:
            learner = agent.reward_learner
            assert learner is not None and learner.kind == "kwik"
            norm = float(np.linalg.norm(env.reward_features, axis=-1).max())
            bound = learner.dont_know_bound(learner.tally.predictions, norm)
            assert learner.tally.dont_knows <= bound
            assert learner.tally.mistakes == 0  # every answer within epsilon_R of the truth
            for name, weight in agent.learned_reward_weights().items():
                if weight is not None:
                    assert weight == pytest.approx(truth[name], abs=agent.settings.epsilon_r)
