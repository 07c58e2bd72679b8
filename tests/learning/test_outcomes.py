"""Outcome-probability learners: KWIK ("don't know" until m samples, then the frozen empirical
distribution), MBP (the pessimistic "nothing happens" until m samples), ambiguous observations,
and the Hoeffding sample size."""

from __future__ import annotations

import math

import numpy as np
import pytest

from strips_apprentice.errors import ProtocolError
from strips_apprentice.learning import (
    OUTCOME_LEARNERS,
    KWIKOutcomes,
    MBPOutcomes,
    hoeffding_samples,
)

# three keys: key 0 has three branches, the third changing nothing; key 1 has two real branches
# and the virtual "nothing happens" the environment adds (index 2); key 2 is deterministic
KEYS = np.array([0, 1, 2])
BRANCHES = np.array([3, 3, 1])
NO_CHANGE = np.array([2, 2, -1])
DETERMINISTIC = np.array([False, False, True])


def learner_of(kind: type[KWIKOutcomes] | type[MBPOutcomes], m: int) -> KWIKOutcomes:
    return kind(BRANCHES, NO_CHANGE, DETERMINISTIC, samples=m)


def one_hot(i: int, size: int = 3) -> np.ndarray:
    out = np.zeros(size, dtype=bool)
    out[i] = True
    return out


def feed(learner: KWIKOutcomes | MBPOutcomes, key: int, outcomes: list[int]) -> list[bool]:
    return [learner.observe(key, one_hot(o)) for o in outcomes]


def test_kwik_says_dont_know_until_m_then_refreshes_its_estimate_at_doublings() -> None:
    m = 5
    learner = learner_of(KWIKOutcomes, m)
    predicted = learner.predict(KEYS)
    assert predicted.known.tolist() == [False, False, True]
    assert predicted.value[2].tolist() == [1.0, 0.0, 0.0]  # one branch: nothing to learn
    changed = feed(learner, 0, [0, 0, 2, 0, 1])
    assert changed == [False, False, False, False, True]  # the prediction changes at the m-th
    predicted = learner.predict(KEYS)
    assert predicted.known.tolist() == [True, False, True]
    assert predicted.value[0] == pytest.approx([3 / 5, 1 / 5, 1 / 5])
    # later observations are counted, but the estimate changes only at 2m, 4m, ... samples
    changed = feed(learner, 0, [1] * 15)
    assert changed == [i + 1 + m in (2 * m, 4 * m) for i in range(15)]
    assert learner.counts[0].sum() == 4 * m
    assert learner.predict(KEYS).value[0] == pytest.approx([3 / 20, 16 / 20, 1 / 20])
    feed(learner, 0, [0] * 5)  # 25 samples: between 4m and 8m, nothing predicted changes
    assert learner.predict(KEYS).value[0] == pytest.approx([3 / 20, 16 / 20, 1 / 20])
    assert learner.learned(0) == pytest.approx([3 / 20, 16 / 20, 1 / 20])
    assert learner.learned(1) is None


def test_mbp_is_pessimistic_until_m_then_empirical() -> None:
    m = 4
    learner = learner_of(MBPOutcomes, m)
    predicted = learner.predict(KEYS)
    assert predicted.known.all()  # MBP always predicts
    assert predicted.value[0].tolist() == [0.0, 0.0, 1.0]  # all mass on "no change"
    assert predicted.value[1].tolist() == [0.0, 0.0, 1.0]  # on the virtual one
    assert predicted.value[2].tolist() == [1.0, 0.0, 0.0]
    assert feed(learner, 1, [0, 1, 0]) == [False] * 3
    assert learner.predict(KEYS).value[1].tolist() == [0.0, 0.0, 1.0]  # still with m - 1
    assert feed(learner, 1, [0]) == [True]
    assert learner.predict(KEYS).value[1] == pytest.approx([3 / 4, 1 / 4, 0.0])


def test_ambiguous_observations_are_counted_apart() -> None:
    learner = learner_of(KWIKOutcomes, 3)
    both = np.array([True, True, False])  # two branches produce the observed successor
    for _ in range(10):
        assert learner.observe(0, both) is False
    assert learner.ambiguous == 10
    assert learner.counts.sum() == 0
    assert learner.predict(np.array([0])).known.tolist() == [False]


def test_an_observation_matching_no_outcome_is_an_error() -> None:
    with pytest.raises(ProtocolError, match="matches none"):
        learner_of(KWIKOutcomes, 3).observe(0, np.array([False, False, False]))


def test_the_sample_size_must_be_positive() -> None:
    with pytest.raises(ProtocolError, match="at least 1"):
        learner_of(MBPOutcomes, 0)
    assert set(OUTCOME_LEARNERS) == {"kwik", "mbp"}
    assert all(cls.kind == name for name, cls in OUTCOME_LEARNERS.items())


@pytest.mark.parametrize(("epsilon", "delta", "n"), [
    (0.2, 0.05, 2), (0.1, 0.05, 2), (0.05, 0.01, 3), (0.3, 0.2, 1), (0.01, 1e-6, 10)])
def test_hoeffding_samples_is_the_smallest_m_of_the_union_bound(epsilon: float, delta: float,
                                                                n: int) -> None:
    m = hoeffding_samples(epsilon, delta, n)
    # P(some |p_hat - p| > epsilon) <= n * 2 exp(-2 m epsilon^2) <= delta
    assert 2 * n * math.exp(-2 * m * epsilon**2) <= delta * (1 + 1e-12)
    assert 2 * n * math.exp(-2 * (m - 1) * epsilon**2) > delta


def test_hoeffding_default_is_55() -> None:
    assert hoeffding_samples(0.2, 0.05) == 55  # the README's and AgentSettings' default


@pytest.mark.parametrize(("epsilon", "delta"), [(0, 0.05), (1, 0.05), (0.2, 0), (0.2, 1),
                                                (-0.1, 0.5)])
def test_hoeffding_rejects_settings_outside_the_unit_interval(epsilon: float,
                                                             delta: float) -> None:
    with pytest.raises(ProtocolError):
        hoeffding_samples(epsilon, delta)


def test_hoeffding_estimates_are_accurate_by_simulation() -> None:
    rng = np.random.default_rng(0)
    epsilon, delta = 0.2, 0.05
    m = hoeffding_samples(epsilon, delta)
    for p in (0.2, 0.5, 0.8):  # 0.5 has the largest variance
        estimates = rng.binomial(m, p, size=20_000) / m
        assert np.mean(np.abs(estimates - p) > epsilon) <= delta
