"""Learning agents: a precondition learner, an outcome learner and a reward learner planning on
the mixed model.

The mixed model of section 3.2: every "don't know" (a precondition, an outcome distribution, or
a reward) becomes a transition to the absorbing trap state S_max, worth exactly the optimistic
bound of :mod:`strips_apprentice.agent.bounds` at every steps-to-go (or R_max per step, as in
the paper, when ``rmax`` is given); predictions that may be mistakes are trusted. The agent
plans on the model with its duplicate certain rows merged (:mod:`~strips_apprentice.agent.compact`)
and replans only when a prediction changed.

**Unknown outcome distributions, by default (beyond the paper).** Where the only "don't know"
of a (state, action) is its outcome distribution (the precondition is known to hold, the
rewards are known), the agent still knows the outcomes themselves (their add and delete
lists), so the action is worth at most its best outcome: max over outcomes o of
r_o + gamma V(s'_o), with V the model's own (optimistic) values. ``unknown_outcomes="best"``
plans such a row as that maximum (one certain row per outcome, the planner taking the best:
:func:`~strips_apprentice.agent.compact.best_outcome_rows`); ``"trap"`` sends it to S_max as
the paper does. Both are optimistic, so Definition 5's KWIK rows make no pessimistic mistake
and U_T <= U_A still holds (U_T values the teacher's rows the same way); the best outcome is
the tighter bound. Where an outcome is rarely reachable (a tyre change needs a flat tyre and
a spare), the trap's worth (the goal reward at once) draws the agent away from the goal to
seek it, episode after episode, and its return stays near 0; the best outcome makes it
explore such an action where it lies on the way to the goal (issue 17, item 5).

The agents of Figure 2 (:data:`AGENTS`): ``kwik`` (KWIK everywhere), ``mbp`` (MBP everywhere),
``kwik-mbp`` (MBP preconditions with KWIK probabilities and rewards: the blocks-world mix of
section 4.2) and ``kwik-mbp-dbn`` (MBP factored transitions, given the DBN structure, with KWIK
linear-regression rewards: the Wumpus mix of section 4.2). Any combination can be configured;
adding a learner is one class and one line in its registry.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from strips_apprentice.agent.compact import best_outcome_rows, compact_layout
from strips_apprentice.agent.environment import LearningEnvironment, lowest_of
from strips_apprentice.agent.layout import PairSlots
from strips_apprentice.agent.saved import SavedLearners, load_into, read_learners, save_learners
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import ArrayMDP
from strips_apprentice.learning import (
    GRANULARITIES,
    OUTCOME_LEARNERS,
    REWARD_LEARNERS,
    KWIKConjunction,
    KWIKMBDisjunction,
    MBPConjunction,
    OutcomeLearner,
    PreconditionLearner,
    RewardLearner,
    Tally,
    hoeffding_samples,
    ridge_for,
)
from strips_apprentice.learning.features import extended_states, schema_features
from strips_apprentice.planning import Solution, solve


def _mbp(name: str, names: list[str], settings: AgentSettings, inputs: int
         ) -> PreconditionLearner:
    return MBPConjunction(name, names)


def _kwik(name: str, names: list[str], settings: AgentSettings, inputs: int
          ) -> PreconditionLearner:
    return KWIKConjunction(name, names, size=settings.kwik_size, delta=settings.delta,
                           min_effect_probability=settings.min_effect_probability, inputs=inputs)


def _kwik_mb(name: str, names: list[str], settings: AgentSettings, inputs: int
             ) -> PreconditionLearner:
    return KWIKMBDisjunction(name, names, delta=settings.delta,
                             min_effect_probability=settings.min_effect_probability)


PRECONDITION_LEARNERS: dict[str, Callable[[str, list[str], AgentSettings, int],
                                          PreconditionLearner]] = {
    "mbp": _mbp, "kwik": _kwik, "kwik-mb": _kwik_mb}
"""Precondition learners by name: a factory of (schema, literal names, settings, inputs)."""

UNKNOWN_OUTCOMES = {
    "best": "an unknown outcome distribution is worth its best outcome (the default)",
    "trap": "an unknown outcome distribution is a step into S_max (the paper)"}
"""How the mixed model reads an outcome distribution not yet known (the module docstring)."""

CHUNK_ROWS = 1 << 16  # rows whose literals are evaluated at once when predictions change

AGENTS: dict[str, dict[str, str]] = {
    "kwik": {"preconditions": "kwik", "outcomes": "kwik", "rewards": "kwik"},
    "mbp": {"preconditions": "mbp", "outcomes": "mbp", "rewards": "mbp"},
    "kwik-mbp": {"preconditions": "mbp", "outcomes": "kwik", "rewards": "kwik"},
    "kwik-mbp-dbn": {"preconditions": "mbp", "outcomes": "mbp", "rewards": "kwik",
                     "granularity": "factored"},
}
"""The agents by name: the learners (and granularity) each one fixes."""


COMMAND_LINE_EXPLORE_DEAD_ENDS = True
"""``explore_dead_ends`` for ``learn`` and ``teach`` (their ``--no-explore-dead-ends`` turns it
off): measured never to hurt (issue 17). :class:`AgentSettings` and the experiment files keep
the paper's agent, with it off."""


