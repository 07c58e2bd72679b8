"""Stochastic shortest paths (gamma = 1, infinite horizon) and their dead-end rules, on MDPs
solved by hand, on the shipped blocksworld and on IPPC-2006 blocksworld p01 with a step cost
(mdp-lib's V*(s0) = -19.44444444)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from strips_apprentice import ArrayMDP, evaluate_policy, solve, solve_problem
from strips_apprentice.planning.ssp import DeadEnds, ssp_value_iteration

ROOT = Path(__file__).resolve().parents[2]
BW06 = ROOT / "tests" / "fixtures" / "ippc" / "ippc2006" / "blocksworld"


def gamble_or_detour() -> ArrayMDP:
    # 0: "gamble" pays -1 and reaches the goal (1) or a dead end (2) with 1/2 each; "detour"
    # pays -10 and reaches the goal. The dead end keeps paying -1 per step (a self-loop).
    return ArrayMDP.from_table({
        0: {"gamble": [(0.5, 1, -1.0), (0.5, 2, -1.0)], "detour": [(1.0, 1, -10.0)]},
        2: {"stuck": [(1.0, 2, -1.0)]},
    }, n_states=3)


def action_of(mdp: ArrayMDP, row: int) -> str:
    return mdp.action_names[mdp.row_action[row]]


@pytest.mark.parametrize("penalty, best, value", [
    # Q(gamble) = -1 + 0.5 * (-D): below -10 for D = 500, above it for D = 10
    (500.0, "detour", -10.0), (10.0, "gamble", -6.0)])
def test_the_dead_end_penalty(penalty: float, best: str, value: float) -> None:
    mdp = gamble_or_detour()
    solution = ssp_value_iteration(mdp, 1e-9, DeadEnds("penalty", penalty))
    assert solution.values[2] == pytest.approx(-penalty)  # give up at cost D
    assert action_of(mdp, solution.policy[0]) == best
    assert solution.values[0] == pytest.approx(value)


def test_maxprob_then_cost_takes_the_sure_route() -> None:
    mdp = dataclasses.replace(gamble_or_detour(), goal=np.array([False, True, False]))
    solution = ssp_value_iteration(mdp, 1e-9, DeadEnds("maxprob"))
    assert action_of(mdp, solution.policy[0]) == "detour"  # P = 1 against 1/2
    assert solution.values[0] == pytest.approx(-10.0)
    assert solution.goal_probability is not None
    assert solution.goal_probability.tolist() == pytest.approx([1.0, 1.0, 0.0])
    assert solution.values[2] == -math.inf


def test_maxprob_then_cost_conditions_on_reaching_the_goal() -> None:
    # both actions reach the goal (1) with 1/2, else a terminal non-goal state (2); given the
    # goal is reached, "cheap" has cost 1 and "dear" 5
    mdp = ArrayMDP.from_table({0: {"cheap": [(0.5, 1, -1.0), (0.5, 2, -1.0)],
                                   "dear": [(0.5, 1, -5.0), (0.5, 2, -5.0)]}}, n_states=3)
    mdp = dataclasses.replace(mdp, goal=np.array([False, True, False]))
    solution = ssp_value_iteration(mdp, 1e-9, DeadEnds("maxprob"))
    assert solution.goal_probability is not None
    assert solution.goal_probability[0] == pytest.approx(0.5)
    assert action_of(mdp, solution.policy[0]) == "cheap"
    assert solution.values[0] == pytest.approx(-1.0)


def test_residual_bound_of_undiscounted_value_iteration() -> None:
    # |V(s0) - V_pi(s0)| <= epsilon * N_pi(s0), N_pi the expected steps of the greedy policy
    report = solve_problem("blocksworld", "p5", gamma=1.0, horizon=math.inf, planner="vi",
                           epsilon=1e-3)
    mdp, solution = report.ground_mdp.mdp, report.solution
    exact = evaluate_policy(mdp, solution.policy, 1.0, math.inf)
    steps = -evaluate_policy(dataclasses.replace(mdp, reward=-np.ones(mdp.n_entries)),
                             solution.policy, 1.0, math.inf)
    assert abs(solution.values[0] - exact[0]) <= 1e-3 * steps[0]
    assert solution.values[0] >= exact[0]  # costs only: V stays an upper bound
    assert report.value == pytest.approx(-7.5, abs=1e-2)  # 6 moves of 1.25 attempts


def test_ssp_equals_the_long_horizon_limit_on_the_shipped_blocksworld() -> None:
    report = solve_problem("blocksworld", "p4", gamma=1.0, horizon=math.inf, planner="vi",
                           epsilon=1e-10)
    long = solve(report.ground_mdp.mdp, 1.0, 400)
    assert report.value == pytest.approx(long.value(0), abs=1e-8)
    assert report.value == pytest.approx(-10.0, abs=1e-8)


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["vi", "lao", "lrtdp"])
# the original file with one line added, (:step-reward -1), and no :rewards declared
@pytest.mark.filterwarnings("ignore:.*a step reward used without declaring")
def test_ippc2006_blocksworld_p01_with_a_step_cost(planner: str) -> None:
    report = solve_problem(BW06 / "domain-step-reward.pddl", BW06 / "p01.pddl", gamma=1.0,
                           horizon=math.inf, planner=planner, epsilon=1e-8)
    assert report.value == pytest.approx(-19.44444444, abs=1e-6)  # mdp-lib's value
    if planner == "lao":
        assert report.search is not None
        assert report.search.states_expanded < 103_120 / 5
