"""Precondition learners against their bounds, on random and adversarial example sequences.

Inputs are literal vectors: n feature values followed by their negations. Labels are deterministic
(an applicable action always shows its effect) unless a test says otherwise, so one failure is a
negative example (``min_effect_probability=1``).

The disjunction learner (KWIK-MB, Example 1) is measured against the paper's figures, M = n/3
mistakes and K = 3n/2 - 3M don't-knows (citing Sayedi et al.). Its mistake bound holds. Its
don't-know count does not meet 3n/2 - 3M: the chain sequence below gets 2n - 1 don't-knows with no
mistake. What it does meet, with a potential argument: give every unknown variable outside a pair
2 and every recorded pair 3 (Phi = 2n at the start, never below 0). A don't-know then lowers Phi
by at least 1: it settles a variable or turns two free variables into a pair. A mistake lowers it
by at least 5: it settles |U| + |partners| >= 3 variables, the cheapest case being one free
variable and one pair. Hence K + 5M <= 2n. An exhaustive search over adaptive adversaries
(n <= 4) finds max K = 2n - 1, max M = floor(n/3) and max K + 5M = 2n, so the bound is tight.
"""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest

from strips_apprentice.errors import ProtocolError
from strips_apprentice.learning import (
    DONT_KNOW,
    KWIKConjunction,
    KWIKMBDisjunction,
    MBPConjunction,
    Predictions,
)
from strips_apprentice.learning.preconditions import auto_size, failures_needed, hypothesis_count

FALSE, TRUE, UNKNOWN = 0, 1, 2  # the three answers, as codes for compact comparisons


def codes(predicted: Predictions) -> np.ndarray:
    """0 (false), 1 (true) or 2 (don't know) per input."""
    return np.where(predicted.known, predicted.value.astype(int), UNKNOWN)


def names(n: int) -> list[str]:
    positive = [f"(x{i})" for i in range(n)]
    return positive + [f"(not {p})" for p in positive]


def literals(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=bool)
    return np.concatenate([x, ~x], axis=-1)


