"""Real competition files (IPPC-2006 and IPPC-2008, in tests/fixtures/ippc) and the shipped
blocksworld problems: loaded, grounded and solved by the toolkit, and checked against the
independent reference planner in tests/reference_planner.py.

The reference is slow, so it runs in full only on small problems. On the large ones it searches as
deep as the horizon reaches (V_H(s0) depends on nothing further), and the full searches are behind
the ``slow`` marker; the state counts those searches confirmed are pinned here so that the fast
tests still check the toolkit against them.
"""

from __future__ import annotations

import functools
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice.errors import GroundingError, LanguageWarning
from strips_apprentice.grounding import GroundMDP, GroundTask, ground, reachable_mdp
from strips_apprentice.language import load
from strips_apprentice.model import Atom, Domain, Problem
from strips_apprentice.planning import solve
from tests.reference_planner import (
    Reachable,
    ReferenceModel,
    State,
    backward_induction,
    explore,
)

IPPC = Path(__file__).parent / "fixtures" / "ippc"
SHIPPED = Path(__file__).parents[1] / "domains" / "blocksworld"
TOLERANCE = 1e-9
GAMMAS = (1.0, 0.9)


@dataclass(frozen=True)
class Case:
    """One problem and how far the reference can follow it within a few seconds.

    ``reference_depth`` is the depth of the fast reference search (None: the whole reachable
    space is small); ``fast_horizons`` are compared in the fast tests, ``slow_horizons`` after a
    full search. ``states`` is the number of reachable states (None: too many to enumerate).
    """

    id: str
    domain: Path
    problem: Path | None  # None: the domain file holds the problem too (IPPC-2008)
    goal_reward: float
    step_reward: float
    states: int | None
    reference_depth: int | None
    fast_horizons: tuple[int, ...]
    slow_horizons: tuple[int, ...] = ()
    transition_depth: int = 3


WUMPUS = SHIPPED.parent / "wumpus"
SYSADMIN = SHIPPED.parent / "sysadmin"
BW06 = IPPC / "ippc2006" / "blocksworld"
ZENO = IPPC / "ippc2006" / "zenotravel"
TIRE = IPPC / "ippc2008" / "triangle-tireworld"
EXBW = IPPC / "ippc2008" / "ex-blocksworld-fixed"

CASES = {case.id: case for case in [
    # IPPC-2006 declares no reward: the goal reward is 1 and V*(s0) a probability. Their
    # pick-tower and put-tower actions do not keep blocksworld's invariants (a held tower can be
    # put down leaving its base clear under a block), hence over 10^5 states with 5 blocks.
    Case("ippc2006-blocksworld-p01", BW06 / "domain.pddl", BW06 / "p01.pddl", 1.0, 0.0,
         103_120, 7, (5, 7), (10, 20)),
    Case("ippc2006-blocksworld-p02", BW06 / "domain.pddl", BW06 / "p02.pddl", 1.0, 0.0,
         103_120, 5, (5,), (10, 20)),
    Case("ippc2006-blocksworld-p03", BW06 / "domain.pddl", BW06 / "p03.pddl", 1.0, 0.0,
         103_120, 5, (5,), (9, 10, 20)),
    # p01's goal holds in its initial state: one absorbing state.
    Case("ippc2006-zenotravel-p01", ZENO / "domain.pddl", ZENO / "p01.pddl", 1.0, 0.0,
         1, None, (5, 10, 20)),
    Case("ippc2006-zenotravel-p02", ZENO / "domain.pddl", ZENO / "p02.pddl", 1.0, 0.0,
         None, None, (), transition_depth=2),
    Case("ippc2008-triangle-tireworld-p01", TIRE / "p01.pddl", None, 100.0, 0.0,
         80, None, (5, 10, 20)),
    Case("ippc2008-triangle-tireworld-p02", TIRE / "p02.pddl", None, 100.0, 0.0,
         2_038, None, (5, 10, 20)),
    Case("ippc2008-triangle-tireworld-p03", TIRE / "p03.pddl", None, 100.0, 0.0,
         42_796, 10, (5, 6, 10), (20,)),
    Case("ippc2008-ex-blocksworld-p01", EXBW / "p01.pddl", None, 1.0, 0.0,
         81_693, 10, (5, 8, 10), (20,)),
    Case("ippc2008-ex-blocksworld-p02", EXBW / "p02.pddl", None, 1.0, 0.0,
         86_445, 12, (5, 12), (20,)),
    # The shipped domain charges (:step-reward -1) and its problems say (:horizon 100).
    Case("shipped-blocksworld-p3", SHIPPED / "domain.pddl", SHIPPED / "p3.pddl", 0.0, -1.0,
         22, None, (5, 10, 20, 100)),
    Case("shipped-blocksworld-p4", SHIPPED / "domain.pddl", SHIPPED / "p4.pddl", 0.0, -1.0,
         125, None, (5, 10, 20, 100)),
    # A factored (DBN) domain without a goal: its joint outcome distributions are too large to
    # enumerate, so the toolkit builds each state's from the effect parts active there; the
    # reference takes the full product in every state.
    Case("shipped-wumpus-p5", WUMPUS / "domain.pddl", WUMPUS / "p5.pddl", 0.0, 0.0,
         50, None, (5, 10, 20)),
    Case("shipped-sysadmin-p4", SYSADMIN / "domain.pddl", SYSADMIN / "p4.pddl", 0.0, 0.0,
         16, None, (5, 10, 20)),
]}

