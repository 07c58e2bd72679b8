"""Reward learners: KWIK linear regression (don't-knows within the stated bound, answers within
epsilon of the truth, on random and adversarial query streams) and the MBP least-squares
learner (always answers, 0 along directions never observed)."""

from __future__ import annotations

import numpy as np
import pytest

from strips_apprentice.errors import ProtocolError
from strips_apprentice.learning import (
    REWARD_LEARNERS,
    KWIKLinearRegression,
    LeastSquaresRewards,
    ridge_for,
)

EPSILON, TAU = 0.1, 4.0


def kwik(d: int, w_bound: float) -> KWIKLinearRegression:
    return KWIKLinearRegression(d, ridge_for(EPSILON, TAU, w_bound), TAU)


def play(learner: KWIKLinearRegression, weights: np.ndarray, xs: np.ndarray) -> int:
    """Ask and observe each query (noise-free rewards); every answer must be within epsilon.
    Returns the number of don't-knows."""
    dont_knows = 0
    for x in xs:
        answer = learner.predict(x[None, :])
        if answer.known[0]:
            assert abs(float(answer.value[0]) - float(x @ weights)) <= EPSILON
        else:
            dont_knows += 1
        learner.observe(x, float(x @ weights))
    return dont_knows


@pytest.mark.parametrize("seed", range(20))
def test_kwik_regression_on_random_binary_streams(seed: int) -> None:
    rng = np.random.default_rng(seed)
    d = int(rng.integers(2, 9))
    weights = rng.uniform(-5, 5, d)
    xs = (rng.random((300, d)) < 0.4).astype(float)
    learner = kwik(d, float(np.linalg.norm(weights)))
    dont_knows = play(learner, weights, xs)
    bound = learner.dont_know_bound(len(xs), float(np.linalg.norm(xs, axis=1).max()))
    assert dont_knows <= bound
    # once the data spans the space, every query is known and exact within epsilon
    if np.linalg.matrix_rank(xs) == d:
        probe = rng.random((50, d))
        answers = learner.predict(probe)
        known = answers.known
        assert np.all(np.abs(answers.value[known] - probe[known] @ weights) <= EPSILON)


@pytest.mark.parametrize("seed", range(5))
def test_kwik_regression_against_an_adversary(seed: int) -> None:
    # the adversary always asks the candidate the learner is least sure of, among 500 random
    # real-valued ones: each answer is a don't-know for as long as one exists
    rng = np.random.default_rng(100 + seed)
    d = 6
    weights = rng.uniform(-5, 5, d)
    candidates = rng.normal(size=(500, d))
    candidates /= np.linalg.norm(candidates, axis=1, keepdims=True)
    learner = kwik(d, float(np.linalg.norm(weights)))
    dont_knows = 0
    steps = 200
    for _ in range(steps):
        x = candidates[int(np.argmax(learner.uncertainty(candidates)))]
        dont_knows += play(learner, weights, x[None, :])
    assert dont_knows <= learner.dont_know_bound(steps, 1.0)
    assert dont_knows >= d  # a new direction cannot be answered: at least one per dimension


def test_the_stated_bound_is_the_determinant_argument() -> None:
    learner = kwik(4, 10.0)
    # d ln(1 + T L^2 / (lambda d)) / ln(1 + tau)
    expected = 4 * np.log1p(100 * 2.0 / (learner.ridge * 4)) / np.log1p(TAU)
    assert learner.dont_know_bound(100, np.sqrt(2.0)) == pytest.approx(expected)


def test_kwik_regression_knows_only_the_observed_span() -> None:
    learner = kwik(3, 10.0)
    weights = np.array([-5.0, 2.0, 1.0])
    # "pick while alive": the penalty and the berry always fire together
    together = np.array([1.0, 1.0, 0.0])
    assert learner.observe(together, float(together @ weights)) is True  # a don't-know taught
    answers = learner.predict(np.array([together, [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]))
    assert answers.known.tolist() == [True, False, False]  # the sum, not its parts
    assert learner.uncertainty(together) < 1 < learner.uncertainty(np.array([0.0, 1.0, 0.0]))
    assert answers.value[0] == pytest.approx(-3.0, abs=EPSILON)
    learner.observe(np.array([0.0, 1.0, 0.0]), 2.0)  # a berry picked with the wumpus dead
    answers = learner.predict(np.eye(3))
    assert answers.known.tolist() == [True, True, False]
    assert answers.value[:2] == pytest.approx([-5.0, 2.0], abs=EPSILON)


def test_least_squares_always_answers_with_zero_where_never_seen() -> None:
    learner = LeastSquaresRewards(3)
    answers = learner.predict(np.eye(3))
    assert answers.known.all() and np.all(answers.value == 0.0)
    learner.observe(np.array([1.0, 1.0, 0.0]), -3.0)
    # the minimum-norm solution splits the sum: a term never seen alone is not learned apart
    assert learner.predict(np.eye(3)).value == pytest.approx([-1.5, -1.5, 0.0])
    learner.observe(np.array([0.0, 1.0, 0.0]), 2.0)
    assert learner.predict(np.eye(3)).value == pytest.approx([-5.0, 2.0, 0.0])


def test_reports_a_change_only_where_the_answers_moved() -> None:
    learner = kwik(2, 10.0)
    x = np.array([1.0, 0.0])
    flags = [learner.observe(x, 1.0) for _ in range(9)]
    # the first observation answered a don't-know; later ones only at powers of two
    assert flags == [True, True, False, True, False, False, False, True, False]


def test_registry_and_settings() -> None:
    assert set(REWARD_LEARNERS) == {"kwik", "mbp"}
    assert all(cls.kind == name for name, cls in REWARD_LEARNERS.items())
    with pytest.raises(ProtocolError):
        ridge_for(0.0, TAU, 1.0)
    # sqrt(lambda tau) |w| <= epsilon
    assert np.sqrt(ridge_for(EPSILON, TAU, 7.0) * TAU) * 7.0 == pytest.approx(EPSILON)
