"""Every shipped domain and every problem beside it: loads cleanly, round-trips through the writer,
grounds and solves.

The problems are found by globbing ``domains/*/domain.pddl`` and the ``.pddl`` files beside each
(held-out subfolders included), so a new file is tested without touching this one. The one
problem too big for a quick run (blocksworld p8, 695,417 states) is marked ``slow``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import evaluate_policy, load, solve_problem, write_domain, write_problem
from strips_apprentice.language import parse_text
from strips_apprentice.model import Domain, Problem

ROOT = Path(__file__).resolve().parents[1]
DOMAIN_FILES = sorted((ROOT / "domains").glob("*/domain.pddl"))
SLOW = {"blocksworld/p8"}
REWARD_MDPS = {"wumpus", "sysadmin"}  # domains without a goal
EVALUATE_UP_TO = 100_000  # states; past this the exact re-evaluation is left to tests/planning


def problem_params() -> list[object]:
    params = []
    for domain_file in DOMAIN_FILES:
        folder = domain_file.parent
        for problem_file in sorted(folder.rglob("*.pddl")):
            if problem_file == domain_file:
                continue
            name = f"{folder.name}/{problem_file.relative_to(folder).with_suffix('')}"
            marks = [pytest.mark.slow] if name in SLOW else []
            params.append(pytest.param(domain_file, problem_file, id=name, marks=marks))
    return params


PROBLEMS = problem_params()


def test_the_glob_finds_the_shipped_files() -> None:
    assert {p.parent.name for p in DOMAIN_FILES} == {"blocksworld", "combination-lock", "ferry",
                                                      "gridworld", "sysadmin", "wumpus"}
    assert len(PROBLEMS) >= 10


def load_quietly(domain: Path | str, problem: Path | str | None = None):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a shipped file declares what it uses
        return load(domain, problem)


@pytest.mark.parametrize("domain_file", DOMAIN_FILES, ids=lambda p: p.parent.name)
def test_domain_loads_and_round_trips(domain_file: Path, tmp_path: Path) -> None:
    domain = load_quietly(domain_file).domain
    assert domain.name == domain_file.parent.name
    text = write_domain(domain)
    (again,) = parse_text(text, "<written>")
    assert isinstance(again, Domain)
    assert again == domain
    # the written text is a valid domain file in its own right
    written = tmp_path / "domain.pddl"
    written.write_text(text)
    assert load_quietly(written).domain == domain
    # and writing is stable
    assert write_domain(again) == text


@pytest.mark.parametrize("domain_file, problem_file", PROBLEMS)
def test_problem_loads_round_trips_grounds_and_solves(domain_file: Path, problem_file: Path,
                                                      tmp_path: Path) -> None:
    loaded = load_quietly(domain_file, problem_file)
    problem = loaded.problem
    assert problem is not None and problem.domain_name == loaded.domain.name
    text = write_problem(problem)
    (again,) = parse_text(text, "<written>")
    assert isinstance(again, Problem)
    assert again == problem
    assert write_problem(again) == text
    (tmp_path / "domain.pddl").write_text(write_domain(loaded.domain))
    (tmp_path / "problem.pddl").write_text(text)
    reloaded = load_quietly(tmp_path / "domain.pddl", tmp_path / "problem.pddl")
    assert (reloaded.domain, reloaded.problem) == (loaded.domain, problem)

    report = solve_problem(domain_file, problem_file)
    g = report.ground_mdp
    mdp = g.mdp
    assert mdp.n_states >= 2 and mdp.goal is not None
    if loaded.domain.name in REWARD_MDPS:
        # no goal: rewards are the reward effects alone (tested in tests/grounding)
        assert not mdp.goal.any() and g.task.step_reward == 0.0
    else:
        assert mdp.goal.any() and not mdp.goal[mdp.initial_state]
        # the goal domains charge -1 per step and pay nothing for the goal, but the ferry,
        # which pays only its goal reward (the communications study: values are goal
        # probabilities)
        expected = (10.0, 0.0) if loaded.domain.name == "ferry" else (0.0, -1.0)
        assert (g.task.goal_reward, g.task.step_reward) == expected
        if loaded.domain.name == "ferry":  # the goal reward on entering the goal, else 0
            goal_entry = mdp.goal[mdp.next_state]
            assert np.all(mdp.reward == np.where(goal_entry, 10.0, 0.0))
            assert 0 < report.value <= 10
        else:
            assert np.all(mdp.reward == -1.0)
            assert math.isfinite(report.value) and -report.horizon <= report.value < 0
    assert report.first_action is not None
    # a row's probabilities sum to one
    assert np.allclose(np.add.reduceat(mdp.probability, mdp.row_ptr[:-1]), 1.0)
    if loaded.domain.name == "blocksworld":
        n = len(problem.objects)
        towers = [sum(math.comb(k - 1, j - 1) * math.factorial(k) // math.factorial(j)
                      for j in range(1, k + 1)) if k else 1 for k in range(n + 1)]
        assert mdp.n_states == towers[n] + n * towers[n - 1]  # see tests/grounding
    if mdp.n_states <= EVALUATE_UP_TO:
        exact = evaluate_policy(mdp, report.solution.stages, report.gamma, report.horizon)
        assert exact[mdp.initial_state] == pytest.approx(report.value, abs=1e-9)