SOLVABLE = [c for c in CASES.values() if c.states is not None]
"""The cases whose whole reachable MDP the toolkit builds."""


# ---------------------------------------------------------------------- cached pipeline
@functools.cache
def loaded(case_id: str) -> tuple[Domain, Problem]:
    case = CASES[case_id]
    with warnings.catch_warnings():
        # the files are what they are: triangle-tireworld lists (spare-in l-3-1) twice
        warnings.simplefilter("ignore", LanguageWarning)
        result = load(case.domain, case.problem) if case.problem else load(case.domain)
    assert result.problem is not None
    return result.domain, result.problem


@functools.cache
def task_of(case_id: str) -> GroundTask:
    return ground(*loaded(case_id))


@functools.cache
def toolkit_mdp(case_id: str) -> GroundMDP:
    return reachable_mdp(task_of(case_id))


@functools.cache
def reference(case_id: str, depth: int | None) -> tuple[ReferenceModel, Reachable]:
    model = ReferenceModel(*loaded(case_id))
    return model, explore(model, max_depth=depth)


# ---------------------------------------------------------------------- state translation
def row_key(task: GroundTask, state: State) -> bytes:
    """The toolkit's state row (as bytes) for a reference state."""
    fluents = [Atom(a[0], a[1:]) for a in state if Atom(a[0], a[1:]) in task.bit_of]
    return task.state_of(fluents).astype(np.uint64).tobytes()


def static_part(task: GroundTask, state: State) -> frozenset[tuple[str, ...]]:
    return frozenset(a for a in state if Atom(a[0], a[1:]) not in task.bit_of)


def reference_rows(task: GroundTask, model: ReferenceModel, state: State
                   ) -> dict[str, list[tuple[bytes, float, float]]]:
    """The reference's transitions of ``state``, next states as toolkit rows, sorted."""
    return {name: sorted((row_key(task, after), reward, p) for p, after, reward in outcomes)
            for name, outcomes in model.transitions(state).items()}


def mdp_rows(g: GroundMDP, state_id: int) -> dict[str, list[tuple[bytes, float, float]]]:
    """The toolkit MDP's (state, action) rows of one state, in the same form."""
    mdp = g.mdp
    out = {}
    for row in mdp.rows_of(state_id):
        entries = [(g.states[int(mdp.next_state[e])].astype(np.uint64).tobytes(),
                    float(mdp.reward[e]), float(mdp.probability[e])) for e in mdp.entries_of(row)]
        out[mdp.action_names[int(mdp.row_action[row])]] = sorted(entries)
    return out


def task_rows(task: GroundTask, row: np.ndarray) -> dict[str, list[tuple[bytes, float, float]]]:
    """The ground task's applicable actions in one state row and their outcomes, merged by next
    state and reward (the rewards as the task's reward semantics make them)."""
    states = row[None, :]
    out = {}
    for action in task.actions:
        if not action.applicable(states)[0]:
            continue
        merged: dict[tuple[bytes, float], float] = {}
        for outcome in action.outcomes:
            nxt, rew = outcome.apply(states)
            reward = float(rew[0]) + task.step_reward + (
                task.goal_reward if task.is_goal(nxt)[0] else 0.0)
            key = (nxt[0].astype(np.uint64).tobytes(), reward)
            merged[key] = merged.get(key, 0.0) + outcome.probability
        out[action.name] = sorted((k, r, p) for (k, r), p in merged.items() if p > 0)
    return out


