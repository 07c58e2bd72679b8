"""Outcome-probability learners: one distribution per *key* over that key's known branches.

The agent is told every outcome's effects (add and delete lists), not their probabilities. A key
is one distribution to learn, a row of a conditional probability table:

- ``schema``: the joint outcomes of an action schema, shared by its ground actions (the lifted
  default for relational domains);
- ``tabular``: the joint outcomes of one ground action in one state (flat MDPs, which are
  KWIK-learnable);
- ``factored``: the branches of one part of a schema's effect (a ``when``-guarded
  ``probabilistic``, a factor of a dynamic Bayes net), learned where its guard holds, apart from
  the other parts; the joint distribution is the product of the active parts' rows.

An observed transition (s, a, s') is matched to the branches that turn s into s'; a key counts it
when exactly one of its branches matches (an ambiguous observation teaches that key nothing and
is counted apart) and only where the precondition is known to have held.

- KWIK: "don't know" until ``samples`` (m) observations, then the empirical distribution (Li et
  al.'s coin learner).
- MBP: always a prediction; until m observations the pessimistic one, "nothing happens" (all
  mass on the key's no-change branch: "no change for this factor", section 4.2), then the
  empirical distribution.

Both keep counting, but their estimates are refreshed only at m, 2m, 4m, ... observations: a
prediction changes O(log n) times, so the agent replans rarely, and later samples (a teacher's
among them) still sharpen a pessimistic estimate.

:func:`hoeffding_samples` gives the m that makes every probability epsilon_T-accurate with
probability 1 - delta.
"""

from __future__ import annotations

import math

import numpy as np

from strips_apprentice.errors import ProtocolError
from strips_apprentice.learning.interface import Predictions, Tally

GRANULARITIES = ("schema", "tabular", "factored")


def hoeffding_samples(epsilon_t: float, delta: float, n_outcomes: int = 2) -> int:
    """The m with P(|p_hat - p| > epsilon_t for some of the outcomes) <= delta (Hoeffding and a
    union bound): m = ceil(ln(2 n / delta) / (2 epsilon_t^2))."""
    if not 0 < epsilon_t < 1 or not 0 < delta < 1:
        raise ProtocolError("epsilon_T and delta must be in (0, 1)")
    return math.ceil(math.log(2 * n_outcomes / delta) / (2 * epsilon_t**2))


class OutcomeLearner:
    """Counts branches per key; vectorised predictions over many keys.

    ``n_branches[k]`` is the number of branches of key k (padded to the largest), ``no_change[k]``
    the index of its branch that changes nothing (the environment adds a virtual one where a key
    has none), and a ``deterministic`` key (one branch) is known from the start.
    """

    kind = "abstract"

    def __init__(self, n_branches: np.ndarray, no_change: np.ndarray, deterministic: np.ndarray,
                 samples: int) -> None:
        if samples < 1:
            raise ProtocolError(f"the sample size must be at least 1, not {samples}")
        self.samples = samples
        self.n_branches = np.asarray(n_branches, dtype=np.int64)
        self.no_change = np.asarray(no_change, dtype=np.int64)
        self.deterministic = np.asarray(deterministic, dtype=bool)
        width = int(self.n_branches.max(initial=1))
        self.counts = np.zeros((len(self.n_branches), width), dtype=np.int64)
        self.snapshot = np.zeros_like(self.counts)  # what is predicted
        self.ambiguous = 0
        self.tally = Tally()

    @property
    def n_keys(self) -> int:
        return len(self.n_branches)

    def totals(self, keys: np.ndarray) -> np.ndarray:
        """The observations behind the current estimates."""
        return self.snapshot[keys].sum(axis=1)

    def estimates(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(empirical distributions, learned mask); a deterministic key has all its mass on its
        one branch."""
        totals = self.totals(keys)
        probs = self.snapshot[keys] / np.maximum(totals, 1)[:, None]
        deterministic = self.deterministic[keys]
        probs[deterministic] = 0.0
        probs[deterministic, 0] = 1.0
        return probs, (totals >= self.samples) | deterministic

    def observe(self, key: int, consistent: np.ndarray) -> bool:
        """Count one observation of the branches ``consistent`` with it; True when this key's
        prediction changed (at m, 2m, 4m, ... observations)."""
        matches = np.flatnonzero(consistent)
        if len(matches) == 0:
            raise ProtocolError("an observed transition matches none of the action's known "
                                "outcomes")
        if len(matches) > 1:
            self.ambiguous += 1
            return False
        self.counts[key, matches[0]] += 1
        total = int(self.counts[key].sum())
        ratio = total // self.samples
        if total % self.samples or ratio & (ratio - 1):  # not m times a power of two
            return False
        self.snapshot[key] = self.counts[key]
        return True

    def predict(self, keys: np.ndarray) -> Predictions:
        """Per key: the predicted distribution over its branches, where known."""
        raise NotImplementedError

    def learned(self, key: int) -> np.ndarray | None:
        """The distribution the key's estimate gives once learned, else None."""
        probs, learned = self.estimates(np.array([key]))
        return probs[0, : self.n_branches[key]] if learned[0] else None


class KWIKOutcomes(OutcomeLearner):
    kind = "kwik"

    def predict(self, keys: np.ndarray) -> Predictions:
        return Predictions(*self.estimates(keys))


class MBPOutcomes(OutcomeLearner):
    kind = "mbp"

    def predict(self, keys: np.ndarray) -> Predictions:
        probs, learned = self.estimates(keys)
        pessimistic = np.flatnonzero(~learned)
        probs[pessimistic] = 0.0
        probs[pessimistic, self.no_change[keys[pessimistic]]] = 1.0
        return Predictions(probs, np.ones(len(keys), dtype=bool))


OUTCOME_LEARNERS: dict[str, type[OutcomeLearner]] = {"kwik": KWIKOutcomes, "mbp": MBPOutcomes}
