"""The learned model written as a domain file: it loads, it solves, and once learned its
preconditions mean what the true ones mean on the problem's reachable states.

Equality is semantic: both domains are grounded (every typed binding kept) and each ground
action's applicability is compared in every reachable state. Literal-for-literal equality is not
expected: literals true in every reachable state, such as (clear table) or (not (on ?x ?x)), can
never be told apart from data and stay in the most specific conjunction.
"""

from __future__ import annotations

import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import LanguageWarning, ground, load, solve_problem
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)
from strips_apprentice.agent.export import export_text, lifted_outcomes
from strips_apprentice.generators import combination_lock
from strips_apprentice.model import And, Atom, Domain, Problem, TeacherSpec
from strips_apprentice.resources import shipped_domains

from .trace_rule import assert_trace_rule

BLOCKS = shipped_domains()["blocksworld"]
VALUE = ProtocolSettings("value", epsilon=1.0, k=2)


def applicability(env: LearningEnvironment, domain: Domain, problem: Problem) -> np.ndarray:
    """(states, ground actions) applicability of ``domain``'s preconditions on ``env``'s
    reachable states, columns in ``env``'s action order. Goal states are absorbing, no action is
    taken there: they are given the true applicability."""
    task = ground(domain, problem, keep_inapplicable=True)
    assert set(task.atoms) == set(env.task.atoms)  # the same effects: the same fluents
    rows = np.stack([task.state_of(env.task.true_atoms(row)) for row in env.states])
    by_name = {(a.schema, a.args): a for a in task.actions}
    assert set(by_name) == {(a.schema, a.args) for a in env.task.actions}
    out = np.stack([by_name[(a.schema, a.args)].applicable(rows) for a in env.task.actions],
                   axis=1)
    out[env.goal] = env.applicability()[env.goal]
    return out


def disagreements(env: LearningEnvironment, exported: np.ndarray) -> dict[str, int]:
    schema = np.array([a.schema for a in env.task.actions])
    wrong = exported != env.applicability()
    return {s: int(wrong[:, schema == s].sum()) for s in sorted(set(schema))
            if wrong[:, schema == s].any()}


def export(agent: Agent, path: Path, problem: Path | str) -> tuple[Domain, Problem]:
    path.write_text(export_text(agent))
    loaded = load(path, problem)
    assert loaded.problem is not None
    return loaded.domain, loaded.problem


@pytest.fixture(scope="module")
def blocksworld(blocks_p4: tuple[LearningEnvironment, Teacher]
                ) -> tuple[LearningEnvironment, Teacher]:
    return blocks_p4


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mbp_preconditions_are_learned_exactly_on_the_reachable_states(
        blocksworld: tuple[LearningEnvironment, Teacher], seed: int, tmp_path: Path) -> None:
    env, teacher = blocksworld
    agent = Agent(env, AgentSettings.preset("mbp"))
    records = run(agent, teacher, VALUE, 25, np.random.default_rng(seed))
    assert_trace_rule(records, VALUE, teacher.value())
    domain, problem = export(agent, tmp_path / "learned.pddl", BLOCKS / "p4.pddl")
    assert disagreements(env, applicability(env, domain, problem)) == {}
    # not literal for literal: the learned conjunctions keep literals no reachable state refutes
    (pickup,) = [a for a in domain.actions if a.name == "pickup"]
    assert isinstance(pickup.precondition, And)
    assert Atom("clear", ("table",)) in pickup.precondition.parts
    report = solve_problem(tmp_path / "learned.pddl", BLOCKS / "p4.pddl")
    assert report.value == pytest.approx(-10.0, abs=1.5)  # near the true optimum, -10