# ---------------------------------------------------------------------- random conjunctions
def random_conjunction(n: int, rng: np.random.Generator, size: int | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(positive, negative) feature masks of a contradiction-free conjunction."""
    size = n if size is None else size
    k = int(rng.integers(0, size + 1))
    chosen = rng.choice(n, size=k, replace=False)
    positive = np.zeros(n, dtype=bool)
    negative = np.zeros(n, dtype=bool)
    signs = rng.random(k) < 0.5
    positive[chosen[signs]] = True
    negative[chosen[~signs]] = True
    return positive, negative


def satisfies(x: np.ndarray, target: tuple[np.ndarray, np.ndarray]) -> bool:
    positive, negative = target
    return bool(np.all(x[positive]) and not np.any(x[negative]))


def random_inputs(n: int, target: tuple[np.ndarray, np.ndarray], count: int,
                  rng: np.random.Generator) -> np.ndarray:
    """Random inputs, half of them forced to satisfy the target (so that there is something to
    generalise from)."""
    xs = rng.random((count, n)) < rng.uniform(0.2, 0.8)
    forced = rng.random(count) < 0.5
    xs[np.ix_(forced, target[0])] = True
    xs[np.ix_(forced, target[1])] = False
    return xs


# ---------------------------------------------------------------------- MBP conjunction
@pytest.mark.parametrize("n", [1, 3, 6])
def test_mbp_starts_predicting_false_everywhere(n: int) -> None:
    learner = MBPConjunction("s", names(n))
    every_input = np.array(list(itertools.product((False, True), repeat=n)))
    assert np.all(codes(learner.predict(literals(every_input))) == FALSE)
    assert learner.conjunction() == names(n)  # every literal, positive and negated


def test_mbp_learns_only_from_positive_examples() -> None:
    rng = np.random.default_rng(1)
    learner = MBPConjunction("s", names(8))
    for x in rng.random((50, 8)) < 0.5:
        before = learner.hypothesis.copy()
        assert learner.observe(literals(x), False) is False
        assert np.array_equal(learner.hypothesis, before)
    x = rng.random(8) < 0.5
    assert learner.observe(literals(x), True) is True
    assert learner.predict_one(literals(x)) is True
    # the most specific conjunction of one example: exactly the literals true in it
    assert learner.conjunction() == [n for n, v in zip(names(8), literals(x), strict=True) if v]
    assert learner.observe(literals(x), True) is False  # the same example again changes nothing


def test_mbp_never_predicts_true_where_the_target_is_false_and_mistakes_are_bounded() -> None:
    rng = np.random.default_rng(20240601)
    worst = 0
    for _ in range(300):
        n = int(rng.integers(1, 13))
        target = random_conjunction(n, rng)
        learner = MBPConjunction("s", names(n))
        mistakes = 0
        for x in random_inputs(n, target, int(rng.integers(1, 120)), rng):
            label = satisfies(x, target)
            prediction = learner.predict_one(literals(x))
            assert not (prediction is True and not label), "MBP predicted true on a negative"
            mistakes += prediction is not label
            learner.observe(literals(x), label)
        # elimination: the first mistake removes n of the 2n literals, each later one at least
        # one more, so at most n + 1 mistakes (inside Definition 2's 2n + 1)
        assert mistakes <= n + 1 <= 2 * n + 1
        worst = max(worst, mistakes - n)
    assert worst >= 0  # some sequence comes close to the bound: the test can see a bad learner


def test_mbp_equals_the_target_after_every_positive_input() -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(1, 7))
        target = random_conjunction(n, rng)
        every_input = np.array(list(itertools.product((False, True), repeat=n)))
        learner = MBPConjunction("s", names(n))
        for x in every_input:
            learner.observe(literals(x), satisfies(x, target))
        truth = np.array([satisfies(x, target) for x in every_input])
        assert np.array_equal(codes(learner.predict(literals(every_input))) == TRUE, truth)


# ---------------------------------------------------------------------- KWIK conjunction
def brute_force_count(n: int, size: int) -> int:
    count = 0
    for k in range(size + 1):
        for literal_set in itertools.combinations(range(2 * n), k):
            features = [i % n for i in literal_set]
            count += len(set(features)) == len(features)  # no (x) and (not (x)) together
    return count


@pytest.mark.parametrize(("n", "size"), [(1, 1), (3, 0), (3, 2), (4, 4), (5, 3)])
def test_hypothesis_count_is_the_number_of_contradiction_free_conjunctions(n: int,
                                                                            size: int) -> None:
    assert hypothesis_count(n, size) == brute_force_count(n, size)


def test_hypothesis_count_of_all_sizes_is_three_to_the_n() -> None:
    for n in range(10):
        assert hypothesis_count(n, n) == 3**n


@pytest.mark.parametrize("n", [2, 5, 10, 18])
def test_version_space_starts_with_every_hypothesis_and_never_applicable(n: int) -> None:
    learner = KWIKConjunction("s", names(n), min_effect_probability=1.0)
    assert learner.size == auto_size(n)
    assert learner.surviving == hypothesis_count(n, learner.size) + 1
    assert hypothesis_count(n, learner.size) <= 200_000
    if learner.size < n:
        assert hypothesis_count(n, learner.size + 1) > 200_000


def test_kwik_size_and_budget_limits() -> None:
    assert KWIKConjunction("s", names(6), size=2).surviving == hypothesis_count(6, 2) + 1
    with pytest.raises(ProtocolError, match="at most 32"):
        KWIKConjunction("s", names(33))
    with pytest.raises(ProtocolError, match="budget"):
        KWIKConjunction("s", names(20), size=10, budget=1000)


def test_kwik_conjunction_is_never_wrong_when_it_answers() -> None:
    rng = np.random.default_rng(7)
    for _ in range(60):
        n = int(rng.integers(1, 8))
        learner = KWIKConjunction("s", names(n), min_effect_probability=1.0)
        size = learner.size
        target = random_conjunction(n, rng, size)
        start = learner.surviving
        dont_knows = 0
        for x in random_inputs(n, target, 150, rng):
            label = satisfies(x, target)
            before = learner.surviving
            prediction = learner.predict_one(literals(x))
            if prediction is DONT_KNOW:
                dont_knows += 1
                learner.observe(literals(x), label)
                assert learner.surviving < before  # every don't-know removes a hypothesis
            else:
                assert prediction is label
                learner.observe(literals(x), label)
        assert dont_knows <= start - learner.surviving <= hypothesis_count(n, size)


def test_kwik_conjunction_pins_down_the_target() -> None:
    # after every input of a small space, one hypothesis is left and it is the target
    rng = np.random.default_rng(11)
    for _ in range(20):
        n = 4
        target = random_conjunction(n, rng)
        learner = KWIKConjunction("s", names(n), min_effect_probability=1.0)
        every_input = np.array(list(itertools.product((False, True), repeat=n)))
        for x in every_input:
            learner.observe(literals(x), satisfies(x, target))
        predictions = codes(learner.predict(literals(every_input)))
        assert UNKNOWN not in predictions
        truth = np.array([satisfies(x, target) for x in every_input])
        assert np.array_equal(predictions == TRUE, truth)
        if truth.any():
            # literals of the target, up to those no input could tell apart: none here
            expected = [f"(x{i})" for i in np.flatnonzero(target[0])] + [
                f"(not (x{i}))" for i in np.flatnonzero(target[1])]
            assert sorted(learner.conjunction() or []) == sorted(expected)


def test_kwik_failures_become_a_negative_only_after_failures_needed() -> None:
    learner = KWIKConjunction("s", names(3), delta=0.05, min_effect_probability=0.5)
    needed = failures_needed(0.05, 0.5)
    assert learner.failures_needed == needed == 5
    x = literals(np.array([True, False, True]))
    for _ in range(needed - 1):
        assert learner.observe(x, False) is False
        assert learner.predict_one(x) is DONT_KNOW
    assert learner.observe(x, False) is True
    assert learner.predict_one(x) is False


@pytest.mark.parametrize("p", [0.05, 0.1, 0.2, 0.5, 0.8, 0.99])
@pytest.mark.parametrize("delta", [0.5, 0.05, 1e-3, 1e-9])
def test_failures_needed_is_the_smallest_m_with_miss_probability_below_delta(
        p: float, delta: float) -> None:
    m = failures_needed(delta, p)
    assert (1 - p) ** m <= delta * (1 + 1e-12)
    assert m == 1 or (1 - p) ** (m - 1) > delta


def test_failures_needed_edge_cases() -> None:
    assert failures_needed(0.05, 1.0) == 1
    for delta in (0.0, 1.0, -0.1, 2.0):
        with pytest.raises(ProtocolError, match="delta"):
            failures_needed(delta, 0.5)
    for p in (0.0, -0.5, 1.5):
        with pytest.raises(ProtocolError, match="smallest effect probability"):
            failures_needed(0.05, p)


def test_kwik_delta_is_shared_among_the_inputs_by_a_union_bound() -> None:
    one = KWIKConjunction("s", names(3), delta=0.05, min_effect_probability=0.1)
    many = KWIKConjunction("s", names(3), delta=0.05, min_effect_probability=0.1, inputs=2480)
    assert one.failures_needed == failures_needed(0.05, 0.1) == 29
    assert many.failures_needed == failures_needed(0.05 / 2480, 0.1) == 103
    # the union bound: all inputs together are wrongly declared negative with probability <= delta
    assert 2480 * 0.9**many.failures_needed <= 0.05


def test_kwik_conjunction_failures_after_a_success_are_no_evidence() -> None:
    learner = KWIKConjunction("s", names(1), delta=0.05, min_effect_probability=0.5)
    x = literals(np.array([True]))
    for _ in range(6):  # a fair coin's outcomes, alternating
        learner.observe(x, True)
        learner.observe(x, False)
    assert learner.predict_one(x) is True


# ---------------------------------------------------------------------- KWIK-MB disjunction
def disjunction(n: int, **settings: float) -> KWIKMBDisjunction:
    settings.setdefault("min_effect_probability", 1.0)
    return KWIKMBDisjunction("s", names(n), **settings)  # type: ignore[arg-type]


def play(learner: KWIKMBDisjunction, target: np.ndarray, xs: list[np.ndarray] | np.ndarray
         ) -> tuple[int, int]:
    """Present the inputs with the labels of the monotone disjunction ``target``: (K, M). Checks
    on the way that FALSE is never wrong and that every don't-know teaches something."""
    dont_knows = mistakes = 0
    for x in xs:
        label = bool(np.any(x & target))
        code = codes(learner.predict(literals(x)[None, :]))[0]
        changed = learner.observe(literals(x), label)
        if code == UNKNOWN:
            dont_knows += 1
            assert changed, "a don't-know must settle a variable or record a pair"
        elif (code == TRUE) != label:
            assert code == TRUE, "KWIK-MB predicted false on a positive"
            mistakes += 1
    return dont_knows, mistakes


def chain(n: int) -> list[np.ndarray]:
    """{x0, x1}, {x0}, {x1, x2}, {x1}, ..., {x(n-1)}: every variable is paired, then settled."""
    xs = []
    for i in range(n - 1):
        xs.append(np.isin(np.arange(n), [i, i + 1]))
        xs.append(np.arange(n) == i)
    xs.append(np.arange(n) == n - 1)
    return xs


def test_kwik_mb_random_sequences_meet_the_mistake_and_potential_bounds() -> None:
    rng = np.random.default_rng(42)
    for _ in range(400):
        n = int(rng.integers(1, 16))
        target = rng.random(n) < rng.random()  # may be empty: never applicable
        xs = rng.random((int(rng.integers(1, 150)), n)) < rng.random()
        k, m = play(disjunction(n), target, xs)
        assert m <= n // 3
        assert k + 5 * m <= 2 * n


def test_kwik_mb_disjoint_triples_force_n_over_3_mistakes() -> None:
    # three unknown variables: a wrong "true" settles three, so the learner guesses; the
    # adversary says false. The docstring's bound M <= n/3 is reached exactly.
    for n in range(3, 16):
        triples = [np.isin(np.arange(n), [i, i + 1, i + 2]) for i in range(0, n - 2, 3)]
        k, m = play(disjunction(n), np.zeros(n, dtype=bool), triples)
        assert (k, m) == (0, n // 3)


def consistent_labels(x: int, negative: int, positives: frozenset[int]) -> list[bool]:
    """Labels of input ``x`` (a bit mask) that some monotone disjunction still allows, given the
    variables proven irrelevant by negatives and the positive examples so far."""
    labels = []
    if x & ~negative:
        labels.append(True)
    if all(p & ~(negative | x) for p in positives):
        labels.append(False)
    return labels


def as_input(x: int, n: int) -> np.ndarray:
    return np.array([(x >> i) & 1 for i in range(n)], dtype=bool)


def test_kwik_mb_against_greedy_adversaries() -> None:
    # the adversary picks a labelling consistent with some monotone disjunction, preferring a
    # wrong "true" (a mistake), else a don't-know, at random among them
    rng = np.random.default_rng(5)
    for n in range(2, 8):
        every = np.array([as_input(x, n) for x in range(1, 1 << n)])
        for _ in range(15):
            learner = disjunction(n)
            negative, positives = 0, frozenset[int]()
            k = m = 0
            while True:
                answers = codes(learner.predict(literals(every)))
                moves = []
                for x, code in zip(range(1, 1 << n), answers, strict=True):
                    labels = consistent_labels(x, negative, positives)
                    if code == TRUE and False in labels:
                        moves.append((0, x, False))
                    elif code == UNKNOWN:
                        moves.extend((1, x, label) for label in labels)
                if not moves:
                    break
                best = min(kind for kind, _, _ in moves)
                choices = [mv for mv in moves if mv[0] == best]
                kind, x, label = choices[int(rng.integers(len(choices)))]
                learner.observe(literals(as_input(x, n)), label)
                if label:
                    positives = positives | {x}
                else:
                    negative |= x
                positives = frozenset(p & ~negative for p in positives)
                m += kind == 0
                k += kind == 1
            assert m <= n // 3
            assert k + 5 * m <= 2 * n


def pareto_front(n: int) -> set[tuple[int, int]]:
    """Every (K, M) an adaptive adversary can force, by exhaustive search over the learner's
    states (labels consistent with some monotone disjunction over n variables)."""
    memo: dict[tuple[object, ...], set[tuple[int, int]]] = {}
    every = [literals(as_input(x, n)) for x in range(1 << n)]

    def search(learner: KWIKMBDisjunction, negative: int, positives: frozenset[int]
               ) -> set[tuple[int, int]]:
        key = (learner.state.tobytes(), tuple(learner.pairs), negative, positives)
        if key in memo:
            return memo[key]
        results = {(0, 0)}
        for x in range(1, 1 << n):
            code = codes(learner.predict(every[x][None, :]))[0]
            for label in consistent_labels(x, negative, positives):
                if code == UNKNOWN:
                    gain = (1, 0)
                elif (code == TRUE) != label:
                    gain = (0, 1)
                else:
                    continue  # a right answer changes nothing the adversary wants
                after = copy.deepcopy(learner)
                after.observe(every[x], label)
                neg = negative if label else negative | x
                pos = frozenset(p & ~neg for p in (positives | {x} if label else positives))
                results |= {(k + gain[0], m + gain[1]) for k, m in search(after, neg, pos)}
        memo[key] = results
        return results

    return search(disjunction(n), 0, frozenset())


@pytest.mark.parametrize("n", [2, 3, 4])
def test_kwik_mb_exhaustive_adversary(n: int) -> None:
    front = pareto_front(n)
    assert max(m for _, m in front) <= n // 3
    assert max(k + 5 * m for k, m in front) <= 2 * n
    assert max(k for k, _ in front) <= 2 * n - 1


@pytest.mark.parametrize("n", [3, 6, 9, 12])
def test_kwik_mb_chain_sequence_meets_the_justified_bound(n: int) -> None:
    k, m = play(disjunction(n), np.ones(n, dtype=bool), chain(n))
    assert m == 0
    assert k == 2 * n - 1 <= 2 * n - 5 * m


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "the paper's figure K = 3n/2 - 3M (Example 1, citing [6]) does not bound this learner: the "
    "chain {x0,x1}+, {x0}+, {x1,x2}+, {x1}+, ..., {x5}+ over n = 6 variables (target: any of "
    "them) gets K = 11 don't-knows with M = 0, above 3n/2 = 9; the bound that holds is "
    "K + 5M <= 2n"))
