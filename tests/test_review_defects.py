"""The defects a review of the code found (issue 9, item 4): each test failed before its fix."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import load, solve_problem
from strips_apprentice.agent import Agent, AgentSettings, LearningEnvironment, Teacher
from strips_apprentice.agent.teachers import TeacherSpec
from strips_apprentice.cli import main
from strips_apprentice.errors import InputFileError, PlanningError, ProtocolError
from strips_apprentice.language import load_teacher
from strips_apprentice.planning import StageChanges, solve

ROOT = Path(__file__).resolve().parents[1]

# `a` leads to a state where only `b` applies
TWO_STEPS = """
(define (domain two-steps)
  (:requirements :strips :rewards)
  (:predicates (p) (q) (done))
  (:action b :parameters () :precondition (q) :effect (and (not (q)) (done)
                                                            (decrease (reward) 1)))
  (:action a :parameters () :precondition (p) :effect (and (not (p)) (q) (decrease (reward) 1))))
(define (problem two-steps-1) (:domain two-steps) (:init (p)) (:goal (done)) (:goal-reward 10))
"""


def test_the_default_teacher_is_found_after_a_change_of_directory(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    loaded = load("blocksworld", "p3")  # its display path is relative to ROOT
    monkeypatch.chdir(tmp_path)
    assert load_teacher(None, loaded).name == "half-unreliable"


def test_bare_pytest_collects_the_modules_that_import_tests() -> None:
    """The `pytest` script puts no directory on sys.path (``python -P``), unlike
    ``python -m pytest``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    code = ("import sys, pytest; sys.exit(pytest.main(['--collect-only', '-q', "
            "'-p', 'no:cacheprovider', 'tests/test_ippc.py', 'tests/planning']))")
    done = subprocess.run([sys.executable, "-P", "-c", code], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "ERROR" not in done.stdout and "ModuleNotFoundError" not in done.stdout


def test_a_horizon_that_is_not_whole_is_refused() -> None:
    mdp = solve_problem("blocksworld", "p3").ground_mdp.mdp
    with pytest.raises(PlanningError, match="whole number"):
        solve(mdp, 1.0, 2.5)
    assert math.isfinite(solve(mdp, 1.0, 2).values[0])


@pytest.fixture(scope="module")
def two_steps(tmp_path_factory: pytest.TempPathFactory) -> LearningEnvironment:
    path = tmp_path_factory.mktemp("two-steps") / "task.pddl"
    path.write_text(TWO_STEPS)
    loaded = load(path)
    assert loaded.problem is not None
    return LearningEnvironment(loaded.domain, loaded.problem, gamma=1.0, horizon=5)


def _state_where(env: LearningEnvironment, text: str) -> int:
    for s in range(len(env.states)):
        if " ".join(map(str, env.task.true_atoms(env.states[s]))) == text:
            return s
    raise AssertionError(text)


def test_a_teacher_asked_in_a_terminal_state_says_so(two_steps: LearningEnvironment) -> None:
    teacher = Teacher(two_steps, TeacherSpec("best", "two-steps"))
    rng = np.random.default_rng(0)
    assert two_steps.task.actions[teacher.act(0, 2, rng)].schema == "a"
    goal = _state_where(two_steps, "(done)")
    with pytest.raises(ProtocolError, match="no action in state"):
        teacher.act(goal, 5, rng)


def test_a_restricted_teacher_never_takes_a_forbidden_action(
        two_steps: LearningEnvironment) -> None:
    """Where only forbidden schemas apply, it attempts an allowed one (nothing happens): the
    documented rule; it is never given a forbidden action's row."""
    teacher = Teacher(two_steps, TeacherSpec("only-a", "two-steps", actions=("a",)))
    rng = np.random.default_rng(0)
    only_b = _state_where(two_steps, "(q)")
    for state in (0, only_b):
        assert two_steps.task.actions[teacher.act(state, 2, rng)].schema == "a"
    assert teacher.value() == pytest.approx(-1.0)  # one step of a, then stuck
    # a rejected row is refused, not taken: force the planner's choice to a forbidden row
    b_row = two_steps.layout.row_of(np.array([only_b]), np.array([0]))[0]
    forced = teacher.stage(1).copy()
    forced[only_b] = b_row
    teacher.policy = StageChanges(teacher._without_forbidden(forced))
    with pytest.raises(ProtocolError, match="may use only a"):
        teacher.act(only_b, 5, rng)


def test_the_agent_acts_from_its_plan_not_from_a_missing_model(
        two_steps: LearningEnvironment) -> None:
    agent = Agent(two_steps, AgentSettings.preset("kwik-mbp"))
    solution = agent.plan()
    assert solution.stages is not None
    assert agent.model is not None
    # the plan is on the compact model (its duplicate rows merged): the last row of state 0
    row = int(agent.model.state_ptr[1]) - 1
    action = int(agent.model.row_action[row])
    solution.stages[:, 0] = row  # the plan says: that row's action in state 0
    assert agent.act(0, 2) == action
    agent.model = None  # e.g. a model dropped to save memory: the plan still says what to do
    assert agent.act(0, 2) == action


@pytest.mark.parametrize("command", ["solve", "learn"])
def test_a_domain_without_a_problem_lists_the_shipped_problems(
        command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(InputFileError, match=r"p3, p4, p5"):
        solve_problem("blocksworld")
    assert main([command, "blocksworld"]) == 1
    assert "name one of its problems too: p3, p4, p5, p6, p7, p8" in capsys.readouterr().err


def test_main_restores_the_warning_printer(capsys: pytest.CaptureFixture[str]) -> None:
    before = warnings.showwarning
    assert main(["check", "blocksworld", "p3"]) == 0
    assert warnings.showwarning is before
    assert main(["check", "no-such-domain"]) == 1
    assert warnings.showwarning is before