def assert_same_rows(ours: dict[str, list[tuple[bytes, float, float]]],
                     theirs: dict[str, list[tuple[bytes, float, float]]], where: str) -> None:
    assert sorted(ours) == sorted(theirs), f"{where}: different applicable actions"
    for name, entries in theirs.items():
        mine = ours[name]
        assert [k for k, _, _ in mine] == [k for k, _, _ in entries], f"{where} {name}: next states"
        assert [r for _, r, _ in mine] == pytest.approx([r for _, r, _ in entries],
                                                        abs=TOLERANCE), f"{where} {name}: rewards"
        assert [p for _, _, p in mine] == pytest.approx([p for _, _, p in entries],
                                                        abs=TOLERANCE), f"{where} {name}: probs"


def assert_same_transitions(g: GroundMDP, model: ReferenceModel, reachable: Reachable,
                            depth: int | None) -> None:
    """Every reference state less than ``depth`` steps away (all if None) is a toolkit state with
    the same goal flag, applicable actions, next states, probabilities and rewards."""
    task = g.task
    ids = {row.astype(np.uint64).tobytes(): i for i, row in enumerate(g.states)}
    assert ids[row_key(task, model.initial_state)] == g.mdp.initial_state == 0
    assert g.mdp.goal is not None  # a grounded MDP knows its goal states
    for state, d in reachable.depth.items():
        if depth is not None and d >= depth:
            continue
        state_id = ids[row_key(task, state)]
        assert bool(g.mdp.goal[state_id]) == model.is_goal(state)
        assert_same_rows(mdp_rows(g, state_id), reference_rows(task, model, state),
                         f"{task.problem.name}, state {g.describe(state_id)}")


def toolkit_value(case: Case, horizon: int, gamma: float) -> float:
    return float(solve(toolkit_mdp(case.id).mdp, gamma, horizon).values[0])


# ---------------------------------------------------------------------- loading and grounding
@pytest.mark.parametrize("case", CASES.values(), ids=lambda c: c.id)
def test_loads_and_grounds_with_the_reward_semantics(case: Case) -> None:
    domain, problem = loaded(case.id)
    task = task_of(case.id)
    model = ReferenceModel(domain, problem)
    assert task.actions
    assert (task.goal_reward, task.step_reward) == (case.goal_reward, case.step_reward)
    assert (model.goal_reward, model.step_reward) == (case.goal_reward, case.step_reward)
    # the ground atoms the toolkit leaves out of its state rows are exactly the static facts
    assert static_part(task, model.initial_state) == {
        (a.predicate, *a.args) for a in task.static_true}
    assert row_key(task, model.initial_state) == task.initial_state.astype(np.uint64).tobytes()


def test_a_state_limit_is_reported_as_a_grounding_error() -> None:
    task = task_of("ippc2006-zenotravel-p02")
    with pytest.raises(GroundingError, match=re.escape("more than 1,000 reachable states")):
        reachable_mdp(task, max_states=1_000)


# ---------------------------------------------------------------------- transitions
@pytest.mark.parametrize("case", SOLVABLE, ids=lambda c: c.id)
def test_mdp_transitions_match_the_reference_near_the_initial_state(case: Case) -> None:
    """Every state within ``transition_depth`` steps: same goal flag, same applicable actions,
    same next states, probabilities and rewards."""
    model, reachable = reference(case.id, case.transition_depth)
    assert_same_transitions(toolkit_mdp(case.id), model, reachable, case.transition_depth)


def test_ground_actions_match_the_reference_on_a_problem_too_large_to_solve() -> None:
    """zenotravel p02 (forall preconditions, a type hierarchy): the ground task's actions, applied
    to the states within two steps, against the reference."""
    case = CASES["ippc2006-zenotravel-p02"]
    task = task_of(case.id)
    model, reachable = reference(case.id, case.transition_depth)
    assert reachable.n_states > 1
    for state, depth in reachable.depth.items():
        if depth >= case.transition_depth:
            continue
        row = np.frombuffer(row_key(task, state), dtype=np.uint64)
        assert_same_rows(task_rows(task, row), reference_rows(task, model, state),
                         f"{case.id}, state {sorted(state)}")