@dataclass(frozen=True)
class AgentSettings:
    """Learners and accuracy settings (section 3.2), practical defaults.

    ``epsilon_t`` is the accuracy of the outcome probabilities: a prediction further than that
    from the truth is a mistake (Definition 2). ``samples`` is m, the observations per outcome
    parameter before its distribution is trusted (None: :func:`hoeffding_samples` of epsilon_t
    and delta, 55 for the defaults). ``delta`` and ``min_effect_probability`` fix how many
    failures make a KWIK negative. ``kwik_size`` bounds the KWIK conjunctions (None: the largest
    size whose version space has at most 200,000 hypotheses). ``epsilon_r`` is the accuracy of
    learned rewards (a mistake past it) and ``reward_threshold`` the KWIK linear regression's
    bound tau on ``x^T A^{-1} x``. ``explore_dead_ends`` (beyond the paper, off by default): see
    :meth:`Agent.dead_end_action`. ``unknown_outcomes`` (``best`` by default, beyond the paper;
    ``trap`` is the paper's): how an outcome distribution not yet known is planned, see the
    module docstring.
    """

    preconditions: str = "mbp"
    outcomes: str = "kwik"
    rewards: str = "kwik"
    granularity: str = "schema"
    samples: int | None = None
    delta: float = 0.05
    min_effect_probability: float = 0.1
    epsilon_t: float = 0.2
    epsilon_r: float = 0.1
    reward_threshold: float = 4.0
    kwik_size: int | None = None
    replan_every_step: bool = False
    explore_dead_ends: bool = False
    unknown_outcomes: str = "best"

    def __post_init__(self) -> None:
        choices: tuple[tuple[str, str, Collection[str]], ...] = (
            ("precondition learner", self.preconditions, PRECONDITION_LEARNERS),
            ("outcome learner", self.outcomes, OUTCOME_LEARNERS),
            ("reward learner", self.rewards, REWARD_LEARNERS),
            ("granularity", self.granularity, GRANULARITIES),
            ("reading of unknown outcomes", self.unknown_outcomes, UNKNOWN_OUTCOMES))
        for kind, name, registry in choices:
            if name not in registry:
                raise ProtocolError(f"unknown {kind} '{name}' (one of {', '.join(registry)})")
        if self.epsilon_r <= 0 or self.reward_threshold <= 0:
            raise ProtocolError("epsilon_r and the reward threshold must be positive")

    @classmethod
    def preset(cls, name: str, **overrides: object) -> AgentSettings:
        if name not in AGENTS:
            raise ProtocolError(f"unknown agent '{name}' (one of {', '.join(AGENTS)})")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ProtocolError(f"unknown agent setting '{unknown[0]}'")
        return cls(**{**AGENTS[name], **overrides})  # type: ignore[arg-type]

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
    ambiguous_rewards: int = 0
    """Observed rewards whose features the observation leaves open (not learned from)."""
    ambiguous_outcomes: int = 0
    """Observations of a part that two of its branches explain alike (same next state, same
    reward): its learner counts neither."""
    precondition: Tally = field(default_factory=Tally)
    outcome: Tally = field(default_factory=Tally)
    reward: Tally = field(default_factory=Tally)

    @property
    def total(self) -> Tally:
        return self.precondition.add(self.outcome).add(self.reward)