def test_kwik_mbp_export_after_one_trace(blocksworld: tuple[LearningEnvironment, Teacher],
                                         tmp_path: Path) -> None:
    env, teacher = blocksworld
    agent = Agent(env, AgentSettings.preset("kwik-mbp"))
    records = run(agent, teacher, VALUE, 10, np.random.default_rng(0))
    assert_trace_rule(records, VALUE, teacher.value())
    text = export_text(agent)
    assert text.startswith("; learned by strips_apprentice (mbp preconditions, kwik schema "
                           "probabilities, kwik rewards; hidden: preconditions, probabilities)")
    domain, problem = export(agent, tmp_path / "learned.pddl", BLOCKS / "p4.pddl")
    exported = applicability(env, domain, problem)
    # one trace is not enough to learn every precondition, but MBP's most specific conjunction
    # never claims more than the truth
    truth = env.applicability()
    assert not np.any(exported & ~truth)
    assert np.any(exported & truth)
    # the probabilities written are the learned estimates, as fractions of the m samples
    assert agent.outcome_learner is not None
    for action in domain.actions:
        probabilities = [p for p, _ in lifted_outcomes(action.effect)]
        part = env.parts.names.index(action.name)
        learned = agent.learned_probabilities()[action.name]
        if learned is not None:
            counts = agent.outcome_learner.snapshot[part, : len(probabilities)]
            total = int(counts.sum())
            assert probabilities == [Fraction(int(c), total) for c in counts]
        else:
            assert f"; {action.name}: probabilities unknown" in text
    assert solve_problem(tmp_path / "learned.pddl", BLOCKS / "p4.pddl").value > -100


def lock_files(directory: Path, bits: int, seed: int) -> tuple[Path, Path]:
    """The generator's domain and problem, written as two files."""
    text = combination_lock(bits, np.random.default_rng(seed))
    cut = text.index("(define (problem")
    domain, problem = directory / "lock-domain.pddl", directory / "lock-problem.pddl"
    domain.write_text(text[:cut])
    problem.write_text(text[cut:])
    return domain, problem


@pytest.mark.parametrize("agent", ["mbp", "kwik-mbp", "kwik"])
def test_exported_lock_models_load_and_solve(agent: str, tmp_path: Path) -> None:
    path, problem_path = lock_files(tmp_path, 4, 3)
    loaded = load(path, problem_path)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=12)
    teacher = Teacher(env, TeacherSpec("optimal", "combination-lock"))
    settings = AgentSettings.preset(agent, min_effect_probability=1.0)
    learner = Agent(env, settings)
    records = run(learner, teacher, VALUE, 40, np.random.default_rng(0))
    assert_trace_rule(records, VALUE, teacher.value())
    learned_path = tmp_path / "learned.pddl"
    domain, problem = export(learner, learned_path, problem_path)
    exported = applicability(env, domain, problem)
    schema = np.array([a.schema for a in env.task.actions])
    opening = schema == "open"
    if agent != "kwik":
        # one trace: the lock's combination exactly; the flips only where the trace used them
        truth = env.applicability()
        assert np.array_equal(exported[:, opening], truth[:, opening])
        assert not np.any(exported & ~truth)
    # the learned model opens the lock as fast as the teacher (MBP's flips are learned only
    # where the trace used them, but that path is all the optimum needs; dead ends elsewhere
    # keep paying the step reward, so the planner does not run into them)
    report = solve_problem(learned_path, problem_path)
    assert report.value == pytest.approx(teacher.value())


def test_an_exported_model_declares_what_it_uses(tmp_path: Path) -> None:
    path, problem_path = lock_files(tmp_path, 4, 3)
    loaded = load(path, problem_path)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=12)
    agent = Agent(env, AgentSettings.preset("mbp"))
    run(agent, Teacher(env, TeacherSpec("optimal", "combination-lock")), VALUE, 2,
        np.random.default_rng(0))
    learned = tmp_path / "learned.pddl"
    learned.write_text(export_text(agent))
    with warnings.catch_warnings():
        warnings.simplefilter("error", LanguageWarning)
        load(learned, problem_path)
