"""Planners on MDPs small enough to solve by hand, written as Gymnasium-style tables.

Every expected value below is derived in the comment next to it; none is copied from the planner.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from strips_apprentice import (
    ArrayMDP,
    PlanningError,
    backward_induction,
    evaluate_policy,
    solve,
    value_iteration,
)
from strips_apprentice.planning import bellman_backup, state_max


def row_of(mdp: ArrayMDP, state: int, action: str) -> int:
    """The row of ``action`` in ``state`` (rows are found by name, not by position)."""
    for row in mdp.rows_of(state):
        if mdp.action_names[mdp.row_action[row]] == action:
            return row
    raise LookupError(f"state {state} has no action {action}")


# ---------------------------------------------------------------------- closed-form values
def two_state_chain(r0: float, r1: float) -> ArrayMDP:
    # 0 -> 1 -> 0 -> ... with reward r0 when leaving 0 and r1 when leaving 1
    return ArrayMDP.from_table({0: {"next": [(1.0, 1, r0)]}, 1: {"next": [(1.0, 0, r1)]}})


@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.9, 0.99])
def test_chain_with_equal_rewards_is_worth_r_over_one_minus_gamma(gamma: float) -> None:
    r = 2.5
    mdp = two_state_chain(r, r)
    solution = solve(mdp, gamma, math.inf, epsilon=1e-9)
    # V = r + gamma V  =>  V = r / (1 - gamma), in both states
    assert solution.values == pytest.approx([r / (1 - gamma)] * 2, abs=1e-8)
    assert evaluate_policy(mdp, solution.policy, gamma) == pytest.approx(
        [r / (1 - gamma)] * 2, abs=1e-12)


@pytest.mark.parametrize("gamma", [0.3, 0.9])
def test_chain_with_alternating_rewards(gamma: float) -> None:
    r0, r1 = 1.0, -3.0
    mdp = two_state_chain(r0, r1)
    # V0 = r0 + g V1, V1 = r1 + g V0  =>  V0 = (r0 + g r1) / (1 - g^2), V1 = (r1 + g r0) / (1 - g^2)
    expected = [(r0 + gamma * r1) / (1 - gamma**2), (r1 + gamma * r0) / (1 - gamma**2)]
    assert solve(mdp, gamma, epsilon=1e-10).values == pytest.approx(expected, abs=1e-9)
    # finite horizon H: the first H rewards r0, r1, r0, ... discounted
    for horizon in range(6):
        by_hand = sum(gamma**t * (r0 if t % 2 == 0 else r1) for t in range(horizon))
        assert backward_induction(mdp, horizon, gamma).values[0] == pytest.approx(by_hand)


# ---------------------------------------------------------------------- safe versus risky
def safe_or_risky() -> ArrayMDP:
    # state 0: "safe" pays 1 and ends; "risky" pays nothing now and leads to state 1, where a coin
    # flip pays 4 or 0 and ends. Q(0, safe) = 1 and Q(0, risky) = gamma * (0.5 * 4) = 2 gamma:
    # the optimum flips at gamma = 1/2.
    return ArrayMDP.from_table({
        0: {"safe": [(1.0, 2, 1.0)], "risky": [(1.0, 1, 0.0)]},
        1: {"flip": [(0.5, 2, 4.0), (0.5, 2, 0.0)]},
    })


@pytest.mark.parametrize("gamma, best, value", [
    (0.2, "safe", 1.0), (0.4, "safe", 1.0), (0.6, "risky", 1.2), (0.9, "risky", 1.8)])
def test_the_optimum_flips_with_the_discount(gamma: float, best: str, value: float) -> None:
    mdp = safe_or_risky()
    for solution in (solve(mdp, gamma, math.inf, epsilon=1e-9), backward_induction(mdp, 2, gamma)):
        assert mdp.action_names[mdp.row_action[solution.policy[0]]] == best
        assert solution.values[0] == pytest.approx(value, abs=1e-8)
        assert solution.values[1] == pytest.approx(2.0, abs=1e-8)
        assert solution.q_values[row_of(mdp, 0, "safe")] == pytest.approx(1.0)
        assert solution.q_values[row_of(mdp, 0, "risky")] == pytest.approx(2 * gamma)


def test_a_one_step_horizon_never_takes_the_risk() -> None:
    # with one step to go the delayed reward of "risky" is out of reach, whatever gamma
    solution = backward_induction(safe_or_risky(), 1, gamma=1.0)
    assert solution.values[0] == 1.0
    assert solution.policy[0] == row_of(safe_or_risky(), 0, "safe")


# ---------------------------------------------------------------------- non-stationary optimum
def stay_or_go() -> ArrayMDP:
    # state 0: "stay" pays 1 and stays; "go" pays 0 and moves to state 1, where "collect" pays 5
    # and ends (state 2 is terminal).
    return ArrayMDP.from_table({
        0: {"stay": [(1.0, 0, 1.0)], "go": [(1.0, 1, 0.0)]},
        1: {"collect": [(1.0, 2, 5.0)]},
    })


def test_finite_horizon_policy_depends_on_steps_to_go() -> None:
    mdp = stay_or_go()
    stay, go, collect = row_of(mdp, 0, "stay"), row_of(mdp, 0, "go"), row_of(mdp, 1, "collect")
    # By hand, with k steps to go (gamma = 1):
    #   V_1(0) = max(stay 1 + V_0 = 1, go 0 + V_0(1) = 0) = 1                     -> stay
    #   V_2(0) = max(stay 1 + V_1(0) = 2, go 0 + V_1(1) = 5) = 5                  -> go
    #   V_k(0) = max(stay 1 + V_{k-1}(0) = k + 3, go 5) = k + 3 for k >= 3        -> stay
    # and V_k(1) = 5 for every k >= 1. Collecting at the last moment is best, so the optimal
    # policy is non-stationary and the values never converge.
    horizon = 6
    solution = backward_induction(mdp, horizon, gamma=1.0)
    assert solution.stages is not None
    assert solution.stages.shape == (horizon, 3)
    expected_state0 = [stay, go, stay, stay, stay, stay]
    assert solution.stages[:, 0].tolist() == expected_state0
    assert solution.stages[:, 1].tolist() == [collect] * horizon
    assert solution.stages[:, 2].tolist() == [-1] * horizon
    assert solution.values.tolist() == [horizon + 3, 5.0, 0.0]
    assert solution.iterations == horizon
    assert np.array_equal(solution.policy, solution.stages[-1])
    for k in range(1, horizon + 1):
        assert solution.policy_at(k)[0] == expected_state0[k - 1]
        assert backward_induction(mdp, k).values[0] == (1 if k == 1 else k + 3)
    # the stages are exactly optimal when evaluated, and no stationary policy matches them
    assert evaluate_policy(mdp, solution.stages, 1.0, horizon).tolist() == [horizon + 3, 5, 0]
    for first in (stay, go):
        stationary = np.array([first, collect, -1], dtype=np.int64)
        assert evaluate_policy(mdp, stationary, 1.0, horizon)[0] < horizon + 3


def test_discounting_changes_the_finite_horizon_policy() -> None:
    mdp = stay_or_go()
    # gamma = 0.1: "go" with 2 steps to go is worth 0.1 * 5 = 0.5 < stay 1 + 0.1 * 1 = 1.1;
    # staying is best at every stage, V_2(0) = 1.1, V_3(0) = 1 + 0.1 * 1.1 = 1.11
    solution = backward_induction(mdp, 3, gamma=0.1)
    assert solution.stages is not None
    assert solution.stages[:, 0].tolist() == [row_of(mdp, 0, "stay")] * 3
    assert solution.values[0] == pytest.approx(1.11)


def test_backward_induction_stops_once_the_values_stop_changing() -> None:
    mdp = safe_or_risky()
    solution = backward_induction(mdp, 50, gamma=1.0)
    # V_1 = (1, 2, 0), V_2 = (2, 2, 0) = V_3: the third backup changes nothing
    assert solution.iterations == 3
    assert solution.values.tolist() == [2.0, 2.0, 0.0]
    assert solution.stages is not None and len(solution.stages) == 3
    # past the stored stages the last one applies
    assert np.array_equal(solution.policy_at(50), solution.stages[-1])
    assert evaluate_policy(mdp, solution.stages, 1.0, 50).tolist() == [2.0, 2.0, 0.0]


def test_horizon_zero_is_worth_nothing() -> None:
    solution = backward_induction(stay_or_go(), 0)
    assert solution.values.tolist() == [0.0, 0.0, 0.0]
    assert solution.policy.tolist() == [-1, -1, -1]


# ---------------------------------------------------------------------- terminal states
def test_terminal_states_are_worth_zero_and_have_no_action() -> None:
    # state 1 is missing from the table and state 3 only exists through n_states: both terminal
    mdp = ArrayMDP.from_table({0: {"a": [(0.5, 1, 1.0), (0.5, 2, 0.0)]},
                               2: {"a": [(1.0, 0, 2.0)]}}, n_states=4)
    assert mdp.terminal.tolist() == [False, True, False, True]
    for solution in (solve(mdp, 0.9), backward_induction(mdp, 7, 0.9)):
        assert solution.values[1] == 0.0 and solution.values[3] == 0.0
        assert solution.policy[1] == -1 and solution.policy[3] == -1
    # V0 = 0.5 + 0.5 * 0.9 * V2, V2 = 2 + 0.9 V0  =>  V0 = (0.5 + 0.9) / (1 - 0.405)
    assert solve(mdp, 0.9, epsilon=1e-10).values[0] == pytest.approx(1.4 / 0.595, abs=1e-9)


def test_warm_start_values_of_terminal_states_are_ignored() -> None:
    mdp = ArrayMDP.from_table({0: {"a": [(1.0, 1, 1.0)]}}, n_states=2)
    solution = value_iteration(mdp, 0.5, initial_values=np.array([0.0, 100.0]))
    assert solution.values.tolist() == [1.0, 0.0]


# ---------------------------------------------------------------------- epsilon guarantee
def random_table(seed: int, n_states: int = 30, n_actions: int = 3, branching: int = 4,
                 n_terminal: int = 3) -> dict[int, dict[int, list[tuple[float, int, float]]]]:
    """A random table (the last ``n_terminal`` states terminal) drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    table: dict[int, dict[int, list[tuple[float, int, float]]]] = {}
    for s in range(n_states - n_terminal):
        table[s] = {}
        for a in range(n_actions):
            nexts = rng.choice(n_states, size=branching, replace=False)
            probs = rng.dirichlet(np.ones(branching))
            probs[-1] = 1.0 - probs[:-1].sum()
            table[s][a] = [(float(p), int(t), float(rng.normal()))
                           for p, t in zip(probs, nexts, strict=True)]
    return table


