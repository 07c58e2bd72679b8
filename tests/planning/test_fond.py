"""Strong and strong-cyclic planning (planning/fond.py) on the FOND files of the fixtures and on
hand-built cases, checked against independent definitions: MAXPROB (a strong-cyclic solution
exists iff the goal can be reached with probability 1 when every branch has positive
probability), a minimax value iteration for the worst case, and the policy graph itself."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import ArrayMDP, PlanningError, ground, load, reachable_mdp, solve
from strips_apprentice.cli import main
from strips_apprentice.planning.fond import UNSOLVED, strong_cyclic_plan
from strips_apprentice.planning.ssp import DeadEnds

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
PDDL_PACKAGE = FIXTURES / "corpus" / "pddl-package"
GAMBLE = FIXTURES / "fond" / "gamble-or-walk.pddl"
FOND_FILES = {
    "triangle-tireworld": (PDDL_PACKAGE / "triangle-tireworld" / "domain.pddl",
                           PDDL_PACKAGE / "triangle-tireworld" / "p01.pddl"),
    "blocksworld-fond": (PDDL_PACKAGE / "blocksworld_fond" / "domain.pddl",
                         PDDL_PACKAGE / "blocksworld_fond" / "p01.pddl"),
    "coin": (FIXTURES / "bad" / "warnings" / "oneof-equal-probabilities.pddl", None),
    "gamble-or-walk": (GAMBLE, None),
}
# what s0 has: the triangle's spare tyres make it safe; in this blocks world a failed puton
# leaves its target unclear for ever (the file's own effect), so the environment can force a
# dead end (MAXPROB: 1/2); the coin may come up tails for ever
EXPECTED = {"triangle-tireworld": "strong", "blocksworld-fond": "none", "coin": "strong-cyclic",
            "gamble-or-walk": "strong"}


def ground_mdp(name: str) -> ArrayMDP:
    domain, problem = FOND_FILES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # oneof read as 1/n, said once per file
        loaded = load(domain, problem)
    return reachable_mdp(ground(loaded.domain, loaded.require_problem())).mdp


def minimax_steps(mdp: ArrayMDP) -> np.ndarray:
    """W(s) = 0 at goals, else min over actions of max over outcomes of 1 + W(s'), by value
    iteration from W = inf (at most S sweeps)."""
    worst = np.where(mdp.goal, 0.0, math.inf)
    for _ in range(mdp.n_states + 1):
        new = worst.copy()
        for s in np.flatnonzero(~mdp.goal):
            options = [max(1 + worst[mdp.next_state[e]] for e in mdp.entries_of(r)
                           if mdp.probability[e] > 0) for r in mdp.rows_of(s)]
            new[s] = min(options, default=math.inf)
        if np.array_equal(new, worst):
            return worst
        worst = new
    raise AssertionError("no fixpoint")


def check_policy_graph(mdp: ArrayMDP, policy: np.ndarray, start: int) -> None:
    """From ``start``, every state the policy can reach (any branch) is a goal or acts, and the
    goal stays reachable from each of them along the policy's own rows."""
    seen, stack, edges = {start}, [start], {}
    while stack:
        s = stack.pop()
        if mdp.goal[s]:
            continue
        row = int(policy[s])
        assert row >= 0 and row in mdp.rows_of(s), f"state {s} has no action of its own"
        edges[s] = {int(mdp.next_state[e]) for e in mdp.entries_of(row) if mdp.probability[e] > 0}
        for t in edges[s] - seen:
            seen.add(t)
            stack.append(t)
    good = {s for s in seen if mdp.goal[s]}
    changed = True
    while changed:
        changed = False
        for s, targets in edges.items():
            if s not in good and targets & good:
                good.add(s)
                changed = True
    assert good == seen, f"no path to the goal under the policy from {sorted(seen - good)}"


@pytest.mark.parametrize("name", list(FOND_FILES))
def test_fond_files(name: str) -> None:
    mdp = ground_mdp(name)
    plan = strong_cyclic_plan(mdp)
    assert plan.kind(mdp.initial_state) == EXPECTED[name]
    maxprob = solve(mdp, 1.0, math.inf, dead_ends=DeadEnds("maxprob")).goal_probability
    assert np.array_equal(plan.strong_cyclic, maxprob > 1 - 1e-6)
    worst = minimax_steps(mdp)
    assert np.array_equal(np.where(plan.worst_case_steps == UNSOLVED, math.inf,
                                   plan.worst_case_steps), worst)
    for s in np.flatnonzero(plan.strong_cyclic):
        check_policy_graph(mdp, plan.policy, int(s))
    assert np.all(plan.policy[~plan.strong_cyclic] == -1)


def test_equal_probabilities_gamble_where_strong_cyclic_walks(
        capsys: pytest.CaptureFixture[str]) -> None:
    # the file's comment works the numbers out: gambling 49 against walking 39
    assert main(["solve", str(GAMBLE), "--format", "json"]) == 0
    equal = json.loads(capsys.readouterr().out)
    assert equal["value"] == pytest.approx(49.0) and equal["first_action"] == "(gamble p0)"
    assert main(["solve", str(GAMBLE), "--planner", "strong-cyclic", "--format", "json",
                 "--simulate", "50"]) == 0
    fond = json.loads(capsys.readouterr().out)
    assert fond["solution"] == "strong" and fond["worst_case_steps"] == 7
    assert fond["first_action"] == "(walk p0 p1)"
    assert fond["goal_rate"] == 1.0 and fond["mean_steps"] == 7.0


def test_the_text_report_says_what_s0_has(capsys: pytest.CaptureFixture[str]) -> None:
    domain, problem = FOND_FILES["blocksworld-fond"]
    assert main(["solve", str(domain), str(problem), "--planner", "strong-cyclic"]) == 0
    out = capsys.readouterr().out
    assert "no strong-cyclic solution" in out and "first action: none" in out
    coin, _ = FOND_FILES["coin"]
    assert main(["solve", str(coin), "--planner", "strong-cyclic"]) == 0
    assert "strong-cyclic solution: the goal is reached whatever the branches" in \
        capsys.readouterr().out


def test_a_zero_probability_branch_is_no_choice_of_the_environment() -> None:
    # 0 -a-> goal 1 surely (a dead end 2 listed with probability 0); b risks the dead end
    mdp = ArrayMDP.from_table({0: {"a": [(1.0, 1, 0.0), (0.0, 2, 0.0)],
                                   "b": [(0.9, 1, 5.0), (0.1, 2, 0.0)]}}, n_states=3)
    mdp = replace(mdp, goal=np.array([False, True, False]))
    plan = strong_cyclic_plan(mdp)
    assert plan.kind(0) == "strong" and mdp.action_names[mdp.row_action[plan.policy[0]]] == "a"
    assert plan.kind(2) == "none" and plan.policy[2] == -1


def test_goal_states_are_required() -> None:
    mdp = ArrayMDP.from_table({0: {"a": [(1.0, 1, 0.0)]}})
    with pytest.raises(PlanningError, match="goal states"):
        strong_cyclic_plan(mdp)
    with pytest.raises(PlanningError, match="flags for 2 states"):
        strong_cyclic_plan(mdp, goal=np.array([True]))


def test_solve_problem_takes_the_fond_route() -> None:
    """``solve_problem(..., planner="strong-cyclic")`` plans the reachable MDP's outcome graph,
    as :func:`strong_cyclic_plan` does on it, and reports s0's answer."""
    from strips_apprentice.solving import solve_problem

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # oneof read as 1/n
        report = solve_problem(GAMBLE, planner="strong-cyclic")
        loaded = load(GAMBLE)
        mdp = reachable_mdp(ground(loaded.domain, loaded.require_problem())).mdp
    plan = strong_cyclic_plan(mdp)
    assert report.fond is not None and report.planner == "strong-cyclic"
    assert np.array_equal(report.fond.policy, plan.policy)
    assert report.fond_kind == plan.kind(mdp.initial_state) == "strong"
    assert report.worst_case_steps == 7 and report.first_action == "(walk p0 p1)"
    rollouts = report.simulate(20, np.random.default_rng(0))
    assert rollouts.goal_rate == 1.0
