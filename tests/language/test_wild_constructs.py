"""The PDDL constructs that benchmark files from the wild use: each one parses, checks, writes back
(``parse(write(parse(f))) == parse(f)``), and solves with the value its standard gives."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import solve_problem
from strips_apprentice.errors import LanguageWarning, ModelError
from strips_apprentice.grounding import ground
from strips_apprentice.language import load, parse_text, write_domain, write_problem
from strips_apprentice.model import (
    Comparison,
    Domain,
    Either,
    NumericEffect,
    OneOfEffect,
    Problem,
    RewardEffect,
)
from strips_apprentice.model.effects import walk_effect
from tests.round_trip import assert_round_trip

ROADS = """
(define (domain roads)
  (:requirements :typing :action-costs)
  (:types place)
  (:predicates (at ?p - place) (road ?a ?b - place))
  (:functions (road-length ?a ?b - place) - number (total-cost) - number)
  (:action drive
    :parameters (?a ?b - place)
    :precondition (and (at ?a) (road ?a ?b))
    :effect (and (not (at ?a)) (at ?b) (increase (total-cost) (road-length ?a ?b)))))
(define (problem roads-1) (:domain roads)
  (:objects a b c - place)
  (:init (at a) (road a b) (road b c) (road a c)
         (= (road-length a b) 1) (= (road-length b c) 2.5) (= (road-length a c) 5)
         (= (total-cost) 0))
  (:goal (at c))
  METRIC)
"""

COIN = """
(define (domain coin)
  (:requirements :strips :non-deterministic :negative-preconditions)
  (:predicates (heads) (tossed))
  (:action toss :parameters () :precondition (not (tossed))
    :effect (and (tossed) (oneof (heads) (and) (and)))))
(define (problem coin-1) (:domain coin) (:init) (:goal (heads)))
"""

# IPPC-2008 spellings: 0-ary atoms and the reward fluent without parentheses
BARE = """
(define (domain bare)
  (:requirements :rewards :conditional-effects :negative-preconditions)
  (:predicates (unsafe) (dead) (done))
  (:action go :parameters () :precondition (not done)
    :effect (and done (when unsafe dead) (decrease reward 1e-05) (increase reward .5)
                 (increase reward 5.))))
(define (problem bare-1) (:domain bare) (:init unsafe) (:goal done))
"""

EITHER = """
(define (domain travel)
  (:requirements :typing)
  (:types person plane city)
  (:predicates (at ?x - (either person plane) ?c - city) (moved ?x - (either person plane)))
  (:action fly
    :parameters (?x - (either person plane) ?from ?to - city)
    :precondition (at ?x ?from)
    :effect (and (not (at ?x ?from)) (at ?x ?to) (moved ?x))))
(define (problem travel-1) (:domain travel)
  (:objects ann - person p1 - plane c1 c2 - city)
  (:init (at ann c1) (at p1 c1))
  (:goal (and (moved ann) (moved p1))))
"""

STATIC_NUMBERS = """
(define (domain lifts)
  (:requirements :typing :numeric-fluents)
  (:types box)
  (:predicates (lifted ?b - box))
  (:functions (weight ?b - box) (limit))
  (:action lift :parameters (?b - box)
    :precondition (and (<= (weight ?b) (limit)) (> (* 2 (weight ?b)) 1))
    :effect (lifted ?b)))
(define (problem lifts-1) (:domain lifts)
  (:objects light heavy tiny - box)
  (:init (= (weight light) 3) (= (weight heavy) 12) (= (weight tiny) 1/4) (= (limit) 10))
  (:goal (lifted light)))
"""

DERIVED = """
(define (domain towers)
  (:requirements :strips :derived-predicates :negative-preconditions
                 :existential-preconditions)
  (:predicates (on ?x ?y) (covered ?x) (free ?x) (holding ?x) (empty))
  (:derived (covered ?x) (exists (?x) (on ?x ?x)))
  (:derived (covered ?x) (exists (?y) (on ?y ?x)))
  (:derived (free ?x) (not (covered ?x)))
  (:action pick :parameters (?x ?y)
    :precondition (and (on ?x ?y) (free ?x) (empty))
    :effect (and (holding ?x) (not (on ?x ?y)) (not (empty)))))
