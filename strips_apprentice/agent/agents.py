"""Learning agents: (precondition learner, outcome learner) pairs planning on the mixed model.

The mixed model of section 3.2: every "don't know" (a precondition or an outcome distribution)
becomes a transition to the absorbing trap state S_max, worth exactly the optimistic bound of
:mod:`strips_apprentice.agent.bounds` at every steps-to-go (or R_max per step, as in the paper,
when ``rmax`` is given); predictions that may be mistakes are trusted. The agent replans only
when a prediction changed.

The three agents of Figure 2: ``kwik`` (KWIK preconditions, KWIK probabilities), ``mbp`` (MBP
both) and ``kwik-mbp`` (MBP preconditions with KWIK probabilities, as in section 3.2). Any pair can
be configured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from strips_apprentice.agent.compact import compact_layout
from strips_apprentice.agent.environment import LearningEnvironment
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import ArrayMDP
from strips_apprentice.learning import (
    FALSE,
    GRANULARITIES,
    TRUE,
    UNKNOWN,
    KnownOutcomes,
    KWIKConjunction,
    KWIKMBDisjunction,
    KWIKOutcomes,
    MBPConjunction,
    MBPOutcomes,
    OutcomeLearner,
    PreconditionLearner,
    Tally,
    hoeffding_samples,
)
from strips_apprentice.learning.features import SchemaFeatures, extended_states, schema_features
from strips_apprentice.planning import Solution, backward_induction, value_iteration

PRECONDITION_LEARNERS = ("mbp", "kwik", "kwik-mb")
CHUNK_ROWS = 1 << 16  # rows whose literals are evaluated at once when predictions change
OUTCOME_LEARNERS = ("mbp", "kwik")
AGENTS: dict[str, tuple[str, str]] = {
    "kwik": ("kwik", "kwik"),
    "mbp": ("mbp", "mbp"),
    "kwik-mbp": ("mbp", "kwik"),
}


@dataclass(frozen=True)
class AgentSettings:
    """Accuracy settings (section 3.2), practical defaults.

    ``epsilon_t`` is the accuracy of the outcome probabilities: a prediction further than that
    from the truth is a mistake (Definition 2). ``samples`` is m, the observations per outcome
    parameter before its distribution is trusted (None: :func:`hoeffding_samples` of epsilon_t
    and delta, 55 for the defaults). ``delta`` and ``min_effect_probability`` fix how many
    failures make a KWIK negative. ``kwik_size`` bounds the KWIK conjunctions (None: the largest
    size whose version space has at most 200,000 hypotheses).
    """

    preconditions: str = "mbp"
    outcomes: str = "kwik"
    granularity: str = "schema"
    samples: int | None = None
    delta: float = 0.05
    min_effect_probability: float = 0.1
    epsilon_t: float = 0.2
    kwik_size: int | None = None
    replan_every_step: bool = False

    def __post_init__(self) -> None:
        if self.preconditions not in PRECONDITION_LEARNERS:
            raise ProtocolError(f"unknown precondition learner '{self.preconditions}' "
                                f"(one of {', '.join(PRECONDITION_LEARNERS)})")
        if self.outcomes not in OUTCOME_LEARNERS:
            raise ProtocolError(f"unknown outcome learner '{self.outcomes}' "
                                f"(one of {', '.join(OUTCOME_LEARNERS)})")
        if self.granularity not in GRANULARITIES:
            raise ProtocolError(f"unknown granularity '{self.granularity}' "
                                f"(one of {', '.join(GRANULARITIES)})")

    @classmethod
    def preset(cls, name: str, **overrides: object) -> AgentSettings:
        if name not in AGENTS:
            raise ProtocolError(f"unknown agent '{name}' (one of {', '.join(AGENTS)})")
        pre, out = AGENTS[name]
        return cls(preconditions=pre, outcomes=out, **overrides)  # type: ignore[arg-type]

    @staticmethod
    def theory(epsilon: float, delta: float, gamma: float, k: float, v_max: float,
               n_outcomes: int) -> dict[str, float]:
        """Section 3.2's accuracies and the Hoeffding sample size they need: epsilon_R =
        epsilon (1-gamma)/(16k), epsilon_T = epsilon (1-gamma)^2/(16 k gamma V_max), and m with
        every outcome probability within epsilon_T with probability 1-delta."""
        if not 0 < gamma < 1:
            raise ProtocolError("the theory settings need 0 < gamma < 1")
        epsilon_r = epsilon * (1 - gamma) / (16 * k)
        epsilon_t = min(epsilon * (1 - gamma) ** 2 / (16 * k * gamma * max(v_max, 1e-12)),
                        0.5)
        return {"epsilon_r": epsilon_r, "epsilon_t": epsilon_t,
                "samples": hoeffding_samples(epsilon_t, delta, max(n_outcomes, 1))}


@dataclass
class AgentCounts:
    replans: int = 0
    steps: int = 0
    unknown_successors: int = 0
    precondition: Tally = field(default_factory=Tally)
    outcome: Tally = field(default_factory=Tally)

    @property
    def total(self) -> Tally:
        return self.precondition.add(self.outcome)


class Agent:
    """A model-based learner on a :class:`LearningEnvironment`."""

    def __init__(self, env: LearningEnvironment, settings: AgentSettings) -> None:
        self.env = env
        self.settings = settings
        self.counts = AgentCounts()
        self.learn_preconditions = "preconditions" in env.hidden
        self.learn_probabilities = "probabilities" in env.hidden
        self.features = schema_features(env.task)
        self.extended = extended_states(env.task, env.states)
        lay = env.layout
        self.schema_of_action = np.zeros(env.n_actions, dtype=np.int64)
        self.local_of_action = np.zeros(env.n_actions, dtype=np.int64)
        self.schemas = list(self.features)
        for i, name in enumerate(self.schemas):
            feats = self.features[name]
            self.schema_of_action[feats.actions] = i
            self.local_of_action[feats.actions] = np.arange(len(feats.actions))
        # told the preconditions, the agent reads them off the true model and learns none
        self.precondition_learners = {
            name: self._precondition_learner(name, feats) for name, feats in self.features.items()
        } if self.learn_preconditions else {}
        n_keys = (len(self.schemas) if settings.granularity == "schema"
                  else len(env.states) * env.n_actions)
        learner_class = {"kwik": KWIKOutcomes, "mbp": MBPOutcomes}[settings.outcomes]
        if not self.learn_probabilities:
            learner_class = KnownOutcomes
        self.samples = settings.samples or hoeffding_samples(settings.epsilon_t, settings.delta)
        self.outcome_learner: OutcomeLearner = learner_class(n_keys, env.max_outcomes,
                                                             self.samples)
        # per row of the layout (trap row excluded): state, action, parameter key
        self.row_state = np.repeat(lay.row_states, env.n_actions)
        self.row_action = np.tile(np.arange(env.n_actions), len(lay.row_states))
        self.row_key = self._key(self.row_state, self.row_action)
        self._outcome_groups = self._group_rows()
        # attempts that look the same whether or not the action applies (every outcome keeps
        # the state and pays the step reward): the agent knows their value without learning
        self.row_noop = env.no_op[self.row_state, self.row_action]
        row_schema = self.schema_of_action[self.row_action]
        self.schema_rows = {name: np.flatnonzero(row_schema == i)
                            for i, name in enumerate(self.schemas)}
        self.pre_codes = np.zeros(len(self.row_state), dtype=np.int8)
        for name in self.schemas:
            self._predict_preconditions(name)
        self.solution: Solution | None = None
        self.model: ArrayMDP | None = None
        self.mixed: np.ndarray | None = None
        self.values: np.ndarray | None = None
        self._dirty = True

    # ------------------------------------------------------------------ learners
    def _precondition_learner(self, name: str, feats: SchemaFeatures) -> PreconditionLearner:
        names = feats.literal_names()
        s = self.settings
        if s.preconditions == "mbp":
            return MBPConjunction(name, names)
        if s.preconditions == "kwik":
            inputs = len(feats.actions) * len(self.env.layout.row_states)
            return KWIKConjunction(name, names, size=s.kwik_size, delta=s.delta,
                                   min_effect_probability=s.min_effect_probability,
                                   inputs=inputs)
        return KWIKMBDisjunction(name, names, delta=s.delta,
                                 min_effect_probability=s.min_effect_probability)

    def _key(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        if self.settings.granularity == "schema":
            return self.schema_of_action[actions]
        return states * self.env.n_actions + actions

    def _literals(self, name: str, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        feats = self.features[name]
        return feats.literals(self.extended, self.local_of_action[actions], states)

    def _predict_preconditions(self, name: str) -> None:
        rows = self.schema_rows[name]
        if not self.learn_preconditions:
            truth = self.env.applicable[self.row_state[rows], self.row_action[rows]]
            self.pre_codes[rows] = np.where(truth, TRUE, FALSE)
            return
        learner = self.precondition_learners[name]
        per_line = len(self.features[name].actions)
        step = max(1, CHUNK_ROWS // max(per_line, 1))  # states at a time: a bounded matrix
        for start in range(0, len(self.env.layout.row_states), step):
            codes = learner.predict(self._schema_literals(name, slice(start, start + step)))
            self.pre_codes[rows[start * per_line: start * per_line + len(codes)]] = codes

    def _schema_literals(self, name: str, lines: slice = slice(None)) -> np.ndarray:
        """The literals of the schema's rows in these non-goal states (``schema_rows`` order:
        state by state, the schema's actions in id order), gathered a column per (action,
        feature): no index array per (row, feature)."""
        feats = self.features[name]
        states = self.env.layout.row_states[lines]
        values = self.extended[states][:, feats.source].reshape(
            len(states) * len(feats.actions), feats.n_features)
        return np.concatenate([values, ~values], axis=1)

    # ------------------------------------------------------------------ the mixed model
    def _group_rows(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(a row of each group, the group of each row): rows whose outcome prediction is the
        same, predicted once per group. Per schema (or told), the prediction depends on the
        action alone (its key, outcome count and no-change outcome); per (state, action),
        every row is its own group (None)."""
        env = self.env
        if (self.learn_probabilities and self.settings.granularity != "schema") or \
                not len(self.row_state):
            return None
        actions = np.arange(env.n_actions)
        n = int(env.max_outcomes) + 1
        code = (self.schema_of_action * n + env.n_outcomes) * (n + 1) + env.no_change + 1 \
            if self.learn_probabilities else actions
        _, first, action_group = np.unique(code, return_index=True, return_inverse=True)
        # the row of (first non-goal state, action a) is row a
        return first, action_group.ravel()[self.row_action]

    def mixed_probabilities(self) -> np.ndarray:
        """(rows, slots) probabilities of the mixed model (section 3.2)."""
        env, lay = self.env, self.env.layout
        k = env.max_outcomes
        if self._outcome_groups is None:
            first = group = np.arange(len(self.row_state))
        else:
            first, group = self._outcome_groups
        actions = self.row_action[first]
        if self.learn_probabilities:
            deterministic = env.n_outcomes[actions] == 1
            probs, none, unknown = self.outcome_learner.predict(
                self.row_key[first], deterministic, env.no_change[actions])
        else:
            probs = env.probability[actions]
            none = 1.0 - probs.sum(axis=1)
            unknown = np.zeros(len(actions), dtype=bool)
        pre = np.where(self.row_noop, FALSE, self.pre_codes)
        if self._outcome_groups is not None:
            return self._mixed_by_group(pre, group, probs, none, unknown)
        trusted = (pre == TRUE) & ~unknown
        prob = np.zeros((len(self.row_state) + 1, lay.slots))
        prob[:-1, :k] = probs
        prob[:-1, :k][~trusted] = 0.0
        prob[:-1, k] = pre == FALSE
        prob[:-1, k][trusted] += none[trusted]
        prob[:-1, k + 1] = (pre == UNKNOWN) | ((pre == TRUE) & unknown)
        prob[-1, k + 1] = 1.0
        return np.clip(prob, 0.0, 1.0, out=prob)

    def _mixed_by_group(self, pre: np.ndarray, group: np.ndarray, probs: np.ndarray,
                        none: np.ndarray, unknown: np.ndarray) -> np.ndarray:
        """:meth:`mixed_probabilities` from one (slots,) row per group and two more, "nothing
        happens" and "the trap", picked per row: one gather, no (rows, outcomes) temporaries."""
        k, n = self.env.max_outcomes, len(probs)
        rows = np.zeros((n + 2, self.env.layout.slots))
        rows[:n, :k] = probs
        rows[:n, k] = none
        rows[n, k] = 1.0  # held inapplicable: a self-loop
        rows[n + 1, k + 1] = 1.0  # don't know: the trap
        rows[:n][unknown] = rows[n + 1]
        np.clip(rows, 0.0, 1.0, out=rows)
        pick = group.copy()
        pick[pre == FALSE] = n
        pick[pre == UNKNOWN] = n + 1
        prob = np.empty((len(pick) + 1, rows.shape[1]))
        np.take(rows, pick, axis=0, out=prob[:-1], mode="clip")  # "clip": unbuffered
        prob[-1] = rows[n + 1]  # the trap's own row
        return prob

    def plan(self) -> Solution:
        """Solve the current mixed model (only when a prediction changed since the last plan)."""
        if not self._dirty and self.solution is not None:
            return self.solution
        env = self.env
        self.mixed = self.mixed_probabilities()  # on the layout: U_T is valued in it
        self.model = compact_layout(env.layout, self.mixed).mdp  # duplicate rows merged
        if math.isinf(env.horizon):
            self.solution = value_iteration(self.model, env.gamma, initial_values=self.values)
            self.values = self.solution.values
        else:
            self.solution = backward_induction(self.model, int(env.horizon), env.gamma)
        self.counts.replans += 1
        self._dirty = False
        return self.solution

    def expected_utility(self, state: int | None = None) -> float:
        """U_A(s): the value of the agent's policy in its own (mixed) model."""
        solution = self.plan()
        return float(solution.values[self.env.initial_state if state is None else state])

    def act(self, state: int, steps_to_go: int) -> int:
        """The ground action the agent's plan takes in ``state``."""
        solution = self.plan()
        row = int(solution.policy_at(max(steps_to_go, 1))[state])
        if row < 0:
            raise ProtocolError(f"the agent has no action in state {state}")
        return int(self.model.row_action[row]) if self.model is not None else 0

    # ------------------------------------------------------------------ observation
    def observe(self, state: int, action: int, next_state: int) -> None:
        """Update the learners with one transition (the agent's own or a teacher's), counting
        the predictions made on it first (K, M and P, Definitions 1, 2 and 5)."""
        env = self.env
        self.counts.steps += 1
        changed = next_state != state
        truth = bool(env.applicable[state, action])
        name = self.schemas[self.schema_of_action[action]]
        # "no change" says something about the precondition only where an outcome of the
        # action would change this state or its reward (the agent knows the effects)
        informative = changed or not env.no_op[state, action]
        learner = self.precondition_learners.get(name)
        if learner is not None:
            literals = self._literals(name, np.array([state]), np.array([action]))[0]
            prediction = learner.predict(literals[None, :])[0]
            _score(learner.tally, prediction, truth)
            _score(self.counts.precondition, prediction, truth)
            if informative and learner.observe(literals, changed):
                self._predict_preconditions(name)
                self._dirty = True
        held = truth if learner is None else changed or (
            learner.sure_when_true and self._precondition_code(state, action) == TRUE)
        if self.learn_probabilities and truth:
            self._score_outcomes(state, action)
        consistent = env.consistent_outcomes(state, action, next_state)
        if self.settings.granularity == "tabular" and consistent.any():
            # per state and action, outcomes with the same successor are one parameter: the
            # first of them carries it, so no observation is ambiguous
            consistent = np.arange(len(consistent)) == int(np.argmax(consistent))
        if self.learn_probabilities and held and consistent.any():
            key = int(self._key(np.array([state]), np.array([action]))[0])
            if self.outcome_learner.observe(key, consistent):
                self._dirty = True
        if self.settings.replan_every_step:
            self._dirty = True

    def _precondition_code(self, state: int, action: int) -> int:
        row = int(self.env.layout.row_of(np.array([state]), np.array([action]))[0])
        return int(self.pre_codes[row])

    def _score_outcomes(self, state: int, action: int) -> None:
        env = self.env
        key = self._key(np.array([state]), np.array([action]))
        deterministic = env.n_outcomes[[action]] == 1
        probs, none, unknown = self.outcome_learner.predict(key, deterministic,
                                                            env.no_change[[action]])
        tally = self.outcome_learner.tally
        for t in (tally, self.counts.outcome):
            t.predictions += 1
        if unknown[0]:
            tally.dont_knows += 1
            self.counts.outcome.dont_knows += 1
            return
        # compare the distributions over next states (outcomes with one successor here are one)
        k = int(env.n_outcomes[action])
        successors = env.successor[state, action, :k]
        index = {int(s): i for i, s in enumerate(dict.fromkeys(successors.tolist()))}
        slots = np.array([index[int(s)] for s in successors])
        size = len(index) + 1  # the last: "nothing happens" beyond the listed outcomes
        predicted = np.bincount(slots, weights=probs[0, :k], minlength=size)
        predicted[-1] += none[0]
        truth = np.bincount(slots, weights=env.probability[action, :k], minlength=size)
        truth[-1] += max(0.0, 1.0 - env.probability[action, :k].sum())
        if float(np.max(np.abs(predicted - truth))) > self.settings.epsilon_t:
            tally.mistakes += 1
            self.counts.outcome.mistakes += 1
            stay = index.get(state)
            predicted_nothing = predicted[-1] + (predicted[stay] if stay is not None else 0.0)
            true_nothing = truth[-1] + (truth[stay] if stay is not None else 0.0)
            if predicted_nothing > true_nothing:  # the error lowers the action's value
                tally.pessimistic += 1
                self.counts.outcome.pessimistic += 1

    # ------------------------------------------------------------------ the learned model
    def learned_preconditions(self) -> dict[str, list[str] | None]:
        return {n: lr.conjunction() for n, lr in self.precondition_learners.items()}

    def learned_counts(self) -> dict[str, np.ndarray]:
        """Per schema (schema granularity): the outcome counts behind the estimates."""
        if self.settings.granularity != "schema":
            return {}
        env = self.env
        return {name: self.outcome_learner.snapshot[i, : env.n_outcomes[
            int(self.features[name].actions[0])]] for i, name in enumerate(self.schemas)
            if len(self.features[name].actions)}

    def learned_probabilities(self) -> dict[str, np.ndarray | None]:
        """Per schema (schema granularity): the predicted distribution, None while unknown."""
        out: dict[str, np.ndarray | None] = {}
        if self.settings.granularity != "schema":
            return out
        env = self.env
        for i, name in enumerate(self.schemas):
            action = int(self.features[name].actions[0]) if len(self.features[name].actions) \
                else 0
            if not self.learn_probabilities:
                out[name] = env.probability[action, : env.n_outcomes[action]]
                continue
            counts = self.outcome_learner.snapshot[i, : env.n_outcomes[action]]
            total = counts.sum()
            deterministic = env.n_outcomes[action] == 1
            if deterministic:
                out[name] = np.ones(1)
            elif total >= self.samples:
                out[name] = counts / total
            else:
                out[name] = None
        return out


def _score(tally: Tally, prediction: np.int8, truth: bool) -> None:
    tally.predictions += 1
    if prediction == UNKNOWN:
        tally.dont_knows += 1
    elif bool(prediction == TRUE) != truth:
        tally.mistakes += 1
        if prediction == FALSE:  # predicting "not applicable" can only lower values
            tally.pessimistic += 1
