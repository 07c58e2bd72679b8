"""The learners' features: the lifted literals of each action schema, and their values in ground
states. The true precondition of every shipped schema must be expressible over them, or no
learner could ever find it."""

from __future__ import annotations

import functools
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.agent import LearningEnvironment, Teacher
from strips_apprentice.grounding import ground
from strips_apprentice.learning import features
from strips_apprentice.learning.features import extended_states, schema_features
from strips_apprentice.model import And, Atom, Condition, Equals, Not

SHIPPED = [("blocksworld", "p4"), ("combination-lock", "p8"), ("gridworld", "p3")]
CASES = [pytest.param(d, p, id=d, marks=[pytest.mark.slow] if d == "gridworld" else [])
         for d, p in SHIPPED]
"""Gridworld's environment grounds every move of 4 cells (26,244 actions: the preconditions
are hidden) and takes about 13 s to build: the slow tier's."""


@functools.cache
def shipped(domain: str, problem: str) -> tuple[Any, LearningEnvironment, dict[str, Any]]:
    """The loaded problem, its learning environment and its schemas' features, built once for
    the module's tests (gridworld's take most of a minute; read them, do not change them)."""
    loaded = load(domain, problem)
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=10)
    return loaded, env, schema_features(env.task)


@pytest.fixture(scope="module")
def blocksworld_env(blocks_p4: tuple[LearningEnvironment, Teacher]) -> LearningEnvironment:
    return blocks_p4[0]


def test_pickup_literals_include_its_precondition(blocksworld_env: LearningEnvironment) -> None:
    feats = schema_features(blocksworld_env.task)["pickup"]
    names = feats.literal_names()
    for literal in ("(on ?x ?from)", "(clear ?x)", "(emptyhand)", "(= ?x ?from)",
                    "(not (= ?x ?from))", "(on ?x table)", "(clear table)"):
        assert literal in names
    # ill-typed atoms are left out: ?from is a location, holding and on's first slot take blocks
    for literal in ("(holding ?from)", "(on ?from ?x)", "(holding table)", "(on table ?x)"):
        assert literal not in names
    # a block can never equal the table: that equality is no feature
    assert "(= ?x table)" not in names
    assert len(names) == 2 * feats.n_features
    n = feats.n_features
    assert names[n:] == [f"(not {p})" for p in names[:n]]
    assert len(set(names)) == len(names)


@pytest.mark.parametrize(("domain", "problem"), CASES)
def test_every_feature_is_well_typed(domain: str, problem: str) -> None:
    loaded, _, features = shipped(domain, problem)
    d = loaded.domain
    constants = {c.name: c.type for c in d.constants}
    signatures = {p.name: p for p in d.predicates}
    for action in d.actions:
        types = {p.name: p.type for p in action.parameters} | constants
        assert loaded.problem is not None
        feats = features[action.name]
        for template in feats.templates:
            if isinstance(template, Equals):
                a, b = types[template.left], types[template.right]
                assert d.is_subtype(a, b) or d.is_subtype(b, a)
                assert template.left in {p.name for p in action.parameters}
                continue
            slots = signatures[template.predicate].parameters
            assert len(slots) == len(template.args)
            for arg, slot in zip(template.args, slots, strict=True):
                assert d.is_subtype(types[arg], slot.type), (action.name, template)


def conjunction_literals(condition: Condition) -> list[Condition]:
    if isinstance(condition, And):
        return [lit for part in condition.parts for lit in conjunction_literals(part)]
    assert isinstance(condition, Atom | Equals | Not), condition
    return [condition]


def literal_name(literal: Condition) -> str:
    if isinstance(literal, Not):
        return f"(not {literal_name(literal.body)})"
    if isinstance(literal, Equals):
        return f"(= {literal.left} {literal.right})"
    return str(literal)


