"""Recursive derived predicates (PDDL 2.2 stratified axioms): evaluated in every state, the least
fixpoint of each stratum, negation only on lower strata; checked by hand and against the
reference planner of tests/."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import ModelError, ground, load, reachable_mdp, solve
from strips_apprentice.agent import (
    Agent,
    AgentSettings,
    LearningEnvironment,
    ProtocolSettings,
    Teacher,
    run,
)
from strips_apprentice.language import load_teacher
from strips_apprentice.model import Atom
from strips_apprentice.solving import solve_problem
from tests.reference_planner import optimal_value

DOMAIN = """
(define (domain bw-above)
  (:requirements :strips :typing :derived-predicates :negative-preconditions
                 :disjunctive-preconditions :existential-preconditions)
  (:types block)
  (:predicates (on ?x ?y - block) (ontable ?x - block) (clear ?x - block) (holding ?x - block)
               (handempty) (above ?x ?y - block) (grounded ?x - block) (loose ?x - block))
  ; the transitive closure of on
  (:derived (above ?x ?y - block)
            (or (on ?x ?y) (exists (?z - block) (and (on ?x ?z) (above ?z ?y)))))
  ; recursive, and negation on the lower stratum of above
  (:derived (grounded ?x - block)
            (or (ontable ?x)
                (exists (?y - block) (and (on ?x ?y) (grounded ?y) (not (above ?y ?x))))))
  ; not recursive (inlined), over a recursive one
  (:derived (loose ?x - block) (and (clear ?x) (not (exists (?y - block) (above ?x ?y)))))
  (:action pick-up :parameters (?x - block)
    :precondition (and (clear ?x) (ontable ?x) (handempty))
    :effect (and (not (ontable ?x)) (not (clear ?x)) (not (handempty)) (holding ?x)))
  (:action put-down :parameters (?x - block)
    :precondition (holding ?x)
    :effect (and (not (holding ?x)) (clear ?x) (handempty) (ontable ?x)))
  (:action stack :parameters (?x ?y - block)
    :precondition (and (holding ?x) (clear ?y))
    :effect (and (not (holding ?x)) (not (clear ?y)) (clear ?x) (handempty) (on ?x ?y)))
  (:action unstack :parameters (?x ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (clear ?y) (not (clear ?x)) (not (handempty))
                 (not (on ?x ?y)))))
