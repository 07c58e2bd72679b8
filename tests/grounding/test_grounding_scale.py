"""Grounding that scales with the problem: bindings counted before any is built, a bound on
ground actions that refuses at once, and the once-per-schema expansion of effects equal to the
general one."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import GroundingError, ground, load
from strips_apprentice.generators import GENERATORS
from strips_apprentice.grounding import grounder
from strips_apprentice.grounding.grounder import _Grounder
from strips_apprentice.grounding.task import Change, Outcome
from strips_apprentice.language import Loaded

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"
IPC = FIXTURES / "corpus" / "ipc"

TASKS = [
    *[(IPC / d / "domain.pddl", IPC / d / "task01.pddl") for d in
      ("blocks", "depot", "gripper", "logistics", "miconic", "rovers", "satellite", "zenotravel")],
    *[(FIXTURES / "corpus" / "pddlgym" / d / "domain.pddl", None) for d in
      ("hanoi", "tireworld", "elevator", "explodingblocks")],
    ("blocksworld", "p5"), ("gridworld", "p4"), ("combination-lock", "p8"),
    (FIXTURES / "corpus" / "written" / "sysadmin-p01.pddl", None),
]


def loaded(domain: Path | str, problem: Path | str | None) -> Loaded:
    """The task, with the problem file beside the domain's (the first by name) if none given."""
    if problem is None and isinstance(domain, Path) and domain.name == "domain.pddl":
        problem = sorted(p for p in domain.parent.glob("*.pddl") if p != domain)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # requirements the corpus files leave out
        result = load(domain, problem)
    assert result.problem is not None
    return result


def task_id(task: tuple[Path | str, Path | str | None]) -> str:
    domain, problem = task
    name = domain.parent.name if isinstance(domain, Path) and domain.name == "domain.pddl" \
        else Path(str(domain)).stem
    return f"{name}-{Path(str(problem)).stem}" if problem else name


