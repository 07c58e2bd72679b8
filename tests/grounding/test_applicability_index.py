"""The successor function's applicability (a key-atom index of the actions, or action by
action where that is cheaper) against each action's own precondition test, row by row."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load
from strips_apprentice.errors import LanguageWarning
from strips_apprentice.grounding import ground, reachable_mdp
from strips_apprentice.grounding.successors import Successors
from strips_apprentice.grounding.task import GroundTask

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"

# preconditions of every shape: a disjunction, only negative literals (a candidate in every row),
# none at all, and a plain conjunction
MIXED = """
(define (domain mixed)
  (:requirements :typing :negative-preconditions :disjunctive-preconditions :probabilistic-effects)
  (:types thing)
  (:predicates (a ?x - thing) (b ?x - thing) (c ?x - thing))
  (:action either :parameters (?x - thing) :precondition (or (a ?x) (b ?x))
    :effect (and (c ?x) (not (a ?x))))
  (:action unless :parameters (?x - thing) :precondition (not (c ?x))
    :effect (probabilistic 0.5 (a ?x) 0.5 (b ?x)))
  (:action anytime :parameters (?x - thing) :effect (probabilistic 0.3 (not (b ?x))))
  (:action both :parameters (?x ?y - thing) :precondition (and (a ?x) (b ?y) (not (c ?y)))
    :effect (and (c ?y) (not (b ?y)))))
(define (problem mixed-3) (:domain mixed) (:objects t1 t2 t3 - thing)
  (:init (a t1) (b t2)) (:goal (and (c t1) (c t2) (c t3))))
"""

CASES = {
    "blocksworld-p5": ("blocksworld", "p5"),
    "gridworld-p4": ("gridworld", "p4"),
    "sysadmin-p4": ("sysadmin", "p4"),
    "wumpus-p5": ("wumpus", "p5"),
    "tire-p02": (FIXTURES / "ippc" / "ippc2008" / "triangle-tireworld" / "p02.pddl", None),
    "exploding": (FIXTURES / "pddlgym" / "explodingblocks" / "domain.pddl",
                  FIXTURES / "pddlgym" / "explodingblocks" / "problem1.pddl"),
}


def task_of(name: str, tmp_path: Path) -> GroundTask:
    if name == "mixed":
        path = tmp_path / "mixed.pddl"
        path.write_text(MIXED, encoding="utf-8")
        domain, problem = path, None
    else:
        domain, problem = CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LanguageWarning)
        loaded = load(domain, problem) if problem is not None else load(domain)
    assert loaded.problem is not None
    return ground(loaded.domain, loaded.problem)


def each_action(task: GroundTask, rows: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """The reference: every action's own test on every row."""
    out = []
    for action_id, action in enumerate(task.actions):
        if action.precondition is False:
            continue
        idx = np.flatnonzero(action.applicable(rows))
        if len(idx):
            out.append((action_id, idx))
    return out


@pytest.mark.parametrize("name", [*CASES, "mixed"])
def test_the_index_finds_exactly_the_applicable_pairs(name: str, tmp_path: Path) -> None:
    task = task_of(name, tmp_path)
    states = reachable_mdp(task).states
    rng = np.random.default_rng(0)
    # reachable states, and rows of random bits (states no search reaches, every atom mixed)
    noise = rng.integers(0, 2**63, size=(64, task.n_words), dtype=np.uint64)
    rows = np.concatenate((states[:2000], noise))
    expected = each_action(task, rows)
    succ = Successors(task)
    r, j = succ._pairs(rows)
    got: dict[int, list[int]] = {}
    for row, position in zip(r.tolist(), j.tolist(), strict=True):
        got.setdefault(int(succ._live[position]), []).append(row)
    assert sorted(got) == [a for a, _ in expected]
    for action_id, idx in expected:
        assert got[action_id] == idx.tolist(), task.actions[action_id].name
    # applicable() on a batch (whichever way it goes) and on a single row agree with it too
    for batch in (rows, rows[:1], rows[:300]):
        listed = [(a, idx.tolist()) for a, idx in succ.applicable(batch)]
        assert listed == [(a, idx.tolist()) for a, idx in each_action(task, batch)]


def test_a_large_grid_tests_only_the_moves_from_the_agents_cell(tmp_path: Path) -> None:
    # 40 x 40: 6,400 ground moves, 4 of them possible in a state: the index is the cheaper way
    from strips_apprentice.generators import GENERATORS

    path = tmp_path / "g40.pddl"
    path.write_text(GENERATORS["gridworld"](40, np.random.default_rng(0)), encoding="utf-8")
    loaded = load("gridworld", path)
    assert loaded.problem is not None
    task = ground(loaded.domain, loaded.problem)
    succ = Successors(task)
    rows = task.initial_state[None, :]
    assert succ._keyed.cost(rows) < len(succ._live)  # far below one call per action
    assert [a for a, _ in succ.applicable(rows)] == [a for a, _ in each_action(task, rows)]


@pytest.mark.parametrize("name", ["blocksworld-p5", "gridworld-p4", "tire-p02",
                                  "tire-p02-step-reward", "exploding", "mixed"])
def test_a_few_rows_expand_one_by_one_as_the_batch_does(
        name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A few rows go through Python one at a time (tasks of plain actions decided by their
    necessary literals: not the mixed one's disjunction), more through numpy: the same rows,
    entries, numbers and dtypes, on reachable states and random rows (dead ends among them:
    the step cost's self-loop where the domain charges one)."""
    from strips_apprentice.grounding import successors

    if name == "tire-p02-step-reward":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LanguageWarning)  # tireworld repeats an init atom
            loaded = load(FIXTURES / "ippc" / "ippc2008" / "triangle-tireworld"
                          / "p02-step-reward.pddl")
        assert loaded.problem is not None
        task = ground(loaded.domain, loaded.problem)
    else:
        task = task_of(name, tmp_path)
    states = reachable_mdp(task).states
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 2**63, size=(40, task.n_words), dtype=np.uint64)
    rows = np.concatenate((states[:400], noise))
    rows = rows[~task.is_goal(rows)]
    succ = Successors(task)
    assert (succ._one_by_one is None) == (name == "mixed")
    for start in range(0, len(rows), 5):
        part = rows[start:start + 5]
        monkeypatch.setattr(successors, "FEW_ROWS", 8)
        few = succ.expand(part)
        monkeypatch.setattr(successors, "FEW_ROWS", 0)
        batched = succ.expand(part)
        for field in ("row_state", "row_action", "row_ptr", "next_rows", "probability",
                      "reward"):
            a, b = getattr(few, field), getattr(batched, field)
            assert a.dtype == b.dtype and a.shape == b.shape, field
            assert np.array_equal(a, b), field
