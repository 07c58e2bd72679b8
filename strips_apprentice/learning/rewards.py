"""Reward learners (the paper's L_R): the reward of a transition is linear in known features.

The agent is told the structure of the rewards (every reward term with the condition it sits
under, the step reward, the goal reward) but not their amounts: a transition's features ``x``
(how often each term fired) and its reward ``r = x . w`` for unknown weights ``w``. Both learners
keep ``A = lambda I + sum x x^T`` and ``b = sum r x``.

- :class:`KWIKLinearRegression`, after Li, Littman, Walsh and Strehl's KWIK linear regression
  (the paper's reference [7]; Walsh, Szita, Diuk and Littman, UAI 2009). It answers a query x
  only when x lies within what the data pins down, ``x^T A^{-1} x <= tau`` (the query's norm
  under the inverse regularised covariance), with the ridge estimate ``x^T A^{-1} b``; else
  "don't know".

  *Don't-know bound.* Each don't-know on an input that is then observed multiplies ``det A`` by
  ``1 + x^T A^{-1} x > 1 + tau``; ``det A`` starts at ``lambda^d`` and is at most
  ``(lambda + T L^2 / d)^d`` after T observations with ``|x| <= L`` (trace bound), so the number
  of such don't-knows is at most ``d ln(1 + T L^2 / (lambda d)) / ln(1 + tau)``
  (:meth:`KWIKLinearRegression.dont_know_bound`).

  *Accuracy.* With noise-free rewards, ``A^{-1} b = w - lambda A^{-1} w``, so an answer's error is
  ``lambda |x^T A^{-1} w| <= sqrt(lambda tau) |w|``; the learner sets ``lambda`` to make this at
  most ``epsilon`` for weights with ``|w| <= w_bound`` (:func:`ridge_for`). PPDDL rewards are
  noise-free (a transition's reward is fixed by its outcome and the state), so tau may be
  large without hurting accuracy; the default tau = 4 answers after one observation of a
  direction (``x^T A^{-1} x = |x|^2 / (lambda + |x|^2) < 1``) and for sums of up to four
  separately observed orthogonal directions.
- :class:`LeastSquaresRewards`, the MBP counterpart: always answers, with the minimum-norm least
  squares weights (0 along any direction of the features never observed, e.g. a term never
  seen alone).

KWIK regression updates its answers on every observation (``A^{-1}`` by the Sherman-Morrison
formula), least squares at observation counts that are powers of two; both report a change,
which makes the agent replan, only when a don't-know input was observed or the count reaches a
power of two: the answers in between move by less than their accuracy.
"""

from __future__ import annotations

import math

import numpy as np

from strips_apprentice.errors import ProtocolError
from strips_apprentice.learning.interface import Predictions, Tally


def ridge_for(epsilon: float, tau: float, w_bound: float) -> float:
    """The regulariser lambda making every answer epsilon-accurate (noise-free rewards) for
    weights of norm at most ``w_bound``: sqrt(lambda tau) w_bound <= epsilon."""
    if epsilon <= 0 or tau <= 0:
        raise ProtocolError("the reward accuracy and threshold must be positive")
    return (epsilon / (math.sqrt(tau) * max(w_bound, 1e-12))) ** 2


class RewardLearner:
    """Linear reward learning over ``n_features`` features (see the module docstring)."""

    kind = "abstract"

    def __init__(self, n_features: int, ridge: float, threshold: float = 4.0) -> None:
        self.n_features = n_features
        self.threshold = threshold
        self.ridge = ridge
        self.covariance = ridge * np.eye(n_features)
        self.target = np.zeros(n_features)
        self.observations = 0
        self.tally = Tally()
        self.weights = np.zeros(n_features)
        self._inverse = np.eye(n_features) / ridge

    def predict(self, features: np.ndarray) -> Predictions:
        """Rewards of (..., n_features) feature rows, where known."""
        raise NotImplementedError

    def observe(self, x: np.ndarray, reward: float) -> bool:
        """Learn one (features, reward) pair; True when the answers changed."""
        unknown = not bool(self.predict(x[None, :]).known[0])
        self.covariance += np.outer(x, x)
        self.target += reward * x
        self.observations += 1
        n = self.observations
        changed = unknown or not n & (n - 1)
        self._update(x, changed)
        return changed

    def _update(self, x: np.ndarray, changed: bool) -> None:
        """Bring the answers up to date after observing ``x``."""
        u = self._inverse @ x
        self._inverse -= np.outer(u, u) / (1.0 + x @ u)  # Sherman-Morrison
        self.weights = self._inverse @ self.target


class KWIKLinearRegression(RewardLearner):
    """KWIK linear regression: answers only where ``x^T A^{-1} x <= threshold``."""

    kind = "kwik"

    def uncertainty(self, features: np.ndarray) -> np.ndarray:
        """x^T A^{-1} x per feature row."""
        return np.einsum("...i,ij,...j->...", features, self._inverse, features)

    def predict(self, features: np.ndarray) -> Predictions:
        return Predictions(features @ self.weights,
                           self.uncertainty(features) <= self.threshold)

    def dont_know_bound(self, observations: int, feature_norm: float) -> float:
        """The most don't-knows on observed inputs after ``observations`` of them with features
        of norm at most ``feature_norm``: d ln(1 + T L^2/(lambda d)) / ln(1 + tau)."""
        d = self.n_features
        return d * math.log1p(observations * feature_norm**2 / (self.ridge * max(d, 1))) \
            / math.log1p(self.threshold)


class LeastSquaresRewards(RewardLearner):
    """The MBP reward learner: minimum-norm least squares, always an answer."""

    kind = "mbp"

    def __init__(self, n_features: int, ridge: float = 1.0, threshold: float = 4.0) -> None:
        super().__init__(n_features, 1.0, threshold)  # no ridge: least squares proper
        self.covariance = np.zeros((n_features, n_features))

    def _update(self, x: np.ndarray, changed: bool) -> None:
        if changed:
            self.weights = np.linalg.pinv(self.covariance, hermitian=True) @ self.target

    def predict(self, features: np.ndarray) -> Predictions:
        return Predictions(features @ self.weights, np.ones(features.shape[:-1], dtype=bool))


REWARD_LEARNERS: dict[str, type[RewardLearner]] = {"kwik": KWIKLinearRegression,
                                                   "mbp": LeastSquaresRewards}