"""


def problem(goal: str, blocks: str = "a b c", init: str = "(on a b) (on b c) (ontable c) "
            "(clear a) (handempty)") -> str:
    return f"""(define (problem p) (:domain bw-above) (:objects {blocks} - block)
  (:init {init}) (:goal {goal}))"""


def write(tmp_path: Path, goal: str, **kwargs: str) -> Path:
    path = tmp_path / "task.pddl"
    path.write_text(DOMAIN + problem(goal, **kwargs), encoding="utf-8")
    return path


def derived(task, state, predicate: str) -> set[tuple[str, ...]]:  # noqa: ANN001
    return {a.args for a in task.true_atoms(state) if a.predicate == predicate}


def test_the_closure_in_the_initial_state_and_after_each_outcome(tmp_path: Path) -> None:
    loaded = load(write(tmp_path, "(above c a)"))
    assert loaded.problem is not None
    task = ground(loaded.domain, loaded.problem)
    s0 = task.initial_state
    # a on b on c on the table, computed by hand
    assert derived(task, s0, "above") == {("a", "b"), ("a", "c"), ("b", "c")}
    assert derived(task, s0, "grounded") == {("a",), ("b",), ("c",)}
    (unstack,) = [a for a in task.actions if a.name == "(unstack a b)"]
    assert unstack.outcomes is not None
    after, _ = unstack.outcomes[0].apply(s0[None, :])
    assert derived(task, after[0], "above") == {("b", "c")}  # a is held: above nothing
    assert derived(task, after[0], "grounded") == {("b",), ("c",)}
    # state_of completes the derived atoms of the fluents given
    state = task.state_of([Atom("ontable", ("a",)), Atom("on", ("c", "a")),
                           Atom("on", ("b", "c")), Atom("clear", ("b",))])
    assert derived(task, state, "above") == {("c", "a"), ("b", "c"), ("b", "a")}


@pytest.mark.parametrize("goal, length", [
    ("(above c a)", 6),                                  # c onto a: the tower upside down
    ("(and (above a c) (not (above a b)))", 6),          # a onto c, with b off it first
    ("(loose b)", 4),                                    # b clear and above nothing
    ("(and (grounded a) (above b a))", 4),
])
def test_optimal_plans_and_values_agree_with_the_reference_planner(
        tmp_path: Path, goal: str, length: int) -> None:
    loaded = load(write(tmp_path, goal))
    assert loaded.problem is not None
    g = reachable_mdp(ground(loaded.domain, loaded.problem))
    gamma, horizon = 0.9, 8
    ours = solve(g.mdp, gamma=gamma, horizon=horizon).values[0]
    assert ours == pytest.approx(gamma ** (length - 1))
    assert ours == pytest.approx(optimal_value(loaded.domain, loaded.problem, horizon, gamma))


def test_four_blocks_against_the_reference_planner(tmp_path: Path) -> None:
    loaded = load(write(tmp_path, "(and (above d a) (above b c) (not (above d c)))",
                        blocks="a b c d",
                        init="(on a b) (ontable b) (on c d) (ontable d) (clear a) (clear c) "
                             "(handempty)"))
    assert loaded.problem is not None
    g = reachable_mdp(ground(loaded.domain, loaded.problem))
    ours = solve(g.mdp, gamma=0.95, horizon=10).values[0]
    assert ours > 0
    assert ours == pytest.approx(optimal_value(loaded.domain, loaded.problem, 10, 0.95))


def test_negation_through_recursion_is_refused_with_the_cycle(tmp_path: Path) -> None:
    path = tmp_path / "bad.pddl"
    path.write_text("""(define (domain d)
  (:requirements :strips :derived-predicates :negative-preconditions)
  (:predicates (p ?x) (q ?x) (r ?x) (s ?x))
  (:derived (p ?x) (and (s ?x) (q ?x)))
  (:derived (q ?x) (r ?x))
  (:derived (r ?x) (not (p ?x)))
  (:action a :parameters (?x) :precondition (p ?x) :effect (s ?x)))""", encoding="utf-8")
    with pytest.raises(ModelError, match=r"'r' depends on the negation of 'p', which depends "
                                         r"on 'r' \(r -> p -> q -> r\)") as error:
        load(path)
    assert error.value.location is not None and error.value.location.line == 6


@pytest.mark.parametrize("planner", ["lao", "lrtdp"])
def test_heuristic_search_treats_derived_goals_as_reachable(tmp_path: Path, planner: str) -> None:
    """h_max relaxes the derived atoms (no action adds them); before, a goal on one was a dead
    end for LAO* and LRTDP (V = -500, the penalty) where value iteration found -6."""
    path = tmp_path / "task.pddl"
    path.write_text(DOMAIN.replace("(:types block)", "(:types block) (:step-reward -1)")
                    .replace(":derived-predicates", ":derived-predicates :rewards")
                    + problem("(above c a)"), encoding="utf-8")
    vi = solve_problem(path, gamma=1.0, horizon=math.inf, planner="vi")
    search = solve_problem(path, gamma=1.0, horizon=math.inf, planner=planner)
    assert vi.value == pytest.approx(-6.0)
    assert search.value == pytest.approx(vi.value)


def test_an_agent_learns_a_domain_with_recursive_axioms(tmp_path: Path) -> None:
    """The learning environment's states carry the closed derived atoms (the true model's
    outcomes recompute them), and an MBP agent taught by value reaches a goal stated over a
    recursive derived predicate."""
    loaded = load(write(tmp_path, "(above c a)"))
    assert loaded.problem is not None
    env = LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=20)
    axioms = env.task.axioms
    assert axioms is not None
    assert np.array_equal(axioms.close(env.states), env.states)
    records = run(Agent(env, AgentSettings.preset("kwik-mbp")),
                  Teacher(env, load_teacher(None, loaded)), ProtocolSettings("value"), 20,
                  np.random.default_rng(0))
    assert records[-1].return_ == 1.0  # the goal, reached within the horizon
    assert sum(r.trace for r in records) >= 1  # it asked for a demonstration