# ---------------------------------------------------------------------- reachable states
@pytest.mark.parametrize("case", SOLVABLE, ids=lambda c: c.id)
def test_reachable_state_count(case: Case) -> None:
    """The pinned counts were confirmed by the reference (the full searches are slow-marked)."""
    g = toolkit_mdp(case.id)
    assert g.mdp.n_states == len(g.states) == case.states
    assert g.mdp.initial_state == 0


def _assert_same_state_space(case: Case, model: ReferenceModel, reachable: Reachable) -> None:
    g = toolkit_mdp(case.id)
    assert reachable.n_states == g.mdp.n_states == case.states
    goals = sum(1 for s in reachable.depth if model.is_goal(s))
    dead_ends = sum(1 for s, t in reachable.successors.items() if not t and not model.is_goal(s))
    assert g.mdp.goal is not None
    assert goals == int(g.mdp.goal.sum())
    assert dead_ends == int((g.mdp.terminal & ~g.mdp.goal).sum())


SMALL = [c for c in SOLVABLE if c.reference_depth is None]
LARGE = [c for c in SOLVABLE if c.reference_depth is not None]
# IPPC-2006 blocksworld p02 and p03 share p01's domain and its 103,120 states; their full
# reference searches (2-4 minutes each) would take the suite past 10 minutes, so they run only
# with STRIPS_FULL_REFERENCE=1.
LARGE_FULL = [c for c in LARGE if os.environ.get("STRIPS_FULL_REFERENCE") == "1"
              or c.id not in ("ippc2006-blocksworld-p02", "ippc2006-blocksworld-p03")]


@pytest.mark.parametrize("case", SMALL, ids=lambda c: c.id)
def test_reachable_states_match_the_reference(case: Case) -> None:
    _assert_same_state_space(case, *reference(case.id, None))


# ---------------------------------------------------------------------- optimal values
@pytest.mark.parametrize(("case", "horizon", "gamma"), [
    pytest.param(case, horizon, gamma, id=f"{case.id}-H{horizon}-gamma{gamma}")
    for case in SOLVABLE for horizon in case.fast_horizons for gamma in GAMMAS])
def test_optimal_value_matches_the_reference(case: Case, horizon: int, gamma: float) -> None:
    model, reachable = reference(case.id, case.reference_depth)
    expected = backward_induction(reachable, horizon, gamma)[model.initial_state]
    assert toolkit_value(case, horizon, gamma) == pytest.approx(expected, abs=TOLERANCE)


@pytest.mark.slow
@pytest.mark.parametrize("case", LARGE_FULL, ids=lambda c: c.id)
def test_large_problems_match_the_reference_in_full(case: Case) -> None:
    """The whole reachable space (not cached: a 10^5-state search holds a lot of memory) and
    the values at the horizons the fast search does not reach."""
    model = ReferenceModel(*loaded(case.id))
    reachable = explore(model)
    _assert_same_state_space(case, model, reachable)
    for horizon in (*case.fast_horizons, *case.slow_horizons):
        for gamma in GAMMAS:
            expected = backward_induction(reachable, horizon, gamma)[model.initial_state]
            assert toolkit_value(case, horizon, gamma) == pytest.approx(
                expected, abs=TOLERANCE), f"H = {horizon}, gamma = {gamma}"


def test_shipped_problem_solved_at_its_own_horizon() -> None:
    case = CASES["shipped-blocksworld-p4"]
    _, problem = loaded(case.id)
    assert problem.horizon == 100
    model, reachable = reference(case.id, case.reference_depth)
    expected = backward_induction(reachable, problem.horizon, 1.0)[model.initial_state]
    assert toolkit_value(case, problem.horizon, 1.0) == pytest.approx(expected, abs=TOLERANCE)


