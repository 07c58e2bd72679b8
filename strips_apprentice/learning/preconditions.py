"""Precondition learners, one per action schema, over the schema's lifted literals.

Inputs are literal vectors (:mod:`strips_apprentice.learning.features`): for a state and a ground
action, the truth of each of the schema's 2n literals. Labels come from executing the action: an
observed effect proves the precondition held (a positive example); "no change" proves nothing by
itself, since outcomes can fail.

Predictions are :class:`~strips_apprentice.learning.interface.Predictions`: ``value`` is "the
precondition holds", ``known`` is false for a don't-know; :meth:`predict_one` answers ``True``,
``False`` or ``DONT_KNOW``. :meth:`PreconditionLearner.written` gives the conjunction an exporter
writes back, with a note where the learner is unsure.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Hashable

import numpy as np

from strips_apprentice.errors import ProtocolError
from strips_apprentice.learning.interface import DONT_KNOW, Predictions, Tally


def _answers(unique: list[object], inverse: np.ndarray) -> Predictions:
    """Predictions from one answer (True, False or DONT_KNOW) per distinct input."""
    known = np.array([a is not DONT_KNOW for a in unique], dtype=bool)
    value = np.array([a is True for a in unique], dtype=bool)
    index = np.asarray(inverse).reshape(-1)
    return Predictions(value[index], known[index])


class PreconditionLearner:
    """Shared plumbing: counts, single-input prediction.

    ``sure_when_true``: a "true" answer is never a mistake (with probability 1 - delta), so an
    outcome observed there may be counted as a sample of the action's outcomes.
    """

    kind = "abstract"
    sure_when_true = True

    def __init__(self, schema: str, literal_names: list[str]) -> None:
        self.schema = schema
        self.literal_names = literal_names
        self.tally = Tally()

    def predict(self, literals: np.ndarray) -> Predictions:
        """For (N, 2n) literal rows: does the precondition hold, where known."""
        raise NotImplementedError

    def observe(self, literals: np.ndarray, effect_observed: bool) -> bool:
        """Learn from one attempt; True when predictions may have changed."""
        raise NotImplementedError

    def predict_one(self, literals: np.ndarray) -> bool | object:
        return self.predict(literals[None, :]).at(0)

    def conjunction(self) -> list[str] | None:
        """The learned precondition as literal names, when the learner has one to show."""
        return None

    def written(self) -> tuple[list[int] | None, str | None]:
        """What an exported domain states as the precondition: literal indices (None: true,
        nothing to show) and a note on what is still uncertain."""
        return None, "precondition not learned by this learner; written: true"


class MBPConjunction(PreconditionLearner):
    """Mistake-bound learning of a conjunction: the most specific conjunction consistent with the
    positive examples (Littlestone's elimination; at most 2n + 1 mistakes, Definition 2).

    It starts with every literal, positive and negated, so it predicts "not applicable"
    everywhere: pessimistic, as section 2.2 describes. Only positive examples change it.
    """

    kind = "mbp"

    def __init__(self, schema: str, literal_names: list[str]) -> None:
        super().__init__(schema, literal_names)
        self.hypothesis = np.ones(len(literal_names), dtype=bool)

    def predict(self, literals: np.ndarray) -> Predictions:
        holds = ~np.any(~literals & self.hypothesis, axis=1)
        return Predictions(holds, np.ones(len(holds), dtype=bool))

    def observe(self, literals: np.ndarray, effect_observed: bool) -> bool:
        if not effect_observed:
            return False
        new = self.hypothesis & literals
        changed = bool(np.any(new != self.hypothesis))
        self.hypothesis = new
        return changed

    def conjunction(self) -> list[str]:
        return [n for n, keep in zip(self.literal_names, self.hypothesis, strict=True) if keep]

    def written(self) -> tuple[list[int] | None, str | None]:
        return [int(i) for i in np.flatnonzero(self.hypothesis)], None


def hypothesis_count(n_features: int, size: int) -> int:
    """Contradiction-free conjunctions of at most ``size`` of the 2n literals."""
    return sum(math.comb(n_features, k) * 2**k for k in range(size + 1))


def auto_size(n_features: int, budget: int = 200_000) -> int:
    """The largest conjunction size whose version space stays within ``budget`` hypotheses."""
    size = 0
    while size < n_features and hypothesis_count(n_features, size + 1) <= budget:
        size += 1
    return size


def failures_needed(delta: float, min_effect_probability: float) -> int:
    """Failed attempts on one input after which "not applicable" holds with probability 1-delta:
    the smallest m with (1 - p_min)^m <= delta."""
    if not 0 < delta < 1:
        raise ProtocolError(f"delta must be in (0, 1), not {delta}")
    if not 0 < min_effect_probability <= 1:
        raise ProtocolError(f"the smallest effect probability must be in (0, 1], "
                            f"not {min_effect_probability}")
    if min_effect_probability == 1:
        return 1
    return max(1, math.ceil(math.log(delta) / math.log(1 - min_effect_probability)))


class KWIKConjunction(PreconditionLearner):
    """KWIK learning of a conjunction by enumeration (Li et al.'s enumeration algorithm): the
    version space of all contradiction-free conjunctions of at most ``size`` literals, plus the
    hypothesis "never applicable", as bit masks.

    It answers only when every surviving hypothesis agrees, and "don't know" otherwise; it never
    makes a mistake while the true precondition is in the space (with probability 1 - delta, the
    failures-based negatives being the only source of error). A positive example removes the
    hypotheses that reject it; a "no change" counts as a negative only after
    :func:`failures_needed` failures on the same input (never on one seen with an effect, which is
    applicable), with delta shared by a union bound among
    the ``inputs`` that can be tried.
    """

    kind = "kwik"

    def __init__(self, schema: str, literal_names: list[str], size: int | None = None,
                 delta: float = 0.05, min_effect_probability: float = 0.1,
                 budget: int = 2_000_000, inputs: int = 1) -> None:
        super().__init__(schema, literal_names)
        n_literals = len(literal_names)
        n = n_literals // 2
        if n_literals > 64:
            raise ProtocolError(
                f"schema '{schema}' has {n} features; the KWIK enumeration learner handles at "
                "most 32 (use the MBP precondition learner, or fewer constants)")
        self.size = auto_size(n) if size is None else min(size, n)
        count = hypothesis_count(n, self.size)
        if count > budget:
            raise ProtocolError(f"schema '{schema}': {count:,} hypotheses of size <= "
                                f"{self.size} exceed the budget of {budget:,}")
        self.live = _enumerate(n, self.size)  # the surviving hypotheses' masks
        self.never_alive = True
        # a union bound over the inputs that can be tried: delta for all of them together
        self.failures_needed = failures_needed(delta / max(inputs, 1), min_effect_probability)
        self.failures: dict[Hashable, int] = {}
        self.positive: set[int] = set()  # inputs seen with an effect: applicable for sure
        self._answered: tuple[np.ndarray, bool, dict[int, object]] = (self.live, True, {})

    def pack(self, literals: np.ndarray) -> np.ndarray:
        """Each (2n,) literal row as one code, bit i for literal i."""
        packed = np.packbits(literals, axis=1, bitorder="little")
        words = np.zeros((len(literals), 8), dtype=np.uint8)
        words[:, : packed.shape[1]] = packed
        return words.view("<u8").reshape(-1).astype(np.uint64)

    def _answers_of(self, codes: np.ndarray) -> list[object]:
        """The answer for each distinct code, remembered while the version space is the same
        one (predictions over a sparse layout's members meet the same codes chunk after
        chunk)."""
        live, never_alive, memo = self._answered
        if live is not self.live or never_alive != self.never_alive:
            memo = {}
            self._answered = (self.live, self.never_alive, memo)
        out = []
        for code in codes:
            key = int(code)
            if key not in memo:
                memo[key] = self._answer(code)
            out.append(memo[key])
        return out

    def _answer(self, code: np.uint64) -> object:
        satisfied = (self.live & ~code) == 0
        if not satisfied.any():
            return False
        if not self.never_alive and satisfied.all():
            return True
        return DONT_KNOW

    def predict(self, literals: np.ndarray) -> Predictions:
        codes, inverse = np.unique(self.pack(literals), return_inverse=True)
        return _answers(self._answers_of(codes), inverse)

    def observe(self, literals: np.ndarray, effect_observed: bool) -> bool:
        code = self.pack(literals[None, :])[0]
        satisfied = (self.live & ~code) == 0
        key = int(code)
        if effect_observed:
            self.positive.add(key)
            keep = satisfied
            changed = self.never_alive or not keep.all()
            self.never_alive = False
        else:
            if key in self.positive:
                return False  # a failed outcome of an applicable action
            self.failures[key] = self.failures.get(key, 0) + 1
            if self.failures[key] < self.failures_needed:
                return False
            keep = ~satisfied
            changed = not keep.all()
        if changed:
            self.live = self.live[keep]
        if not len(self.live) and not self.never_alive:
            raise ProtocolError(
                f"schema '{self.schema}': no conjunction of at most {self.size} literals fits "
                "the observations (raise the size bound, or the smallest effect probability is "
                "set too high)")
        return changed

    @property
    def surviving(self) -> int:
        return len(self.live) + int(self.never_alive)

    def conjunction(self) -> list[str] | None:
        """The learned conjunction once only one hypothesis survives."""
        if self.never_alive or len(self.live) != 1:
            return None
        mask = int(self.live[0])
        return [n for i, n in enumerate(self.literal_names) if mask >> i & 1]

    def written(self) -> tuple[list[int] | None, str | None]:
        """The one surviving conjunction, or, while several survive, the literals they all
        require (a necessary condition)."""
        if self.conjunction() is not None:
            mask, note = int(self.live[0]), None
        else:
            mask = int(np.bitwise_and.reduce(self.live)) if len(self.live) else 0
            note = (f"precondition unknown: {self.surviving} hypotheses remain; written: the "
                    "literals they all require")
        return [i for i in range(len(self.literal_names)) if mask >> i & 1], note


def _enumerate(n: int, size: int) -> np.ndarray:
    masks = [np.zeros(1, dtype=np.uint64)]
    for k in range(1, size + 1):
        combos = np.array(list(itertools.combinations(range(n), k)), dtype=np.uint64)
        if not len(combos):
            continue
        signs = np.array(list(itertools.product((0, 1), repeat=k)), dtype=np.uint64)
        # literal index: feature i positive -> i, negated -> n + i
        index = combos[:, None, :] + signs[None, :, :] * np.uint64(n)
        masks.append(np.bitwise_or.reduce(np.uint64(1) << index, axis=2).ravel())
    return np.concatenate(masks)


class KWIKMBDisjunction(PreconditionLearner):
    """KWIK-MB learning of a monotone disjunction over the positive features (after Sayedi,
    Zadimoghaddam and Blum, the paper's reference [6]; the learner of Example 1).

    Variables are relevant (known in the disjunction), irrelevant, or unknown; positive examples
    whose unknown part holds two variables are kept as pairs, at least one of which is relevant.
    On an input whose true variables include a relevant one, or a whole pair, it predicts true;
    when all its true variables are irrelevant, false. Otherwise, with ``u`` unknown true
    variables: when a wrong "true" would resolve at least three variables (``u`` plus the pair
    partners that would then be proven relevant) it predicts true, so every mistake resolves at
    least three of the n variables and M <= n/3; else it answers "don't know", and every
    such answer resolves a variable or records a pair. Negative labels count after
    :func:`failures_needed` failures, as in :class:`KWIKConjunction`.

    Bounds achieved (deterministic labels): M <= floor(n/3) and K + 5M <= 2n, by a potential of
    2 per free variable and 3 per recorded pair (a don't-know lowers it by at least 1, a mistake
    by at least 5); ``tests/learning/test_preconditions.py`` checks both, tight for n <= 5.
    The paper's figure for [6], K = 3n/2 - 3M at M = n/3, is met in mistakes but not in
    don't-knows: a chain of overlapping pairs forces K = 2n - 1 with M = 0.
    """

    kind = "kwik-mb"
    sure_when_true = False  # it risks "true" answers to bound its don't-knows

    def __init__(self, schema: str, literal_names: list[str], delta: float = 0.05,
                 min_effect_probability: float = 1.0) -> None:
        super().__init__(schema, literal_names)
        self.n = len(literal_names) // 2
        self.state = np.zeros(self.n, dtype=np.int8)  # 0 unknown, 1 relevant, -1 irrelevant
        self.pairs: list[tuple[int, int]] = []
        self.failures_needed = failures_needed(delta, min_effect_probability)
        self.failures: dict[bytes, int] = {}
        self.positive: set[bytes] = set()

    def _partners(self, true_unknown: set[int]) -> set[int]:
        out: set[int] = set()
        for a, b in self.pairs:
            if a in true_unknown and b not in true_unknown:
                out.add(b)
            elif b in true_unknown and a not in true_unknown:
                out.add(a)
        return out

    def _answer(self, positive: np.ndarray) -> object:
        true_vars = np.flatnonzero(positive)
        if np.any(self.state[true_vars] == 1):
            return True
        unknown = {int(v) for v in true_vars if self.state[v] == 0}
        if not unknown:
            return False
        if any(a in unknown and b in unknown for a, b in self.pairs):
            return True
        resolved_by_mistake = len(unknown) + len(self._partners(unknown))
        return True if resolved_by_mistake >= 3 else DONT_KNOW

    def predict(self, literals: np.ndarray) -> Predictions:
        positive = literals[:, : self.n]
        codes, inverse = np.unique(positive, axis=0, return_inverse=True)
        return _answers([self._answer(c) for c in codes], inverse)

    def _settle(self) -> None:
        """Propagate: a pair with one irrelevant member has a relevant other; resolved pairs go."""
        changed = True
        while changed:
            changed = False
            kept = []
            for a, b in self.pairs:
                if self.state[a] == 1 or self.state[b] == 1:
                    changed = True
                    continue
                if self.state[a] == -1 or self.state[b] == -1:
                    other = b if self.state[a] == -1 else a
                    if self.state[other] == 0:
                        self.state[other] = 1
                    changed = True
                    continue
                kept.append((a, b))
            self.pairs = kept

    def observe(self, literals: np.ndarray, effect_observed: bool) -> bool:
        positive = literals[: self.n]
        before = (self.state.tobytes(), tuple(self.pairs))
        true_vars = [int(v) for v in np.flatnonzero(positive)]
        unknown = [v for v in true_vars if self.state[v] == 0]
        key = positive.tobytes()
        if effect_observed:
            self.positive.add(key)
            if not any(self.state[v] == 1 for v in true_vars):
                if len(unknown) == 1:
                    self.state[unknown[0]] = 1
                elif len(unknown) == 2:
                    pair = (min(unknown), max(unknown))
                    if pair not in self.pairs:
                        self.pairs.append(pair)
                elif not unknown:
                    raise ProtocolError(f"schema '{self.schema}': a positive example with no "
                                        "candidate variable: the precondition is no monotone "
                                        "disjunction of the features")
        elif key not in self.positive:
            self.failures[key] = self.failures.get(key, 0) + 1
            if self.failures[key] >= self.failures_needed:
                self.state[unknown] = -1
        self._settle()
        return (self.state.tobytes(), tuple(self.pairs)) != before
