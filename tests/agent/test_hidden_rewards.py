"""Rewards hidden on the domains whose rewards are a step cost: the agent is told the structure
(a step reward, in every attempt) but not its amount, learns it from the first observed step,
and keeps the results it has with the rewards told. The exported model writes the amounts
learned. The factored learners on the second factored domain (SysAdmin) live here too."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load, solve_problem
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)
from strips_apprentice.agent.export import export_text, learned_domain
from strips_apprentice.language import load_teacher
from strips_apprentice.model import TeacherSpec
from strips_apprentice.resources import shipped_domains

from .test_export import lock_files
from .trace_rule import assert_trace_rule, traces

VALUE = ProtocolSettings("value", epsilon=1.0, k=2)
ALL = ("preconditions", "probabilities", "rewards")
WUMPUS = shipped_domains()["wumpus"]


def test_the_reward_features_reproduce_the_true_rewards() -> None:
    for domain, problem, factored in (("blocksworld", "p3", False), ("wumpus", "p5", True),
                                      ("sysadmin", "p4", True)):
        loaded = load(domain, problem)
        assert loaded.problem is not None
        env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 10, ALL,
                                  factored=factored)
        exists = env.slot_exists & (env.successor >= 0)
        predicted = env.reward_features @ np.array(env.reward_weights)
        assert np.allclose(predicted[exists], env.outcome_reward[exists])
        assert env.failure_features @ np.array(env.reward_weights) == env.step_reward


def test_blocksworld_kwik_mbp_keeps_its_one_trace() -> None:
    loaded = load("blocksworld", "p4")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=100, hidden=ALL)
    teacher = Teacher(env, load_teacher(None, loaded))
    last = []
    for seed in range(5):
        agent = Agent(env, AgentSettings.preset("kwik-mbp"))
        records = run(agent, teacher, VALUE, 16, np.random.default_rng(seed))
        assert_trace_rule(records, VALUE, teacher.value())
        # the first episode learns the step reward (a don't-know worth the bound, -1, until
        # then), so the one trace comes an episode later than with the rewards told
        assert records[0].expected_utility == env.bounds.upper(100)
        assert len(traces(records)) in (1, 2)
        last.extend(r.return_ for r in records[-8:])
        assert agent.reward_learner is not None and agent.reward_learner.tally.mistakes == 0
        domain, _ = learned_domain(agent)
        assert domain.step_reward == pytest.approx(-1.0, abs=agent.settings.epsilon_r)
    assert np.mean(last) > teacher.value()  # better than its noisy teacher, as with them told


@pytest.mark.parametrize("agent", ["mbp", "kwik-mbp"])
def test_the_lock_still_needs_one_trace(agent: str, tmp_path: Path) -> None:
    domain_path, problem_path = lock_files(tmp_path, 6, 1)
    loaded = load(domain_path, problem_path)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0,
                              horizon=loaded.problem.horizon, hidden=ALL)
    teacher = Teacher(env, TeacherSpec("optimal", "combination-lock"))
    learner = Agent(env, AgentSettings.preset(agent))
    records = run(learner, teacher, VALUE, 8, np.random.default_rng(0))
    assert_trace_rule(records, VALUE, teacher.value())
    assert len(traces(records)) == 1
    assert all(r.return_ == teacher.value() for r in records[-4:])
    learned = tmp_path / "learned.pddl"
    learned.write_text(export_text(learner))
    assert "rewards; hidden: preconditions, probabilities, rewards" in learned.read_text()
    report = solve_problem(learned, problem_path)
    assert report.ground_mdp.task.step_reward == pytest.approx(-1.0, abs=0.1)
    assert report.value == pytest.approx(teacher.value(), abs=0.5)


def test_wumpus_export_writes_the_learned_amounts_and_tables(tmp_path: Path) -> None:
    loaded = load("wumpus", "p5")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, 20, ("probabilities", "rewards"),
                              factored=True)
    teacher = Teacher(env, load_teacher(None, loaded))
    agent = Agent(env, AgentSettings.preset("kwik-mbp-dbn", samples=3))
    run(agent, teacher, VALUE, 12, np.random.default_rng(0))
    path = tmp_path / "learned.pddl"
    path.write_text(export_text(agent))
    text = path.read_text()
    assert "(increase (reward) 2" in text.replace("1.99999", "2")  # the berry, learned
    # the learned model loads and solves; rows it never filled are written as placeholders
    report = solve_problem(path, WUMPUS / "p5.pddl")
    assert np.isfinite(report.value) and report.value > 0  # it believes in berries
    assert "probabilities unknown" in text


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["kwik-mbp-dbn", "mbp", "kwik"])
def test_factored_learners_on_sysadmin(preset: str) -> None:
    """The second factored domain: a ring of computers that fail more often when the one
    upstream is down. One lifted CPT row per failure rule, shared by every computer (the parts of
    one ``forall``); the reward is one lifted term counting the computers up. Every factored
    agent ends within epsilon of the optimal teacher's value.

    Values here are about 70, so epsilon is 7 (a tenth of the scale). Theorem 2's count (traces
    at most the pessimistic mistakes) is not checked: with m = 20 every probability is within
    epsilon_T = 0.2, so no parameter is a mistake by Definition 2, yet errors of a few hundredths
    on four computers over 20 steps can undervalue the teacher's policy by more than epsilon/k
    (Definition 5); the trace rule itself, U_T <= U_A and "undervalued" at every trace, is."""
    loaded = load("sysadmin", "p4")
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, 1.0, loaded.problem.horizon or 20,
                              ("probabilities", "rewards"), factored=True)
    teacher = Teacher(env, load_teacher(None, loaded))
    settings = ProtocolSettings("value", epsilon=7.0, k=2)
    finals, traced = [], 0
    for seed in range(20):
        agent = Agent(env, AgentSettings.preset(preset, granularity="factored", samples=20))
        records = run(agent, teacher, settings, 15, np.random.default_rng(seed))
        assert_trace_rule(records, settings, teacher.value(), theorem_2=False)
        finals.extend(r.return_ for r in records[-5:])
        traced += bool(traces(records))
    if preset == "mbp":
        assert traced == 20  # pessimistic until a trace shows the dynamics
    else:
        assert traced <= 5  # optimistic: most runs learn alone
    assert np.mean(finals) >= teacher.value() - 1.0
    # lifted rows: reboot's own effect, its cost, two failure rules and the reward term; wait's
    # rules and term; none per computer
    assert env.parts.n_parts == 8