# ---------------------------------------------------------------------- solved by hand
@pytest.mark.parametrize(("case_id", "horizon", "value"), [
    # Three blocks on the table, goal b1 on b2 on b3: four successes of the 0.8-reliable actions,
    # each attempt costing 1; E[min(T, 5)] = 4 + P(T > 4) = 5 - 0.8^4.
    ("shipped-blocksworld-p3", 5, -(5 - 0.8 ** 4)),
    # Go l-1-1 -> l-2-1, load the spare there, -> l-1-2 (change the tyre if flat), -> l-1-3: five
    # steps suffice unless the tyre goes flat on both first moves, 3/4 of 100; ten steps are
    # enough for the all-spares route (l-2-1, l-3-1, l-2-2) to succeed for sure.
    ("ippc2008-triangle-tireworld-p01", 5, 75.0),
    ("ippc2008-triangle-tireworld-p01", 10, 100.0),
    # The goal holds initially: an absorbing state of value 0.
    ("ippc2006-zenotravel-p01", 20, 0.0),
])
def test_values_solved_by_hand(case_id: str, horizon: int, value: float) -> None:
    case = CASES[case_id]
    model, reachable = reference(case.id, case.reference_depth)
    assert backward_induction(reachable, horizon, 1.0)[model.initial_state] == pytest.approx(
        value, abs=TOLERANCE)
    assert toolkit_value(case, horizon, 1.0) == pytest.approx(value, abs=TOLERANCE)


# ---------------------------------------------------------------------- the other language forms
FORMS_DOMAIN = """
(define (domain forms)
  (:requirements :adl :probabilistic-effects :rewards)
  (:types switch lamp - device)
  (:constants master - switch)
  (:predicates (on ?l - lamp) (wired ?s - switch ?l - lamp) (broken ?d - device) (armed))
  (:step-reward -0.5)
  (:action flip
    :parameters (?s - switch)
    :precondition (and (not (broken ?s))
                       (or (exists (?l - lamp) (wired ?s ?l)) (= ?s master)))
    :effect (and (forall (?l - lamp)
                   (when (wired ?s ?l)
                     (and (when (on ?l) (not (on ?l)))
                          (when (not (on ?l)) (and (on ?l) (increase (reward) 1))))))
                 (probabilistic 1/5 (broken ?s)
                                1/2 (probabilistic 1/2 (decrease (reward) 3)))))
  (:action repair
    :parameters (?d - device)
    :precondition (imply (armed) (broken ?d))
    :effect (and (not (broken ?d)) (armed)
                 (probabilistic 0.3 (and (not (armed)) (decrease (reward) 2)))))
  (:action rearm
    :parameters ()
    :precondition (forall (?d - device) (not (broken ?d)))
    :effect (and (not (armed)) (armed))))
"""

FORMS_PROBLEM = """
(define (problem forms-1)
  (:domain forms)
  (:objects s1 s2 - switch l1 l2 l3 - lamp)
  (:init (wired s1 l1) (wired s1 l2) (wired s2 l2) (wired s2 l3) (on l2))
  (:goal (and (forall (?l - lamp) (on ?l)) (not (armed))))
  (:goal-reward 10))
"""


def test_the_forms_the_ippc_files_do_not_use_match_the_reference(tmp_path: Path) -> None:
    """or, imply, exists, forall effects, toggles by ``when`` read in the state before, nested
    probabilistic effects, reward effects, a constant, a subtype, an atom deleted and added."""
    (tmp_path / "domain.pddl").write_text(FORMS_DOMAIN)
    (tmp_path / "p1.pddl").write_text(FORMS_PROBLEM)
    loaded_forms = load(tmp_path / "domain.pddl", tmp_path / "p1.pddl")
    assert loaded_forms.problem is not None
    g = reachable_mdp(ground(loaded_forms.domain, loaded_forms.problem))
    model = ReferenceModel(loaded_forms.domain, loaded_forms.problem)
    reachable = explore(model)
    assert reachable.n_states == g.mdp.n_states == 64
    assert_same_transitions(g, model, reachable, None)
    # one step: flip s1 (or s2) lights one lamp and puts one out: -0.5 + 1 - 3 / 4
    assert backward_induction(reachable, 1, 1.0)[model.initial_state] == pytest.approx(-0.25)
    for horizon in (1, 2, 5):
        for gamma in GAMMAS:
            expected = backward_induction(reachable, horizon, gamma)[model.initial_state]
            assert float(solve(g.mdp, gamma, horizon).values[0]) == pytest.approx(
                expected, abs=TOLERANCE)