(define (problem towers-1) (:domain towers)
  (:objects a b c)
  (:init (on a b) (on b c) (empty))
  (:goal (and (free b) (holding a))))
"""

DIGITS = """
(define (domain 1st)
  (:requirements :strips)
  (:predicates (at ?x) (next ?x ?y))
  (:action step :parameters (?x ?y) :precondition (and (at ?x) (next ?x ?y))
    :effect (and (at ?y) (not (at ?x)))))
(define (problem 0) (:domain 1st)
  (:objects 0 1 2-b)
  (:init (at 0) (next 0 1) (next 1 2-b))
  (:goal (at 2-b)))
"""

ALL = {"roads": ROADS.replace("METRIC", "(:metric minimize (total-cost))"), "coin": COIN,
       "bare": BARE, "either": EITHER, "static-numbers": STATIC_NUMBERS, "derived": DERIVED,
       "digits": DIGITS}


def _write(tmp_path: Path, text: str, name: str = "task.pddl") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _quiet_load(path: Path) -> object:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LanguageWarning)
        return load(path)


@pytest.mark.parametrize("name", ALL)
def test_round_trip_of_every_construct(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LanguageWarning)
        assert_round_trip(ALL[name])


@pytest.mark.parametrize("number, value", [("1e-05", 1e-05), (".5", 0.5), ("5.", 5.0),
                                           ("2.5E+3", 2500.0), ("3/4", 0.75), ("-2", -2.0),
                                           (repr(1 / 3), 1 / 3), ("1e-300", 1e-300)])
def test_every_number_form_parses_and_writes_back(number: str, value: float) -> None:
    text = (f"(define (domain d) (:requirements :rewards) (:action a :parameters () "
            f":effect (increase (reward) {number})))")
    (domain,) = parse_text(text)
    assert isinstance(domain, Domain)
    (effect,) = [e for e in walk_effect(domain.actions[0].effect) if isinstance(e, RewardEffect)]
    assert effect.amount == value
    assert parse_text(write_domain(domain)) == [domain]


def test_action_costs_are_negative_rewards_under_minimize_total_cost(tmp_path: Path) -> None:
    path = _write(tmp_path, ALL["roads"])
    report = solve_problem(path, gamma=1.0, horizon=10)
    assert report.value == pytest.approx(-3.5)  # a -> b -> c costs 1 + 2.5, a -> c costs 5
    assert report.first_action == "(drive a b)"


def test_costs_without_the_metric_are_ignored_with_a_warning(tmp_path: Path) -> None:
    path = _write(tmp_path, ROADS.replace("METRIC", ""))
    with pytest.warns(LanguageWarning, match="total-cost is ignored"):
        report = solve_problem(path, gamma=0.9, horizon=10)
    # no reward at all: the goal reward is 1, and the direct road is one step
    assert report.value == pytest.approx(1.0)
    assert report.first_action == "(drive a c)"


def test_costs_and_rewards_together_follow_the_stated_rule(tmp_path: Path) -> None:
    text = ALL["roads"].replace("(at ?b) (increase", "(at ?b) (increase (reward) 2) (increase")
    text = text.replace(":action-costs", ":action-costs :rewards")
    path = _write(tmp_path, text)
    with pytest.warns(LanguageWarning, match=r"increases minus its \(total-cost\) increases"):
        report = solve_problem(path, gamma=1.0, horizon=10)
    # each drive pays 2 and costs the road's length: a -> c gives 2 - 5, a -> b -> c 4 - 3.5
    assert report.value == pytest.approx(0.5)


def test_oneof_is_planned_with_equal_probabilities_and_says_so(tmp_path: Path) -> None:
    path = _write(tmp_path, COIN)
    with pytest.warns(LanguageWarning, match="probability 1/n") as caught:
        report = solve_problem(path, gamma=1.0, horizon=5)
    assert sum("oneof" in str(w.message) for w in caught) == 1
    assert report.value == pytest.approx(1 / 3)
    (domain,) = [d for d in parse_text(COIN) if isinstance(d, Domain)]
    assert any(isinstance(e, OneOfEffect) for e in walk_effect(domain.actions[0].effect))


def test_bare_zero_ary_atoms_and_reward(tmp_path: Path) -> None:
    path = _write(tmp_path, BARE)
    report = solve_problem(path, gamma=1.0, horizon=3)
    assert report.value == pytest.approx(5.5 - 1e-05)
    g = report.ground_mdp
    final = [s for s in range(g.mdp.n_states) if g.mdp.goal[s]]
    assert [g.describe(s) for s in final] == ["(dead) (done)"]


def test_either_types_ground_over_the_union(tmp_path: Path) -> None:
    loaded = _quiet_load(_write(tmp_path, EITHER))
    domain = loaded.domain  # type: ignore[attr-defined]
    assert domain.actions[0].parameters[0].type == Either(("person", "plane"))
    task = ground(domain, loaded.problem)  # type: ignore[attr-defined]
    movers = {a.args[0] for a in task.actions}
    assert movers == {"ann", "p1"}
    assert solve_problem(_write(tmp_path, EITHER), gamma=0.9, horizon=10).value == (
        pytest.approx(0.9))


def test_comparisons_of_static_functions_become_static_atoms(tmp_path: Path) -> None:
    loaded = _quiet_load(_write(tmp_path, STATIC_NUMBERS))
    task = ground(loaded.domain, loaded.problem)  # type: ignore[attr-defined]
    # heavy is over the limit, tiny fails 2 * 1/4 > 1
    assert [a.name for a in task.actions] == ["(lift light)"]
    (parsed, _) = parse_text(STATIC_NUMBERS)
    assert isinstance(parsed, Domain)
    assert any(isinstance(c, Comparison) for c in parsed.actions[0].precondition.parts)


def test_derived_predicates_are_evaluated_in_every_state(tmp_path: Path) -> None:
    path = _write(tmp_path, DERIVED)
    report = solve_problem(path, gamma=1.0, horizon=5)
    assert report.value == pytest.approx(1.0)
    assert report.first_action == "(pick a b)"
    # b is covered until a is picked: picking b first is not applicable
    task = report.ground_mdp.task
    assert "(pick b c)" in [a.name for a in task.actions]
    mdp = report.ground_mdp.mdp
    names = [mdp.action_names[a] for a in mdp.row_action[mdp.state_ptr[0]:mdp.state_ptr[1]]]
    assert names == ["(pick a b)"]


def test_names_that_start_with_a_digit_load_with_one_warning(tmp_path: Path) -> None:
    path = _write(tmp_path, DIGITS)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        report = solve_problem(path, gamma=0.9, horizon=10)
    digit = [w for w in caught if "start with a digit" in str(w.message)]
    assert len(digit) == 1
    assert report.loaded.problem is not None and report.loaded.problem.name == "0"
    assert report.value == pytest.approx(0.9)


def test_the_lowered_model_writes_a_file_that_loads_to_the_same_task(tmp_path: Path) -> None:
    """What the planner reads (and what ``--export-model`` writes from) is plain PPDDL."""
    for name, text in ALL.items():
        loaded = _quiet_load(_write(tmp_path, text, f"{name}.pddl"))
        domain, problem = loaded.domain, loaded.problem  # type: ignore[attr-defined]
        assert not any(isinstance(e, NumericEffect | OneOfEffect)
                       for a in domain.actions for e in walk_effect(a.effect))
        out = _write(tmp_path, write_domain(domain) + write_problem(problem), f"{name}-out.pddl")
        again = _quiet_load(out)
        assert again.domain == domain, name  # type: ignore[attr-defined]
        assert again.problem == problem, name  # type: ignore[attr-defined]


FUEL = """
(define (domain trucks)
  (:requirements :typing :numeric-fluents)
  (:types truck place)
  (:predicates (at ?t - truck ?p - place) (road ?a ?b - place))
  (:functions (fuel ?t - truck) (distance ?a ?b - place) (capacity))
  (:action drive :parameters (?t - truck ?a ?b - place)
    :precondition (and (at ?t ?a) (road ?a ?b) (>= (fuel ?t) (distance ?a ?b)))
    :effect (and (not (at ?t ?a)) (at ?t ?b) (decrease (fuel ?t) (distance ?a ?b))))
  (:action refuel :parameters (?t - truck ?p - place)
    :precondition (and (at ?t ?p) (< (fuel ?t) (capacity)))
    :effect (assign (fuel ?t) (capacity))))
