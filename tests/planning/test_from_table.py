"""``ArrayMDP.from_table`` on Gymnasium's own tables (FrozenLake's ``env.unwrapped.P``), on lists
of lists, and on bad tables (each refused with the entry named)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from strips_apprentice import ArrayMDP, PlanningError, solve


def gym_value_iteration(P: dict, gamma: float, tol: float = 1e-12) -> np.ndarray:
    """Value iteration on the table itself, as a Gymnasium user writes it:
    Q(s, a) = sum p (r + gamma (1 - done) V(s'))."""
    values = np.zeros(len(P))
    while True:
        new = np.array([max(sum(p * (r + gamma * (not done) * values[t])
                                for p, t, r, done in outcomes)
                            for outcomes in P[s].values()) for s in range(len(P))])
        if np.max(np.abs(new - values)) < tol:
            return new
        values = new


@pytest.fixture(scope="module", params=[("4x4", True), ("8x8", True), ("4x4", False)],
                ids=["4x4-slippery", "8x8-slippery", "4x4-deterministic"])
def frozen_lake(request: pytest.FixtureRequest) -> dict:
    gym = pytest.importorskip("gymnasium")
    map_name, slippery = request.param
    env = gym.make("FrozenLake-v1", map_name=map_name, is_slippery=slippery)
    return env.unwrapped.P


@pytest.mark.parametrize("gamma", [0.9, 0.99])
def test_frozen_lake_values_match_value_iteration_on_the_table(frozen_lake: dict,
                                                               gamma: float) -> None:
    mdp = ArrayMDP.from_table(frozen_lake)
    n = len(frozen_lake)
    expected = gym_value_iteration(frozen_lake, gamma)
    ours = solve(mdp, gamma, epsilon=1e-10).values
    np.testing.assert_allclose(ours[:n], expected, atol=1e-8)
    assert expected.max() > 0  # the goal is reachable: the comparison is not of zeros
    # the holes and the goal are entered by done transitions: their terminal copies are worth 0
    assert mdp.n_states > n and np.all(mdp.terminal[n:]) and np.all(ours[n:] == 0)


def test_frozen_lake_as_lists_of_lists_is_the_same_mdp(frozen_lake: dict) -> None:
    as_lists = [[list(frozen_lake[s][a]) for a in sorted(frozen_lake[s])]
                for s in sorted(frozen_lake)]
    a, b = ArrayMDP.from_table(frozen_lake), ArrayMDP.from_table(as_lists)
    for field in ("state_ptr", "row_action", "row_ptr", "next_state", "probability", "reward"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert a.action_names == b.action_names == ("0", "1", "2", "3")


def test_a_done_transition_ends_the_episode_even_into_a_live_state() -> None:
    # state 1 pays 10 a step forever; reaching it by a done transition earns nothing after it
    table = {0: {"go": [(1.0, 1, 1.0, True)], "walk": [(1.0, 1, 0.0, False)]},
             1: {"stay": [(1.0, 1, 10.0, False)]}}
    mdp = ArrayMDP.from_table(table)
    assert mdp.n_states == 3 and mdp.terminal.tolist() == [False, False, True]
    values = solve(mdp, 0.5, epsilon=1e-10).values
    assert values[0] == pytest.approx(0.5 * 10 / (1 - 0.5))  # walk, then stay
    assert values[1] == pytest.approx(20.0)
    # into a state the table already leaves terminal, a done transition goes there itself
    plain = ArrayMDP.from_table({0: {"a": [(1.0, 1, 1.0, True)]}})
    assert plain.n_states == 2 and plain.next_state.tolist() == [1]


def test_three_and_four_tuples_mix_and_sums_within_the_tolerance_are_scaled() -> None:
    mdp = ArrayMDP.from_table([[[(0.5, 1, 1.0), (0.5 + 1e-9, 1, 1.0, False)]], []])
    assert math.fsum(mdp.probability) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(PlanningError, match="sum to 0.9999"):
        ArrayMDP.from_table({0: {0: [(0.9999, 1, 0.0)]}})
    assert ArrayMDP.from_table({0: {0: [(0.9999, 1, 0.0)]}}, tolerance=1e-3).n_rows == 1


def test_numpy_numbers_are_accepted() -> None:
    mdp = ArrayMDP.from_table({np.int64(0): {np.int32(1): [(np.float32(1.0), np.int64(1),
                                                           np.float64(2.0), np.bool_(False))]}})
    assert mdp.expected_reward.tolist() == [2.0]


@pytest.mark.parametrize("table, message", [
    ({0: {0: [(math.nan, 1, 0.0)]}}, r"P\[0\]\[0\]\[0\]: the probability is nan: it must be "
                                     r"finite"),
    ({0: {0: [(1.0, 1, math.nan)]}}, r"P\[0\]\[0\]\[0\]: the reward is nan"),
    ({0: {0: [(1.0, 1, math.inf)]}}, r"the reward is inf"),
    ({0: {0: [(0.5, 1, 0.0), (0.5, 1, -math.inf, False)]}},
     r"P\[0\]\[0\]\[1\]: the reward is -inf"),
    ({0: {0: [(1.5, 1, 0.0), (-0.5, 1, 0.0)]}}, r"the probability 1.5 is outside \[0, 1\]"),
    ({0: {0: [(0.5, 1, 0.0)]}}, r"P\[0\]\[0\]: the probabilities sum to 0.5, not 1"),
    ({0: {0: [(1.0, -3, 0.0)]}, 1: {}}, r"next state -3 is outside the states \(0 to 1\)"),
    ({0: {0: [(1.0, 1.0, 0.0)]}}, r"the next state must be a whole number, not 1.0"),
    ({0: {0: [("1", 1, 0.0)]}}, r"the probability must be a number, not '1'"),
    ({0: {0: [(1.0, 1)]}}, r"P\[0\]\[0\]\[0\]: expected \(prob, next_state, reward\)"),
    ({0: {0: [(1.0, 1, 0.0, "yes")]}}, r"done must be a bool, not 'yes'"),
    ({0: {0: (1.0, 1, 0.0)}}, r"P\[0\]\[0\]\[0\]: expected \(prob"),
    ({0: {0: 3}}, r"P\[0\]\[0\]: expected a list of \(prob, next_state, reward\[, done\]\)"),
    ({0: 5}, r"P\[0\]: expected a mapping or a list, not int"),
    ({"a": {0: [(1.0, 0, 0.0)]}}, r"P\['a'\]: a state is a whole number"),
    ({0: {1.5: [(1.0, 0, 0.0)]}}, r"P\[0\]\[1.5\]: an action is a whole number or a name"),
    ({0: {0: []}}, r"P\[0\]\[0\]: no outcomes"),
    ("P", r"P: expected a mapping or a list, not str"),
], ids=["nan-probability", "nan-reward", "inf-reward", "minus-inf-reward", "negative",
        "mass-short", "next-out-of-range", "next-float", "probability-str", "short-tuple",
        "done-str", "outcomes-a-tuple", "outcomes-an-int", "actions-an-int", "state-a-str",
        "action-a-float", "no-outcomes", "table-a-str"])
def test_bad_tables_name_the_entry(table: object, message: str) -> None:
    with pytest.raises(PlanningError, match=message):
        ArrayMDP.from_table(table)  # type: ignore[arg-type]