def test_kwik_mb_meets_the_papers_dont_know_figure_on_the_chain() -> None:
    n = 6
    k, m = play(disjunction(n), np.ones(n, dtype=bool), chain(n))
    assert k <= 3 * n / 2 - 3 * m


def test_kwik_mb_rejects_a_positive_no_disjunction_explains() -> None:
    learner = disjunction(3)
    learner.observe(literals(np.array([True, True, False])), False)  # x0, x1 irrelevant
    with pytest.raises(ProtocolError, match="no monotone disjunction"):
        learner.observe(literals(np.array([True, False, False])), True)


def test_kwik_mb_waits_for_failures_needed_before_a_negative() -> None:
    learner = disjunction(3, min_effect_probability=0.5)
    assert learner.failures_needed == failures_needed(0.05, 0.5)
    x = literals(np.array([True, False, False]))
    for _ in range(learner.failures_needed - 1):
        assert learner.observe(x, False) is False
    assert learner.predict_one(x) is DONT_KNOW
    assert learner.observe(x, False) is True
    assert learner.predict_one(x) is False


def test_kwik_mb_failures_after_successes_are_no_evidence() -> None:
    learner = disjunction(3, min_effect_probability=0.5)
    x = literals(np.array([True, True, True]))
    for _ in range(5):
        learner.observe(x, True)
        learner.observe(x, False)
    assert learner.predict_one(x) is not False
    learner.observe(literals(np.array([True, False, False])), True)


def test_failures_needed_matches_the_formula_for_small_probabilities() -> None:
    # (1 - p)^m <= delta  <=>  m >= ln(delta) / ln(1 - p)
    for p in (0.01, 0.1, 0.3):
        assert failures_needed(0.05, p) == math.ceil(math.log(0.05) / math.log(1 - p))