@pytest.mark.parametrize(("domain", "problem"), CASES)
def test_the_true_precondition_is_expressible(domain: str, problem: str) -> None:
    loaded, env, features = shipped(domain, problem)
    assert loaded.problem is not None
    extended = extended_states(env.task, env.states)
    states = np.arange(len(env.states))
    truth = env.applicability()
    for action in loaded.domain.actions:
        feats = features[action.name]
        names = feats.literal_names()
        wanted = [literal_name(lit) for lit in conjunction_literals(action.precondition)]
        columns = [names.index(w) for w in wanted]  # ValueError: not expressible
        # the conjunction of those columns is the precondition, in every reachable state and
        # for every ground action of the schema
        for local, action_id in enumerate(feats.actions):
            values = feats.literals(extended, np.full(len(states), local), states)
            holds = values[:, columns].all(axis=1)
            assert np.array_equal(holds, truth[:, action_id]), (
                action.name, env.task.actions[action_id].name)


def test_literal_values_read_the_state(blocksworld_env: LearningEnvironment) -> None:
    env = blocksworld_env
    feats = schema_features(env.task)["pickup"]
    extended = extended_states(env.task, env.states)
    names = feats.literal_names()
    on = names.index("(on ?x ?from)")
    same = names.index("(= ?x ?from)")
    initial = env.initial_state
    for local, action_id in enumerate(feats.actions):
        x, source = env.task.actions[action_id].args
        values = feats.literals(extended, np.array([local]), np.array([initial]))[0]
        atoms = {str(a) for a in env.task.true_atoms(env.states[initial])}
        assert values[on] == (f"(on {x} {source})" in atoms)
        assert values[same] == (x == source)
        assert values[feats.n_features + same] == (x != source)


FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
FEATURE_CASES = [
    ("blocksworld", "p4"), ("combination-lock", "p8"), ("wumpus", "p5"), ("sysadmin", "p4"),
    ("ferry", "p5"),
    (FIXTURES / "learning" / "lift" / "domain.pddl", FIXTURES / "learning" / "lift" / "p3.pddl"),
    (FIXTURES / "ippc" / "ippc2006" / "zenotravel" / "domain.pddl",
     FIXTURES / "ippc" / "ippc2006" / "zenotravel" / "p01.pddl"),
    (FIXTURES / "corpus" / "pddlgym" / "hanoi" / "domain.pddl",
     FIXTURES / "corpus" / "pddlgym" / "hanoi" / "problem0.pddl"),
    (FIXTURES / "corpus" / "ipc" / "gripper" / "domain.pddl",
     FIXTURES / "corpus" / "ipc" / "gripper" / "task01.pddl"),
]
"""Domains with types, constants, static atoms and several arities (gridworld's 26,244 moves
take 4 s atom by atom: it is left out; the atom-by-atom loop is the reference here)."""


@pytest.mark.parametrize(("domain", "problem"), FEATURE_CASES,
                         ids=[Path(str(p)).stem if "/" in str(p) else f"{d}-{p}"
                              for d, p in FEATURE_CASES])
def test_features_by_codes_are_those_found_atom_by_atom(domain: object, problem: object,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The atoms' integer codes (all of a schema's ground actions a column at a time) give
    each feature the index the atom-by-atom substitution gives (types, constants, static
    atoms, equalities, atoms of several arities), and so does the fallback where the codes
    would not fit."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loaded = load(domain, problem)  # type: ignore[arg-type]
    assert loaded.problem is not None
    task = ground(loaded.domain, loaded.problem, keep_inapplicable=True)
    fast, slow = schema_features(task), features.schema_features_by_atoms(task)
    assert fast.keys() == slow.keys()
    for name in fast:
        assert fast[name].templates == slow[name].templates
        assert np.array_equal(fast[name].actions, slow[name].actions)
        assert np.array_equal(fast[name].source, slow[name].source), name
    assert any((f.source < len(task.atoms)).any() for f in fast.values())  # fluents were read
    monkeypatch.setattr(features._AtomCodes, "of", classmethod(lambda cls, task: None))
    again = schema_features(task)
    assert all(np.array_equal(again[n].source, slow[n].source) for n in slow)