(define (problem trucks-1) (:domain trucks)
  (:objects t - truck a b c d - place)
  (:init (at t a) (road a b) (road b c) (road c d) (road a d)
         (= (distance a b) 2) (= (distance b c) 2) (= (distance c d) 2) (= (distance a d) 7)
         (= (capacity) 4) (= (fuel t) 3))
  (:goal (at t d)))
"""


ALL["fuel"] = FUEL


def test_numeric_fluents_with_finitely_many_values_are_part_of_the_state(tmp_path: Path) -> None:
    """a -> b leaves 1 unit, too little for b -> c: refuel at b, then b -> c -> d (4 steps; a -> d
    is longer than a full tank)."""
    report = solve_problem(_write(tmp_path, FUEL), gamma=0.9, horizon=20)
    assert report.value == pytest.approx(0.9 ** 3)
    run = report.simulate(1, np.random.default_rng(0), record=True)
    assert [s.action for s in run.trajectory] == [
        "(drive t a b)", "(refuel t b)", "(drive t b c)", "(drive t c d)"]
    (domain, problem) = parse_text(FUEL)
    assert isinstance(domain, Domain) and isinstance(problem, Problem)
    assert parse_text(write_domain(domain) + write_problem(problem)) == [domain, problem]


def test_an_unbounded_counter_is_refused_naming_the_fluent(tmp_path: Path) -> None:
    text = FUEL.replace("(< (fuel ?t) (capacity))", "(at ?t ?p)").replace(
        "(assign (fuel ?t) (capacity))", "(increase (fuel ?t) 1)")
    with pytest.raises(ModelError, match=r"the numeric fluent \(fuel \?t\) can take more than"):
        _quiet_load(_write(tmp_path, text))


def test_a_metric_on_another_fluent_reads_its_increases_as_costs(tmp_path: Path) -> None:
    text = ALL["roads"].replace("total-cost", "fuel-used").replace(":action-costs",
                                                                   ":numeric-fluents")
    report = solve_problem(_write(tmp_path, text), gamma=1.0, horizon=10)
    assert report.value == pytest.approx(-3.5)
    maximize = text.replace("minimize (fuel-used)", "maximize (fuel-used)")
    assert solve_problem(_write(tmp_path, maximize, "max.pddl"), gamma=1.0,
                         horizon=2).value == pytest.approx(5.0)  # a -> c pays most in 2 steps


def test_untyped_names_before_typed_ones_keep_their_type_when_written() -> None:
    """`thing place - object stone - thing` (IPC sokoban): the writer dropped `- object`, and the
    file read back typed `thing` and `place` as `thing`."""
    text = ("(define (domain d) (:requirements :typing) (:types thing place - object stone - "
            "thing) (:predicates (at ?s - stone ?p - place) (mark ?x ?y - thing)))")
    (domain,) = parse_text(text)
    assert isinstance(domain, Domain)
    assert [t.type for t in domain.types] == ["object", "object", "thing"]
    assert parse_text(write_domain(domain)) == [domain]
