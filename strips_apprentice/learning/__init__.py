"""Model learners behind one interface (predict / observe, with an explicit "don't know")."""

from strips_apprentice.learning.interface import DONT_KNOW, Predictions, Tally
from strips_apprentice.learning.outcomes import (
    GRANULARITIES,
    OUTCOME_LEARNERS,
    KWIKOutcomes,
    MBPOutcomes,
    OutcomeLearner,
    hoeffding_samples,
)
from strips_apprentice.learning.preconditions import (
    KWIKConjunction,
    KWIKMBDisjunction,
    MBPConjunction,
    PreconditionLearner,
)
from strips_apprentice.learning.rewards import (
    REWARD_LEARNERS,
    KWIKLinearRegression,
    LeastSquaresRewards,
    RewardLearner,
    ridge_for,
)

__all__ = ["DONT_KNOW", "GRANULARITIES", "OUTCOME_LEARNERS", "REWARD_LEARNERS",
           "KWIKConjunction", "KWIKLinearRegression", "KWIKMBDisjunction", "KWIKOutcomes",
           "LeastSquaresRewards", "MBPConjunction", "MBPOutcomes", "OutcomeLearner",
           "PreconditionLearner", "Predictions", "RewardLearner", "Tally", "hoeffding_samples",
           "ridge_for"]