class Agent:
    """A model-based learner on a :class:`LearningEnvironment`."""

    def __init__(self, env: LearningEnvironment, settings: AgentSettings) -> None:
        if (settings.granularity == "factored") != env.factored:
            raise ProtocolError(
                "factored outcome learning needs an environment built with factored=True, and "
                "only it" if settings.granularity == "factored" else
                f"the environment is factored: learn with granularity 'factored', not "
                f"'{settings.granularity}'")
        self.env = env
        self.settings = settings
        self.counts = AgentCounts()
        self.learn_preconditions = "preconditions" in env.hidden
        self.learn_probabilities = "probabilities" in env.hidden
        self.learn_rewards = "rewards" in env.hidden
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
        inputs = len(lay.row_states)
        self.precondition_learners = {
            name: PRECONDITION_LEARNERS[settings.preconditions](
                name, feats.literal_names(), settings, len(feats.actions) * inputs)
            for name, feats in self.features.items()} if self.learn_preconditions else {}
        # per row of the layout (trap row excluded): state, action
        self.row_state, self.row_action = env.row_state, env.row_action
        self.samples = settings.samples or hoeffding_samples(settings.epsilon_t, settings.delta)
        self.outcome_learner = self._outcome_learner() if self.learn_probabilities else None
        self.reward_learner = self._reward_learner() if self.learn_rewards else None
        # attempts that look the same whether or not the action applies (every outcome keeps
        # the state and pays only the step reward): the agent knows their value without learning
        self.row_noop = env.no_op
        self.slot_valid = env.slot_exists
        self.slot_possible = self._possible_slots() if self.learn_probabilities else None
        pairs = env.aggregate == 0 if env.aggregate is not None else True
        row_schema = np.where(pairs, self.schema_of_action[self.row_action], -1)
        self.schema_rows = {name: np.flatnonzero(row_schema == i)
                            for i, name in enumerate(self.schemas)}
        """The rows of each schema's pairs (a sparse layout's aggregates excluded)."""
        self.pre_holds = np.zeros(len(self.row_state), dtype=bool)
        self.pre_known = np.ones(len(self.row_state), dtype=bool)
        n_s = len(env.states)
        self._member_actions = {name: (np.full(n_s, -1), np.full(n_s, -1))
                                for name in self.schemas}
        self._members_fixed: set[str] = set()
        self._members: tuple[np.ndarray, np.ndarray] | None = None
        """Per schema, a sparse layout's lowest member per state that the agent plans as a
        stay, and as a step into the trap (-1: none): :meth:`_predict_members`."""
        for name in self.schemas:
            self._predict_preconditions(name)
        self.solution: Solution | None = None
        self.model: ArrayMDP | None = None
        """The compact mixed model the agent planned on (its rows are the solution's)."""
        self.mixed: np.ndarray | None = None
        """The mixed model's (rows, slots) probabilities on the layout (U_T is valued in it)."""
        self.mixed_reward: np.ndarray | None = None
        """Its rewards where they are learned (None: the layout's)."""
        self.mixed_optimistic: np.ndarray | None = None
        """Its rows planned as their best outcome (``unknown_outcomes="best"``; the outcome
        slots of positive probability are the possible ones)."""
        self.plan_actions = np.zeros(0, dtype=np.int32)
        """The action of each row of the planned model (the solution's rows)."""
        self.optimistic_rows = np.zeros(0, dtype=bool)
        """The rows of the planned model that are one outcome of an unknown distribution."""
        self.values: np.ndarray | None = None
        self.plan_value: tuple[Solution, float] | None = None
        """V_A(s0) of a plan (:func:`~strips_apprentice.agent.protocols.policy_value`)."""
        self._dirty = True
        self._groups: dict[int, tuple[np.ndarray, int, int]] = {}
        self._dead_end_tries = 0
        self._changing: dict[int, np.ndarray] = {}
        self.learned_on: list[dict[str, object]] = []
        """The problems saved learners it started from saw (:meth:`load_learners`)."""

    # ------------------------------------------------------------------ saved learners
    def save_learners(self, path: str | Path) -> Path:
        """Write what the learners know to ``path`` (atomically; :mod:`~.saved`)."""
        return save_learners(self, path)

    def load_learners(self, source: str | Path | SavedLearners) -> SavedLearners:
        """Start from saved learners (a file or a :class:`~.saved.SavedLearners` read
        before), on any problem of their domain; before the first observation."""
        if self.counts.steps:
            raise ProtocolError("load saved learners into a fresh agent, before it observes")
        saved = source if isinstance(source, SavedLearners) else read_learners(source)
        load_into(self, saved)
        return saved

    # ------------------------------------------------------------------ learners
    def _outcome_learner(self) -> OutcomeLearner:
        """Keys: the parts (one per schema jointly, one per lifted part when factored), or,
        tabular, one per (state, ground action)."""
        env, parts = self.env, self.env.parts
        self.row_keys = parts.part  # (R, J)
        part_of_key = np.arange(parts.n_parts)
        if self.settings.granularity == "tabular":
            if not env.dense:
                raise ProtocolError(
                    f"tabular outcome learners keep a parameter per (state, ground action) "
                    f"pair: {len(env.states):,} states times {env.n_actions:,} actions do not "
                    "fit a dense layout here; learn per schema (the default granularity)")
            # a key per (state, action) of the whole problem, goal states' included
            n_s, n_a = len(env.states), env.n_actions
            part_of_key = np.full(n_s * n_a, -1, dtype=np.int64)
            part_of_key[self.row_state * n_a + self.row_action] = parts.part[:, 0]
            self.row_keys = np.where(self.row_keys >= 0, (self.row_state * n_a
                                                          + self.row_action)[:, None], -1)
        self.row_branch = parts.branch if env.factored else None
        safe = np.maximum(part_of_key, 0)
        return OUTCOME_LEARNERS[self.settings.outcomes](
            np.where(part_of_key >= 0, parts.n_branches[safe], 1), parts.no_change[safe],
            np.where(part_of_key >= 0, parts.deterministic[safe], True), self.samples)

    def _possible_slots(self) -> np.ndarray:
        """(R, K): the outcome slots of each row that are outcomes of the action. The virtual
        "nothing happens" branch (``environment``: added for MBP's pessimistic prediction
        where no outcome changes nothing, probability 0 by construction) is none: a row read
        as its best outcome may not "choose" it, or it would be a free wait the planner could
        take in place of the row's real outcomes."""
        parts = self.env.parts
        ids = np.arange(parts.n_parts)
        last = parts.n_branches - 1
        virtual_branch = np.where(
            (parts.n_branches > 1) & (parts.no_change == last)
            & (parts.probability[ids, np.clip(parts.no_change, 0, None)] == 0),
            parts.no_change, -1)
        part, branch = parts.part, parts.branch  # (R, J), (R, K, J)
        virtual = np.any((part[:, None, :] >= 0)
                         & (branch == virtual_branch[np.maximum(part, 0)][:, None, :]), axis=2)
        return np.asarray(self.slot_valid & ~virtual)

    def _reward_learner(self) -> RewardLearner:
        env, s = self.env, self.settings
        n = len(env.reward_names)
        self.row_features = env.reward_features  # (R, K, F)
        # the per-step reward bound is told (as R-max is): it bounds each weight's size
        bound = max(float(np.abs(env.outcome_reward).max(initial=0.0)), abs(env.rmax), 1.0)
        ridge = ridge_for(s.epsilon_r, s.reward_threshold, bound * math.sqrt(max(n, 1)))
        return REWARD_LEARNERS[s.rewards](n, ridge, s.reward_threshold)

    def _key(self, state: int, action: int, part: int) -> int:
        if self.settings.granularity == "tabular":
            return state * self.env.n_actions + action
        return part

    def _literals(self, name: str, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        feats = self.features[name]
        return feats.literals(self.extended, self.local_of_action[actions], states)

    def _predict_preconditions(self, name: str) -> None:
        """The predictions on the schema's rows and, sparse, on its members
        (:meth:`_predict_members`)."""
        rows = self.schema_rows[name]
        if not self.learn_preconditions:
            self.pre_holds[rows] = self.env.applicable[rows]
            self._predict_members(name, None)
            return
        learner = self.precondition_learners[name]
        if self.env.dense:
            per_line = len(self.features[name].actions)
            step = max(1, CHUNK_ROWS // max(per_line, 1))  # states at a time: a bounded matrix
            for start in range(0, len(self.env.layout.row_states), step):
                predicted = learner.predict(self._schema_literals(
                    name, self.env.layout.row_states[start:start + step]))
                chunk = rows[start * per_line: start * per_line + len(predicted)]
                self.pre_holds[chunk], self.pre_known[chunk] = predicted.value, predicted.known
        else:
            for start in range(0, len(rows), CHUNK_ROWS):
                chunk = rows[start:start + CHUNK_ROWS]
                predicted = learner.predict(self._literals(name, self.row_state[chunk],
                                                           self.row_action[chunk]))
                self.pre_holds[chunk], self.pre_known[chunk] = predicted.value, predicted.known
        self._predict_members(name, learner)

    def _predict_members(self, name: str, learner: PreconditionLearner | None) -> None:
        """A sparse layout's members of this schema (its actions where they do not apply),
        per state: the lowest one planned as a stay and the lowest planned as a step into the
        trap. A member is a don't-know (the trap) where its learner abstains and the action
        would change something; else a stay, where the learner says it does not apply, where
        it changes nothing, and, beyond the dense layout, where the learner says it applies
        (a learner that is never wrong on "applies", MBP's and KWIK's conjunctions where the
        truth is a conjunction of the schema's literals, never says so; where it does, the
        dense layout would plan the action's effects, which the failed attempt then refutes).
        A learner that never abstains (MBP) or told preconditions: every member a stay, the
        lowest one the state's lowest member of the schema."""
        env = self.env
        if env.dense:
            return
        actions = self.features[name].actions
        stay, trap = self._member_actions[name]
        self._members = None
        if not len(actions):
            return
        may_abstain = learner is not None and learner.kind != "mbp"
        if not may_abstain and name in self._members_fixed:
            return  # every member a stay: the same lowest one whatever is learned
        self._members_fixed.add(name)
        for block, member in env.member_blocks(actions, CHUNK_ROWS):
            unknown = np.zeros_like(member)
            if may_abstain:
                assert learner is not None
                predicted = learner.predict(self._schema_literals(name, block))
                unknown = ~predicted.known.reshape(member.shape) & member
                for j in np.flatnonzero(unknown.any(axis=0)):
                    column = np.flatnonzero(unknown[:, j])
                    unknown[column, j] &= ~env.member_no_op(block[column], int(actions[j]))
            stay[block] = lowest_of(member & ~unknown, actions)
            trap[block] = lowest_of(unknown, actions)

    def member_actions(self) -> tuple[np.ndarray, np.ndarray]:
        """(S,) each: a sparse layout's lowest member per state planned as a stay, and as a
        step into the trap, over all schemas (-1: none)."""
        if self._members is None:
            self._members = self._lowest_members()
        return self._members

    def _lowest_members(self) -> tuple[np.ndarray, np.ndarray]:
        n_s = len(self.env.states)
        big = self.env.n_actions
        stay, trap = np.full(n_s, big), np.full(n_s, big)
        for name in self.schemas:
            s, t = self._member_actions[name]
            np.minimum(stay, np.where(s >= 0, s, big), out=stay)
            np.minimum(trap, np.where(t >= 0, t, big), out=trap)
        return np.where(stay < big, stay, -1), np.where(trap < big, trap, -1)

    def _schema_literals(self, name: str, states: np.ndarray) -> np.ndarray:
        """The literals of the schema's actions in these states (state by state, the schema's
        actions in id order: a dense layout's ``schema_rows`` order), gathered a column per
        (action, feature): no index array per (row, feature)."""
        feats = self.features[name]
        values = self.extended[states][:, feats.source].reshape(
            len(states) * len(feats.actions), feats.n_features)
        return np.concatenate([values, ~values], axis=1)

    # ------------------------------------------------------------------ the mixed model
    def slot_probabilities(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(probabilities (n, K), unknown (n,)) of the outcome slots of these rows, where the
        precondition holds: the product of the predicted distributions of the active parts."""
        env = self.env
        if self.outcome_learner is None:
            return (env.probability[rows],
                    np.zeros(len(rows), dtype=bool))
        keys = self.row_keys[rows]
        valid = keys >= 0
        safe = np.where(valid, keys, 0)
        if len(rows) < self.outcome_learner.n_keys:  # only the keys these rows use
            used = safe.reshape(-1)
            safe = np.arange(len(used)).reshape(keys.shape)
            predicted = self.outcome_learner.predict(used)
        else:
            predicted = self.outcome_learner.predict(np.arange(self.outcome_learner.n_keys))
        if self.row_branch is None:  # jointly, slot o is branch o of the one part
            branch = np.arange(env.max_outcomes)[None, :, None]
        else:
            branch = self.row_branch[rows]
        theta = np.where(valid[:, None, :], predicted.value[safe[:, None, :], branch], 1.0)
        probs = theta.prod(axis=2) * self.slot_valid[rows]
        unknown = np.any(valid & ~predicted.known[safe], axis=1)
        return probs, unknown

    def mixed_probabilities(self) -> np.ndarray:
        """(rows, slots) probabilities of the mixed model (section 3.2)."""
        return self.mixed_arrays()[0]

    def mixed_arrays(self) -> tuple[np.ndarray, np.ndarray | None]:
        """(rows, slots) probabilities and, where rewards are learned, rewards of the mixed model
        (section 3.2): trusted predictions as they are, every don't-know a transition to the
        trap S_max, but with ``unknown_outcomes="best"`` a row whose only don't-know is its
        outcome distribution: that one gets 1/n on each of its n outcome slots (a marker of
        the possible outcomes, the virtual "nothing happens" excluded; :attr:`mixed_optimistic`
        flags it, and it is planned as its best outcome)."""
        return self._mixed_arrays()[:2]

    def _mixed_arrays(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
        """:meth:`mixed_arrays`, the rows planned as their best outcome, and the action each
        row stands for (-1: no row; a sparse layout's aggregates name their lowest member)."""
        env, lay = self.env, self.env.layout
        k = env.max_outcomes
        n = len(self.row_state)
        prob = np.zeros((n + 1, lay.slots))
        probs, unknown = self.slot_probabilities(np.arange(n))
        known_false = self.row_noop | (self.pre_known & ~self.pre_holds)
        trusted = ~known_false & self.pre_known & ~unknown
        prob[:-1, :k] = np.where(trusted[:, None], probs, 0.0)
        prob[:-1, k] = np.where(known_false, 1.0, 0.0) + np.where(
            trusted, np.clip(1.0 - probs.sum(axis=1), 0.0, 1.0), 0.0)
        to_trap = ~known_false & ~trusted
        keys = np.append(self.row_action, 0)
        if env.aggregate is not None:  # a sparse layout's members: a stay, a trap or none
            stay_action, trap_action = self.member_actions()
            for kind, actions in ((1, stay_action), (2, trap_action)):
                rows = np.flatnonzero(env.aggregate == kind)
                keys[rows] = actions[self.row_state[rows]]
                known_false[rows], trusted[rows], to_trap[rows] = kind == 1, False, kind == 2
        reward = None
        if self.reward_learner is not None:
            reward = lay.reward.copy()
            slots = self.reward_learner.predict(self.row_features)
            failure = self.reward_learner.predict(env.failure_features[None, :])
            reward[:-1, :k] = slots.value
            reward[:-1, k] = failure.value[0]
            to_trap |= np.any(~slots.known & (prob[:-1, :k] > 0), axis=1)
            if not failure.known[0]:
                to_trap |= prob[:-1, k] > 0
        optimistic = np.zeros(n + 1, dtype=bool)
        if self.settings.unknown_outcomes == "best":
            possible = self.slot_possible if self.slot_possible is not None else self.slot_valid
            rows = np.flatnonzero(to_trap & ~known_false & self.pre_known & self.pre_holds
                                  & unknown)  # the few candidates, not every row
            valid = possible[rows]
            keep = valid.any(axis=1)
            if self.reward_learner is not None:  # the rewards must be known to be maximised
                keep &= ~np.any(~slots.known[rows] & valid, axis=1)
            rows, valid = rows[keep], valid[keep]
            optimistic[rows] = True
            prob[rows, :k] = valid / valid.sum(axis=1, keepdims=True)
            prob[rows, k] = 0.0
            to_trap[rows] = False
        prob[:-1][to_trap] = 0.0
        prob[:-1, k + 1] = np.where(to_trap, 1.0, 0.0)
        prob[-1, k + 1] = 1.0
        return np.clip(prob, 0.0, 1.0), reward, optimistic, keys

    def plan(self) -> Solution:
        """Solve the current mixed model (only when a prediction changed since the last plan)."""
        if not self._dirty and self.solution is not None:
            return self.solution
        env = self.env
        self.mixed, self.mixed_reward, self.mixed_optimistic, keys = self._mixed_arrays()
        compact = best_outcome_rows(compact_layout(env.layout, self.mixed, self.mixed_reward,
                                                   keys), self.mixed_optimistic)
        self.model = compact.mdp
        self.plan_actions = self.model.row_action  # kept apart: the model may be dropped
        self.optimistic_rows = self.mixed_optimistic[compact.rows]
        self.solution = solve(self.model, env.gamma, env.horizon, initial_values=self.values)
        if math.isinf(env.horizon):  # the next plan starts from these values
            self.values = self.solution.values
        self.counts.replans += 1
        self._dirty = False
        return self.solution

    def expected_utility(self, state: int | None = None) -> float:
        """U_A(s): the value of the agent's policy in its own (mixed) model."""
        solution = self.plan()
        return float(solution.values[self.env.initial_state if state is None else state])

    def act(self, state: int, steps_to_go: int) -> int:
        """The ground action the agent's plan takes in ``state``."""
        if self.settings.explore_dead_ends:
            tried = self.dead_end_action(state)
            if tried is not None:
                return tried
        solution = self.plan()
        row = solution.row_at(state, max(steps_to_go, 1))
        if row < 0:
            raise ProtocolError(f"the agent has no action in state {state}")
        return int(self.plan_actions[row])

    def dead_end_action(self, state: int) -> int | None:
        """In a believed dead end, the next action to try; None elsewhere (an option beyond
        the paper: ``AgentSettings.explore_dead_ends``).

        A believed dead end is a non-goal state where every attempt that could change
        something is predicted "not applicable". Under MBP preconditions that happens where
        the learned conjunctions are too specific (a "true" answer of MBP is never wrong), and
        the plan can only repeat one attempt that changes nothing and teaches MBP nothing
        until the episode ends. Instead the agent tries those actions in turn (a fixed
        rotation, no randomness): one that applies is a positive example, which generalises
        its schema's conjunction. The plan and U_A(s0) are unchanged."""
        env = self.env
        if env.goal[state]:
            return None
        lay = env.layout
        rows = np.arange(lay.state_ptr[state], lay.state_ptr[state + 1])
        if env.aggregate is not None:
            rows = rows[env.aggregate[rows] == 0]
        changing = ~self.row_noop[rows]
        believed_false = self.pre_known[rows] & ~self.pre_holds[rows]
        if not believed_false[changing].all():
            return None
        if not env.dense and self.member_actions()[1][state] >= 0:
            return None  # a member is a don't-know: not believed false
        candidates = self.row_action[rows[changing]]
        if not env.dense:  # and the members that would change something, in action order
            candidates = np.union1d(candidates, self._changing_members(state, rows))
        if not len(candidates):
            return None
        self._dead_end_tries += 1
        return int(candidates[self._dead_end_tries % len(candidates)])

    def _changing_members(self, state: int, rows: np.ndarray) -> np.ndarray:
        """A sparse layout's members in ``state`` (pair rows ``rows``) that would change
        something, ascending; kept for the states asked about (the truth of the effects: it
        never changes)."""
        if state not in self._changing:
            if len(self._changing) >= 1 << 14:
                self._changing.clear()
            env = self.env
            members = np.setdiff1d(np.arange(env.n_actions), self.row_action[rows])
            self._changing[state] = np.array(
                [a for a in members
                 if not env.member_no_op(np.array([state]), int(a), keep=False)[0]],
                dtype=np.int64)
        return self._changing[state]

    # ------------------------------------------------------------------ observation
    def observe(self, state: int, action: int, next_state: int,
                reward: float | None = None) -> None:
        """Update the learners with one transition (the agent's own or a teacher's), counting
        the predictions made on it first (K, M and P, Definitions 1, 2 and 5). ``reward`` is
        the observed reward (None: not observed). Outcomes are matched on everything observed
        (:meth:`LearningEnvironment.consistent_outcomes`): where the amounts are told, the
        reward tells a failed move that pays its cost from a failed attempt, and proves that
        the action applied."""
        env = self.env
        self.counts.steps += 1
        applied_seen = env.shows_applied(state, action, next_state, reward)
        pair = env.pair(state, action)
        truth, row = pair.applicable, pair.row  # row -1: a sparse layout's member
        name = self.schemas[self.schema_of_action[action]]
        # "no change" says something about the precondition only where an outcome of the
        # action would change this state or its reward (the agent knows the effects)
        informative = applied_seen or not pair.no_op
        learner = self.precondition_learners.get(name)
        if learner is not None:
            literals = self._literals(name, np.array([state]), np.array([action]))[0]
            prediction = learner.predict_one(literals)
            _score(learner.tally, prediction, truth)
            _score(self.counts.precondition, prediction, truth)
            if informative and learner.observe(literals, applied_seen):
                self._predict_preconditions(name)
                self._dirty = True
        if row >= 0:
            sure = bool(self.pre_known[row] and self.pre_holds[row])
        else:
            sure = learner is not None and learner.predict_one(literals) is True
        held = truth if learner is None else applied_seen or (learner.sure_when_true and sure)
        consistent = env.consistent_outcomes(state, action, next_state, reward, pair)
        if self.outcome_learner is not None:
            if truth:
                self._score_outcomes(row, state, action)
            if held and consistent.any():
                self._observe_outcomes(pair, state, action, consistent)
        if self.reward_learner is not None and reward is not None:
            applied = truth if learner is None else (True if applied_seen else None)
            self._observe_reward(pair, consistent, applied, reward)
        if self.settings.replan_every_step:
            self._dirty = True

    def _observe_outcomes(self, pair: PairSlots, state: int, action: int,
                          consistent: np.ndarray) -> None:
        learner = self.outcome_learner
        assert learner is not None
        if self.settings.granularity == "tabular":
            # per state and action, outcomes with the same successor are one parameter: the
            # first of them carries it, so no observation is ambiguous
            consistent = np.arange(len(consistent)) == int(np.argmax(consistent))
        slots = np.flatnonzero(consistent)
        for j, part in enumerate(pair.part):
            if part < 0:
                break
            branches = slots if self.row_branch is None else pair.branch[slots, j]
            mask = np.zeros(learner.counts.shape[1], dtype=bool)
            mask[branches] = True
            if mask.sum() > 1:  # two branches of this part explain it: it teaches it nothing
                self.counts.ambiguous_outcomes += 1
            if learner.observe(self._key(state, action, int(part)), mask):
                self._dirty = True

    def _observe_reward(self, pair: PairSlots, consistent: np.ndarray, applied: bool | None,
                        reward: float) -> None:
        """Learn the reward where the observation tells which features it had: the slots
        consistent with the successor (if the action applied) or a failed attempt (if it may
        not have), all with the same features; else it is ambiguous and skipped."""
        learner, env = self.reward_learner, self.env
        assert learner is not None
        candidates: list[np.ndarray] = []
        if applied is not False:
            candidates.extend(pair.reward_features[np.flatnonzero(consistent)])
        if applied is not True:  # a failed attempt changes nothing
            candidates.append(env.failure_features)
        if not candidates or any(not np.array_equal(c, candidates[0]) for c in candidates):
            self.counts.ambiguous_rewards += 1
            return
        x = np.asarray(candidates[0], dtype=np.float64)
        predicted = learner.predict(x[None, :])
        for tally in (learner.tally, self.counts.reward):
            tally.predictions += 1
            if not predicted.known[0]:
                tally.dont_knows += 1
            elif abs(float(predicted.value[0]) - reward) > self.settings.epsilon_r:
                tally.mistakes += 1
                if predicted.value[0] < reward:  # an underestimate can only lower values
                    tally.pessimistic += 1
        if learner.observe(x, reward):
            self._dirty = True

    def _score_outcomes(self, row: int, state: int, action: int) -> None:
        """Score the predicted distribution over next states against the truth."""
        env = self.env
        probs, unknown = self.slot_probabilities(np.array([row]))
        tally = self.outcome_learner.tally if self.outcome_learner is not None else Tally()
        for t in (tally, self.counts.outcome):
            t.predictions += 1
        if unknown[0]:
            tally.dont_knows += 1
            self.counts.outcome.dont_knows += 1
            return
        group, size, stay = self._successor_groups(row, state)
        # one entry per distinct next state; mass outside the slots stays in the state
        predicted = np.bincount(group, weights=probs[0], minlength=size)
        truth = np.bincount(group, weights=env.probability[row], minlength=size)
        predicted[stay] += 1.0 - probs[0].sum()
        truth[stay] += 1.0 - env.probability[row].sum()
        if float(np.max(np.abs(predicted - truth))) > self.settings.epsilon_t:
            tally.mistakes += 1
            self.counts.outcome.mistakes += 1
            if predicted[stay] > truth[stay]:  # the error lowers the action's value
                tally.pessimistic += 1
                self.counts.outcome.pessimistic += 1

    def _successor_groups(self, row: int, state: int) -> tuple[np.ndarray, int, int]:
        """Per slot of a layout row (of ``state``), the index of its next state among the
        distinct ones (the state itself included), their number, and the state's own index."""
        if row not in self._groups:
            successors = np.where(self.env.slot_exists[row], self.env.successor[row], state)
            index, group = np.unique(np.append(successors, state), return_inverse=True)
            self._groups[row] = (group[:-1], len(index), int(group[-1]))
        return self._groups[row]

    # ------------------------------------------------------------------ the learned model
    def learned_preconditions(self) -> dict[str, list[str] | None]:
        return {n: lr.conjunction() for n, lr in self.precondition_learners.items()}

    def learned_probabilities(self) -> dict[str, np.ndarray | None]:
        """Per part (``env.parts.names``: the schemas, jointly): its learned distribution."""
        return {name: self.learned_distribution(i)
                for i, name in enumerate(self.env.parts.names)}

    def learned_distribution(self, part: int) -> np.ndarray | None:
        """The distribution over the branches of a part (an index into ``env.parts``) that the
        agent's estimates give, None while unknown (schema and factored granularities)."""
        parts = self.env.parts
        n = int(parts.n_branches[part])
        if parts.deterministic[part]:
            return np.ones(1)
        if self.outcome_learner is None:
            return parts.probability[part, :n]
        if self.settings.granularity == "tabular":
            return None
        learned = self.outcome_learner.learned(part)
        return None if learned is None else learned[:n]

    def learned_reward_weights(self) -> dict[str, float | None]:
        """Per reward feature (``env.reward_names``): the learned amount, None while unknown."""
        if self.reward_learner is None:
            return dict(zip(self.env.reward_names, self.env.reward_weights, strict=True))
        out: dict[str, float | None] = {}
        for i, name in enumerate(self.env.reward_names):
            unit = np.zeros(len(self.env.reward_names))
            unit[i] = 1.0
            answer = self.reward_learner.predict(unit[None, :])
            out[name] = float(answer.value[0]) if answer.known[0] else None
        return out


def _score(tally: Tally, prediction: object, truth: bool) -> None:
    tally.predictions += 1
    if not isinstance(prediction, bool):  # DONT_KNOW
        tally.dont_knows += 1
    elif prediction != truth:
        tally.mistakes += 1
        if not prediction:  # predicting "not applicable" can only lower values
            tally.pessimistic += 1