@pytest.mark.parametrize("task", TASKS, ids=task_id)
def test_count_is_the_number_of_bindings_and_stops_at_the_limit(
        task: tuple[Path | str, Path | str | None]) -> None:
    lt = loaded(*task)
    g = _Grounder(lt.domain, lt.problem)
    for action in lt.domain.actions:
        n = len(list(g.bindings(action)))
        assert g.count(action, 10**12) == (n, True), action.name
        for limit in {n - 1, n // 2} - {-1}:  # exact (the typed product) or stopped past it
            assert g.count(action, limit) in {(n, True), (limit + 1, False)}, action.name


@pytest.mark.parametrize("task", TASKS, ids=task_id)
def test_small_products_filtered_give_the_joins_rows_in_its_order(
        task: tuple[Path | str, Path | str | None], monkeypatch: pytest.MonkeyPatch) -> None:
    """Below SMALL_PRODUCT the typed product is filtered row by row; above it the static join
    runs: both give the same rows in the same order, on every action schema."""
    lt = loaded(*task)
    monkeypatch.setattr(grounder, "SMALL_PRODUCT", 0)
    joined = {a.name: _Grounder(lt.domain, lt.problem).bindings(a) for a in lt.domain.actions}
    monkeypatch.setattr(grounder, "SMALL_PRODUCT", 10**12)
    filtered = {a.name: _Grounder(lt.domain, lt.problem).bindings(a)
                for a in lt.domain.actions}
    assert filtered == joined
    assert any(rows for rows in joined.values())


@pytest.mark.parametrize("task", TASKS, ids=task_id)
def test_effects_expanded_once_per_schema_equal_the_general_expansion(
        task: tuple[Path | str, Path | str | None], monkeypatch: pytest.MonkeyPatch) -> None:
    """The template of effects without ``when``/``forall`` against the binding-by-binding
    expansion, on every ground action: precondition, joint outcomes, parts."""
    lt = loaded(*task)
    fast = ground(lt.domain, lt.problem)
    monkeypatch.setattr(grounder, "unguarded_leaves", lambda *_: None)
    slow = ground(lt.domain, lt.problem)
    assert fast.atoms == slow.atoms
    assert len(fast.actions) == len(slow.actions)

    def change(c: Change) -> tuple[object, ...]:
        guard = None if c.condition is None else (c.condition.pos_bits, c.condition.neg_bits)
        return (guard, c.add_bits, c.delete_bits, c.reward, c.terms, c.add.tobytes(),
                c.delete.tobytes())

    def outcomes(os: tuple[Outcome, ...] | None) -> object:
        return None if os is None else [(o.probability, [change(c) for c in o.changes])
                                        for o in os]

    for a, b in zip(fast.actions, slow.actions, strict=True):
        assert a.name == b.name
        assert outcomes(a.outcomes) == outcomes(b.outcomes), a.name
        assert [(p.guard if isinstance(p.guard, bool) else p.guard.literals(), p.lifted,
                 outcomes(p.outcomes)) for p in a.parts] == \
               [(p.guard if isinstance(p.guard, bool) else p.guard.literals(), p.lifted,
                 outcomes(p.outcomes)) for p in b.parts], a.name


def blocksworld_file(tmp_path: Path, size: int) -> Path:
    path = tmp_path / f"b{size}.pddl"
    path.write_text(GENERATORS["blocksworld"](size, np.random.default_rng(0)))
    return path


def test_too_many_ground_actions_refused_before_any_is_built(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    lt = loaded("blocksworld", blocksworld_file(tmp_path, 1000))

    def no_building(*_: object) -> None:
        raise AssertionError("bindings were built")

    monkeypatch.setattr(_Grounder, "bindings", no_building)
    with pytest.raises(GroundingError) as error:
        ground(lt.domain, lt.problem)
    message = str(error.value)
    assert "more than 2,000,000 ground actions" in message
    assert "--max-actions" in message and "'pickup' (line 19 of the domain)" in message
    # pickup ?x - block ?from - location, x != from: 1000 * 1001 - 1000, counted exactly
    assert "alone has 1,000,000" in message
    with pytest.raises(GroundingError, match="alone has more than 9;"):
        grid = loaded("gridworld", "p4")
        ground(grid.domain, grid.problem, max_actions=9)


def test_the_bound_is_a_parameter(tmp_path: Path) -> None:
    lt = loaded("blocksworld", blocksworld_file(tmp_path, 40))
    task = ground(lt.domain, lt.problem, max_actions=4 * 40 * 41)
    assert len(task.actions) <= 4 * 40 * 41
    with pytest.raises(GroundingError):
        ground(lt.domain, lt.problem, max_actions=len(task.actions) - 1)


def test_solve_refuses_a_huge_problem_at_once(tmp_path: Path) -> None:
    """Before the count, 1,500 blocks (9 M bindings) built two million ground actions
    for minutes before the error; now the count refuses it before grounding."""
    path = blocksworld_file(tmp_path, 1500)
    result = subprocess.run([sys.executable, "-m", "strips_apprentice", "solve", "blocksworld",
                             str(path)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, result.stderr
    assert "more than 2,000,000 ground actions" in result.stderr
    assert "alone has 2,250,000" in result.stderr and "--max-actions" in result.stderr
    assert "Traceback" not in result.stderr
    small = subprocess.run([sys.executable, "-m", "strips_apprentice", "solve", "blocksworld",
                            "p3", "--max-actions", "5"], cwd=ROOT, capture_output=True,
                           text=True, timeout=120)
    assert small.returncode == 1 and "more than 5 ground actions" in small.stderr
    bad = subprocess.run([sys.executable, "-m", "strips_apprentice", "solve", "blocksworld",
                          "p3", "--max-actions", "0"], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2


def test_generated_gridworld_grounds_one_action_per_cell_and_direction(tmp_path: Path) -> None:
    """Size 40 took 54 s to ground before the binding order and the once-per-schema effects."""
    size = 30
    path = tmp_path / "grid.pddl"
    path.write_text(GENERATORS["gridworld"](size, np.random.default_rng(0)))
    lt = loaded("gridworld", path)
    task = ground(lt.domain, lt.problem)
    assert len(task.actions) == 4 * size * size
    assert len(task.atoms) == size * size
    assert {a.schema for a in task.actions} == {"move-north", "move-south", "move-east",
                                                "move-west"}
    for action in task.actions[:: size]:
        assert action.outcomes is not None
        assert sum(o.probability for o in action.outcomes) == pytest.approx(1.0)
        cell = task.state_of([task.atoms[task.bit_of[a]] for a in task.atoms
                              if a.args == (action.args[0],)])
        assert action.applicable(cell[None, :])[0]