def random_mdp(seed: int, n_states: int = 30) -> ArrayMDP:
    return ArrayMDP.from_table(random_table(seed, n_states), n_states=n_states)


def exact_optimum(mdp: ArrayMDP, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(V*, pi*) by value iteration to full precision, then a direct linear solve of pi*."""
    policy = value_iteration(mdp, gamma, epsilon=1e-12).policy
    nonterminal = np.flatnonzero(~mdp.terminal)
    rows = policy[nonterminal]
    p = mdp.transition_matrix[rows].toarray()
    r = mdp.expected_reward[rows]
    # V*(s) for the non-terminal states solves (I - gamma P) V = r (terminal columns drop out)
    a = np.eye(len(nonterminal)) - gamma * p[:, nonterminal]
    exact = np.zeros(mdp.n_states)
    exact[nonterminal] = np.linalg.solve(a, r)
    # pi* is optimal: V* is a fixed point of the Bellman optimality operator
    assert np.max(np.abs(state_max(mdp, bellman_backup(mdp, exact, gamma)) - exact)) < 1e-9
    return exact, policy


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("gamma, epsilon", [(0.5, 0.5), (0.9, 1.0), (0.95, 0.1), (0.99, 2.0)])
def test_value_iteration_meets_its_epsilon_guarantee(seed: int, gamma: float,
                                                     epsilon: float) -> None:
    mdp = random_mdp(seed)
    v_star, _ = exact_optimum(mdp, gamma)
    solution = value_iteration(mdp, gamma, epsilon=epsilon)
    assert solution.residual <= epsilon * (1 - gamma) / (2 * gamma)
    assert np.max(np.abs(solution.values - v_star)) <= epsilon / 2
    # the greedy policy's exact value (a linear solve) is within epsilon of V*, from below
    v_greedy = evaluate_policy(mdp, solution.policy, gamma)
    assert np.all(v_greedy <= v_star + 1e-9)
    assert np.all(v_greedy >= v_star - epsilon)


def test_the_epsilon_guarantee_is_not_vacuous() -> None:
    # a loose epsilon really stops early: the values are not yet V*, only close to it
    mdp = random_mdp(1)
    v_star, _ = exact_optimum(mdp, 0.99)
    loose = value_iteration(mdp, 0.99, epsilon=2.0)
    tight = value_iteration(mdp, 0.99, epsilon=1e-8)
    assert loose.iterations < tight.iterations
    assert np.max(np.abs(loose.values - v_star)) > 1e-6
    assert np.max(np.abs(tight.values - v_star)) <= 0.5e-8


def test_evaluate_policy_matches_a_dense_linear_solve() -> None:
    n = 12
    table = random_table(7, n_states=n)
    mdp = ArrayMDP.from_table(table, n_states=n)
    _, policy = exact_optimum(mdp, 0.8)
    # P_pi and r_pi straight from the table, not from the MDP's arrays
    p = np.zeros((n, n))
    r = np.zeros(n)
    for s, actions in table.items():
        action = mdp.row_action[policy[s]]
        for prob, t, reward in actions[int(action)]:
            p[s, t] += prob
            r[s] += prob * reward
    expected = np.linalg.solve(np.eye(n) - 0.8 * p, r)
    assert evaluate_policy(mdp, policy, 0.8) == pytest.approx(expected, abs=1e-10)
    # and an independent sparse solve agrees as well
    sparse = spla.spsolve(sp.csc_matrix(np.eye(n) - 0.8 * p), r)
    assert np.allclose(sparse, expected)


# ---------------------------------------------------------------------- warm start
@pytest.mark.parametrize("seed", [4, 5])
def test_warm_start_gives_the_same_answer_in_fewer_iterations(seed: int) -> None:
    mdp = random_mdp(seed)
    gamma, epsilon = 0.95, 1e-6
    cold = value_iteration(mdp, gamma, epsilon)
    # start from a close, but not converged, guess: the optimum perturbed
    v_star, _ = exact_optimum(mdp, gamma)
    guess = v_star + np.random.default_rng(seed).uniform(-0.01, 0.01, mdp.n_states)
    warm = solve(mdp, gamma, math.inf, epsilon, initial_values=guess)
    assert warm.iterations < cold.iterations
    assert np.array_equal(warm.policy, cold.policy)
    assert np.max(np.abs(warm.values - cold.values)) <= epsilon
    assert np.max(np.abs(warm.values - v_star)) <= epsilon / 2
    # starting at the answer, one sweep suffices
    assert value_iteration(mdp, gamma, epsilon, initial_values=cold.values).iterations <= 2


def test_warm_start_leaves_the_callers_array_alone() -> None:
    mdp = random_mdp(4)
    guess = np.ones(mdp.n_states)
    value_iteration(mdp, 0.9, initial_values=guess)
    assert guess.tolist() == [1.0] * mdp.n_states


# ---------------------------------------------------------------------- errors
def test_an_infinite_undiscounted_horizon_is_the_ssp() -> None:
    mdp = safe_or_risky()
    # gamma = 1: risky is worth 0.5 * 4 = 2 > 1; every policy stops, so it is an SSP
    solution = solve(mdp, 1.0, math.inf, epsilon=1e-9)
    assert solution.values[0] == pytest.approx(2.0)
    assert solution.dead_ends is not None and solution.dead_ends.rule == "penalty"
    assert evaluate_policy(mdp, solution.policy, 1.0, math.inf)[0] == pytest.approx(2.0)
    with pytest.raises(PlanningError, match="gamma"):
        value_iteration(mdp, 1.0)  # the discounted planner stays discounted
    loop = ArrayMDP.from_table({0: {"stay": [(1.0, 0, -1.0)], "go": [(1.0, 1, -5.0)]}},
                               n_states=2)
    with pytest.raises(PlanningError, match="improper"):
        evaluate_policy(loop, np.array([0, -1], dtype=np.int32), 1.0, math.inf)


@pytest.mark.parametrize("call", [
    lambda m: value_iteration(m, 1.5),
    lambda m: value_iteration(m, -0.1),
    lambda m: value_iteration(m, 0.9, epsilon=0.0),
    lambda m: value_iteration(m, 0.9, initial_values=np.zeros(7)),
    lambda m: value_iteration(m, 0.9999999, epsilon=1e-12, max_iterations=3),
    lambda m: backward_induction(m, -1),
    lambda m: backward_induction(m, 2.5),
    lambda m: backward_induction(m, 3, gamma=1.1),
], ids=["gamma>1", "gamma<0", "epsilon=0", "warm-start-shape", "no-convergence",
        "negative-horizon", "fractional-horizon", "bi-gamma>1"])
def test_bad_planner_arguments_raise_planning_error(call) -> None:
    with pytest.raises(PlanningError):
        call(two_state_chain(1.0, 1.0))


@pytest.mark.parametrize("policy, horizon, message", [
    (np.array([0, 0, -1]), math.inf, "not an action of state 1"),    # row 0 belongs to state 0
    (np.array([5, 2, -1]), math.inf, "not an action of state 0"),    # no such row
    (np.array([-1, 2, -1]), math.inf, "not an action of state 0"),   # no action in a live state
    (np.array([0, 2]), math.inf, "one row per state"),
    (np.array([0.5, 0.4, 1.0]), math.inf, "sum to 0.9"),
    (np.array([1.5, -0.5, 1.0]), math.inf, "non-negative"),
    (np.array([0.5, 0.5]), math.inf, "one weight per row"),
    (np.array([[0, 2, -1]]), math.inf, "finite horizon"),
    (np.array([[0, 2, -1], [0, 0, -1]]), 2, "not an action of state 1"),
], ids=["foreign-row", "row-out-of-range", "missing-row", "short", "weights-sum",
        "negative-weight", "weights-short", "nonstationary-infinite", "bad-stage"])
def test_bad_policies_raise_planning_error(policy: np.ndarray, horizon: float,
                                           message: str) -> None:
    with pytest.raises(PlanningError, match=message):
        evaluate_policy(safe_or_risky(), policy, 0.9, horizon)


@pytest.mark.parametrize("table, kwargs, message", [
    ({0: {"a": [(0.5, 1, 0.0), (0.4, 1, 0.0)]}}, {}, "sum to 0.9"),
    ({0: {"a": [(1.2, 1, 0.0), (-0.2, 1, 0.0)]}}, {}, r"P\[0\]\['a'\]\[0\]: the probability 1.2 is "
                                                       r"outside \[0, 1\]"),
    ({0: {"a": []}}, {}, "no outcomes"),
    ({0: {"a": [(1.0, 5, 0.0)]}}, {"n_states": 2}, "outside the states"),
    ({0: {"a": [(1.0, -1, 0.0)]}}, {}, "outside the states"),
    ({0: {"a": [(1.0, 1, 0.0)]}}, {"initial_state": 3}, "initial state"),
], ids=["mass-short", "negative-probability", "no-outcomes", "next-too-large", "next-negative",
        "initial-state"])
def test_bad_tables_raise_planning_error(table, kwargs, message: str) -> None:
    with pytest.raises(PlanningError, match=message):
        ArrayMDP.from_table(table, **kwargs)


def test_from_table_keeps_names_and_indices_apart() -> None:
    # integer actions index action_names; unknown names are appended after the given ones
    mdp = ArrayMDP.from_table({0: {1: [(1.0, 1, 1.0)], "jump": [(1.0, 1, 2.0)]}},
                              action_names=["left", "right"])
    assert mdp.action_names == ("left", "right", "jump")
    assert [mdp.action_names[a] for a in mdp.row_action] == ["right", "jump"]
    assert mdp.expected_reward.tolist() == [1.0, 2.0]


# Regression: ArrayMDP.transition_matrix once built its CSR matrix on the MDP's own probability and
# next_state arrays, and scipy's canonicalisation then sorted and merged them in place while reward
# stayed as it was, so that entries got each other's rewards.
def test_building_the_transition_matrix_leaves_the_entries_alone() -> None:
    mdp = ArrayMDP.from_table({0: {"a": [(0.3, 2, 5.0), (0.7, 1, 0.0)]}})
    mdp.transition_matrix  # noqa: B018 (the cached property is what is under test)
    assert mdp.next_state.tolist() == [2, 1]
    assert mdp.probability.tolist() == [0.3, 0.7]
    assert mdp.reward.tolist() == [5.0, 0.0]


def test_evaluate_policy_on_a_fresh_mdp_with_unsorted_entries() -> None:
    # V(0) = 0.3 * 5 + 0.7 * 0 = 1.5 (states 1 and 2 are terminal)
    mdp = ArrayMDP.from_table({0: {"a": [(0.3, 2, 5.0), (0.7, 1, 0.0)]}})
    assert evaluate_policy(mdp, np.array([0, -1, -1]), 0.9)[0] == pytest.approx(1.5)


def test_entries_sharing_a_next_state_add_up() -> None:
    # two entries to state 1 with different rewards: T(0, a, 1) = 1, r(0, a) = 0.5 * 2 + 0.5 * 4
    mdp = ArrayMDP.from_table({0: {"a": [(0.5, 1, 2.0), (0.5, 1, 4.0)]}})
    assert mdp.transition_matrix.toarray().tolist() == [[0.0, 1.0]]
    assert mdp.expected_reward.tolist() == [3.0]
    assert solve(mdp, 0.9).values[0] == pytest.approx(3.0)


def test_entries_sharing_a_next_state_add_up_when_rewards_come_first() -> None:
    # the same MDP, asking for the rewards before the matrix (as the planners happen to do)
    mdp = ArrayMDP.from_table({0: {"a": [(0.5, 1, 2.0), (0.5, 1, 4.0)]}})
    assert mdp.expected_reward.tolist() == [3.0]
    assert mdp.transition_matrix.toarray().tolist() == [[0.0, 1.0]]
    assert solve(mdp, 0.9).values[0] == pytest.approx(3.0)


def test_a_table_state_outside_n_states_is_refused() -> None:
    with pytest.raises(PlanningError):
        ArrayMDP.from_table({0: {"a": [(1.0, 1, 0.0)]}, 3: {"a": [(1.0, 0, 5.0)]}}, n_states=2)


def test_a_negative_action_index_is_refused() -> None:
    with pytest.raises(PlanningError):
        ArrayMDP.from_table({0: {-1: [(1.0, 1, 0.0)]}}, action_names=["x", "y"])


# ---------------------------------------------------------------------- the grouped backup
@pytest.mark.parametrize("seed", range(4))
def test_grouped_backup_is_bitwise_the_plain_backup(seed: int) -> None:
    from strips_apprentice.planning.solvers import GroupedBackup, greedy_policy

    mdp = random_mdp(seed)
    values = np.random.default_rng(seed).normal(size=mdp.n_states)
    sweep = GroupedBackup(mdp)
    plain_q = bellman_backup(mdp, values, 0.9)
    policy = np.full(mdp.n_states, -1, dtype=np.int32)
    assert np.array_equal(sweep.backup(values, 0.9, policy), state_max(mdp, plain_q))
    assert np.array_equal(sweep.backup(values, 0.9), state_max(mdp, plain_q))
    assert np.array_equal(policy, greedy_policy(mdp, plain_q))
    q, greedy = sweep.greedy(values, 0.9)
    assert np.array_equal(q, plain_q) and np.array_equal(greedy, policy)
