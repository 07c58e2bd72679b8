"""The learning task: the true model that only the simulator and the teacher see.

From a domain and problem the agent is told the objects, the predicates, every action schema with
its outcomes (add and delete lists) and the structure of the rewards; what is *hidden* (by default
the preconditions and the outcome probabilities; optionally the reward amounts) it must learn.
Attempting an action whose true precondition is false changes nothing and costs the step reward.

States are the ones reachable from s0 under the true model, indexed once; when preconditions are
hidden, actions are all typed bindings of every schema (:func:`~strips_apprentice.grounding.ground`
with ``keep_inapplicable``), since the agent does not know which ones can ever apply; when they
are told, the bindings that static facts rule out are dropped.

**Rows.** Every per-pair array is per row of the :class:`SlotLayout`: the dense layout has a row
for every (non-goal state, action) pair; the sparse one (``pairs="sparse"``, and ``"auto"``
beyond :data:`DENSE_PAIRS` pairs or where the dense arrays overrun the memory budget) a row for
each pair whose action applies and two aggregate rows per state for the others, its *members*,
whose slots are built only when one is observed (:meth:`LearningEnvironment.pair`). So learning
takes memory per applicable pair, as solving does (blocksworld p8: 695,417 states, 5.6 M rows
instead of 200 M pairs); both layouts give the agent and the teacher the same models.

**Slots.** Every (state, action) pair has up to ``max_outcomes`` outcome *slots*, and each slot
is a combination of *branches* of the action's *parts* (``EffectPart`` of the grounder):

- jointly (the default): one part per action whose branches are its joint outcomes, the same in
  every state (slot ``o`` is outcome ``o``);
- factored (``factored=True``, a dynamic Bayes net): the parts whose guards hold in the state,
  each with its own branches; a slot picks one branch of each, and its true probability is the
  product of theirs.

A part with several branches but none that changes nothing gets one more, *virtual* branch
"nothing happens" (true probability 0): the pessimistic prediction of an MBP learner ("no change
for this factor", section 4.2) needs a slot to put its mass on.

**Reward features.** Each slot's reward is linear in its features (:attr:`reward_features`): the
firings of each lifted reward term (``increase``/``decrease (reward)`` effect,
:class:`~strips_apprentice.grounding.task.RewardTerm`), then the step reward (every attempt) and
the goal reward (entering the goal), those two where the task has them. The agent told the
rewards' structure but not their amounts sees these features and learns the weights.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Iterator

import numpy as np

from strips_apprentice.agent.bounds import discounted_steps, value_bounds
from strips_apprentice.agent.footprint import (
    bytes_per_pair,
    check_learning_memory,
    reachability_watch,
)
from strips_apprentice.agent.layout import PairSlots, PartStructure, SlotLayout
from strips_apprentice.errors import ProtocolError
from strips_apprentice.grounding import DEFAULT_MAX_STATES, ArrayMDP, ground, reachable_mdp
from strips_apprentice.grounding.budget import MemoryBudget
from strips_apprentice.grounding.reachability import StateIndex, state_keys
from strips_apprentice.grounding.task import (
    MAX_JOINT_OUTCOMES,
    Change,
    GroundAction,
    Outcome,
    product,
)
from strips_apprentice.model import Domain, Problem

HIDDEN = ("preconditions", "probabilities", "rewards")
REWARD_TOLERANCE = 1e-9
"""Observed and modelled rewards closer than this are the same amount (sums of decimals)."""
DEFAULT_HIDDEN = ("preconditions", "probabilities")


def _changes_nothing(outcome: Outcome) -> bool:
    base = outcome.unconditional
    return (not outcome.is_conditional and not base.add_bits and not base.delete_bits
            and base.reward == 0 and not base.terms)


def _nothing(n_words: int) -> Outcome:
    """The virtual branch "nothing happens" (true probability 0)."""
    zero = np.zeros(n_words, dtype=np.uint64)
    return Outcome(0.0, (Change(None, zero, zero, 0.0),))


def _branches(outcomes: tuple[Outcome, ...]) -> tuple[tuple[Outcome, ...], int]:
    """A part's branches with the virtual "nothing happens" added where needed, and the index of
    the branch that changes nothing."""
    for i, outcome in enumerate(outcomes):
        if _changes_nothing(outcome):
            return outcomes, i
    if len(outcomes) == 1:
        return outcomes, -1
    return (*outcomes, _nothing(len(outcomes[0].unconditional.add))), len(outcomes)


PAIRS = {
    "auto": "dense up to DENSE_PAIRS (state, action) pairs, sparse beyond",
    "dense": "a row for every (state, ground action) pair",
    "sparse": "a row for every pair whose action applies; two aggregate rows per state for "
              "the rest"}
"""The layouts a learning environment can be built on (:class:`SlotLayout`)."""

DENSE_PAIRS = 2_000_000
"""``pairs="auto"`` builds the dense layout up to this many (non-goal state, action) pairs:
the shipped 6-block problem (1.2 M) is dense, the 7-block one (14.8 M) sparse."""


def lowest_of(mask: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Per row of a (rows, actions) mask, the lowest of the (ascending) ``actions`` it holds;
    -1 where it holds none."""
    has = mask.any(axis=1)
    return np.where(has, actions[mask.argmax(axis=1)], -1) if len(actions) else \
        np.full(len(mask), -1)


class _Parts:
    """The part ids met while building slots, and what each part is."""

    def __init__(self, factored: bool) -> None:
        self.factored = factored
        self.open = True  # parts are registered while the rows are built
        self.ids: dict[tuple[int, int], int] = {}
        self.info: list[tuple[int, int, int, int, bool, tuple[float, ...], str, bool]] = []

    def id_of(self, schema: int, schema_name: str, part: tuple) -> int:
        lifted, probabilities, no_change, deterministic, virtual = part
        key = (schema, lifted)
        if key not in self.ids:
            if not self.open:
                return -1  # closed: a part no row has gets no learner
            self.ids[key] = len(self.info)
            self.info.append((schema, lifted, len(probabilities), no_change, deterministic,
                              probabilities, f"{schema_name}#{lifted}" if self.factored
                              else schema_name, virtual))
        return self.ids[key]


class _Lookups:
    """Successor ids looked up in batches: a lookup costs about 90 us however few rows it has,
    and :meth:`LearningEnvironment._build_slots` makes one per (ground action, slot): 104,976 for
    gridworld p3's 26,244 actions (its preconditions hidden). Up to :data:`LOOKUP_ROWS` keys are
    held, then looked up at once and written to ``successor[rows, slot]``."""

    def __init__(self, index: StateIndex, successor: np.ndarray) -> None:
        self.index, self.successor = index, successor
        self.pending: list[tuple[np.ndarray, int, np.ndarray]] = []
        self.rows = 0

    def add(self, rows: np.ndarray, slot: int, keys: np.ndarray) -> None:
        self.pending.append((rows, slot, keys))
        self.rows += len(rows)
        if self.rows >= LOOKUP_ROWS:
            self.flush()

    def flush(self) -> None:
        if not self.pending:
            return
        ids = self.index.lookup(np.concatenate([keys for _, _, keys in self.pending]))
        at = 0
        for rows, slot, _ in self.pending:
            self.successor[rows, slot] = ids[at:at + len(rows)]
            at += len(rows)
        self.pending, self.rows = [], 0


LOOKUP_ROWS = 1 << 18
"""Keys :class:`_Lookups` holds before it looks them up."""


class LearningEnvironment:
    """The true model, its simulator, and the truth an evaluator needs to count mistakes.

    Every per-pair array is per layout row (``rows`` of them, the trap's excluded): ``successor``
    (rows, K) and its kin. ``pairs`` picks the layout (:data:`PAIRS`).
    """

    def __init__(self, domain: Domain, problem: Problem, gamma: float, horizon: float,
                 hidden: tuple[str, ...] = DEFAULT_HIDDEN, max_states: int = DEFAULT_MAX_STATES,
                 rmax: float | None = None, factored: bool = False,
                 max_memory: int | None = None, pairs: str = "auto") -> None:
        unknown = set(hidden) - set(HIDDEN)
        if unknown:
            raise ProtocolError(f"cannot hide {sorted(unknown)}: hidden parts are "
                                f"{', '.join(HIDDEN)}")
        if pairs not in PAIRS:
            raise ProtocolError(f"unknown layout '{pairs}' (one of {', '.join(PAIRS)})")
        if math.isinf(horizon) and gamma >= 1:
            raise ProtocolError("learning needs a finite horizon or a discount below 1")
        self.domain, self.problem = domain, problem
        self.gamma, self.horizon = gamma, horizon
        self.hidden = tuple(h for h in HIDDEN if h in hidden)
        self.factored = factored
        # told the preconditions, the agent knows which bindings can ever apply
        self.task = ground(domain, problem,
                           keep_inapplicable="preconditions" in self.hidden)
        self._budget = MemoryBudget(max_memory)
        n_a = len(self.task.actions)
        # K at least: the joint outcomes of each action (one slot per pattern when factored)
        k_low = max((len(_branches(a.outcomes)[0]) for a in self.task.actions
                     if a.outcomes is not None and not factored), default=1)
        low = bytes_per_pair(k_low, 1, 0, 0, factored)
        per_state = 8 * self.task.n_words + 16 + len(self.task.atoms) + 2
        # the reachable MDP grows until the layout cannot fit: the dense one's pairs are every
        # action in every state, the sparse one's at least its two aggregate rows per state
        watch = reachability_watch(self._budget, n_a if pairs == "dense" else 2, low,
                                   per_state=per_state, dense=pairs == "dense")
        reachable = reachable_mdp(self.task, max_states=max_states, max_memory=max_memory,
                                  progress=watch)
        self.states = reachable.states
        self.describe = reachable.describe
        self.goal = reachable.mdp.goal if reachable.mdp.goal is not None else np.zeros(
            len(self.states), dtype=bool)
        self.initial_state = 0
        n_s = len(self.states)
        self._held = reachable.mdp.nbytes + self.states.nbytes + n_s * per_state
        self._index = StateIndex.of_rows(self.states)
        self._no_op_bits: dict[int, np.ndarray] = {}
        dense_pairs = int((~self.goal).sum()) * n_a
        self.dense = pairs == "dense" or (
            pairs == "auto" and dense_pairs <= DENSE_PAIRS
            and self._held + dense_pairs * low <= self._budget.limit)
        self._rows(reachable.mdp)
        del reachable
        self._build_slots()  # first: it checks the memory budget before any dense array
        self.applicable = self._applicability()
        """(rows,): the action applies (every pair row of a sparse layout; no aggregate)."""
        self._build_rewards(rmax)
        same = self.successor == self.row_state[:, None]
        self.no_op = np.all((same & ~self._fires) | ~self.slot_exists, axis=1)
        """(rows,): every outcome of the action keeps the state and no reward term fires (it
        pays only the step reward), so an attempt there looks the same whether or not the
        action applies. True on aggregate rows (their members all fail)."""
        self.layout = self._layout()
        self.true_mdp = self.layout.mdp(self.true_probabilities())

    # ------------------------------------------------------------------ rows
    def _rows(self, mdp: ArrayMDP) -> None:
        """The layout's rows: (state, action) per row and, sparse, the aggregates."""
        n_a = len(self.task.actions)
        row_states = np.flatnonzero(~self.goal)
        if self.dense:
            self.row_state = np.repeat(row_states, n_a)
            self.row_action = np.tile(np.arange(n_a, dtype=np.int64), len(row_states))
            self.aggregate = None
            self.first_member = np.full(len(self.states), -1, dtype=np.int64)
            return
        # the reachable MDP's rows are the pairs that apply (goal states have none)
        counts = np.diff(mdp.state_ptr).astype(np.int64)
        actions = mdp.row_action.astype(np.int64)
        position = np.arange(len(actions)) - np.repeat(mdp.state_ptr[:-1].astype(np.int64),
                                                       counts)
        # the lowest action that does not apply: the first place the actions skip one
        gap = np.full(len(self.states), n_a, dtype=np.int64)
        skipped = np.flatnonzero(actions != position)
        if len(skipped):
            owner = np.repeat(np.arange(len(self.states)), counts)[skipped]
            first = np.unique(owner, return_index=True)
            gap[first[0]] = position[skipped[first[1]]]
        first_member = np.minimum(gap, counts)
        has_members = ~self.goal & (counts < n_a)
        self.first_member = np.where(has_members, first_member, -1)
        extra = np.where(has_members, 2, 0)
        per_state = counts + extra
        start = np.zeros(len(self.states) + 1, dtype=np.int64)
        np.cumsum(per_state, out=start[1:])
        n_rows = int(start[-1])
        self.row_state = np.repeat(np.arange(len(self.states), dtype=np.int64), per_state)
        self.aggregate = np.zeros(n_rows, dtype=np.int8)
        pair_rows = start[:-1][np.repeat(np.arange(len(self.states)), counts)] + position
        self.row_action = np.zeros(n_rows, dtype=np.int64)
        self.row_action[pair_rows] = actions
        with_members = np.flatnonzero(has_members)
        for offset, kind in ((2, 1), (1, 2)):
            rows = start[with_members + 1] - offset
            self.aggregate[rows] = kind
            self.row_action[rows] = self.first_member[with_members]

    @property
    def n_rows(self) -> int:
        return len(self.row_state)

    def _pair_rows(self) -> np.ndarray:
        """The rows that are (state, action) pairs (all of them, dense)."""
        return (np.arange(self.n_rows) if self.aggregate is None
                else np.flatnonzero(self.aggregate == 0))

    # ------------------------------------------------------------------ slots
    def _build_slots(self) -> None:
        """successor, probability, effect reward and term firings per (row, slot), and the
        part structure of the slots."""
        actions = self.task.actions
        n_r, n_t = self.n_rows, len(self.task.reward_terms)
        schema_index = {a.name: i for i, a in enumerate(self.task.domain.actions)}
        pair_rows = self._pair_rows()
        by_action = np.argsort(self.row_action[pair_rows], kind="stable")
        bounds = np.searchsorted(self.row_action[pair_rows][by_action],
                                 np.arange(len(actions) + 1))
        self._action_rows = [pair_rows[by_action[bounds[j]:bounds[j + 1]]]
                             for j in range(len(actions))]
        per_action = [self._groups(a, self._action_targets(j)[0])
                      for j, a in enumerate(actions)]
        k = max((len(slots) for groups in per_action for _, slots, _ in groups), default=1)
        j_max = max((len(active) for groups in per_action for _, _, active in groups), default=1)
        self.max_outcomes = k
        self._j_max = max(j_max, 1)
        features = (len(self.task.reward_terms) + 2) if "rewards" in self.hidden else 0
        check_learning_memory(self._budget, self._held, n_r, bytes_per_pair(
            k, self._j_max, n_t, features, self.factored), dense=self.dense,
            n_states=len(self.states), n_actions=len(actions))
        self.successor = np.full((n_r, k), -1, dtype=np.int64)
        """-1 where the slot does not exist, or where its successor is not reachable under the
        true model (the action does not apply there): the layout sends those to the trap."""
        self.slot_exists = np.zeros((n_r, k), dtype=bool)
        self.probability = np.zeros((n_r, k))
        self.effect_reward = np.zeros((n_r, k))
        self.term_counts = np.zeros((n_r, k, n_t), dtype=np.int16)
        self._part_ids = _Parts(self.factored)
        part = np.full((n_r, self._j_max), -1, dtype=np.int32)
        branch = None if not self.factored else np.zeros((n_r, k, self._j_max), dtype=np.int16)
        lookups = _Lookups(self._index, self.successor)
        for j, (action, groups) in enumerate(zip(actions, per_action, strict=True)):
            schema = schema_index[action.schema]
            states, targets = self._action_targets(j)
            for members, slots, active in groups:
                keep = targets[members] >= 0
                self._fill(targets[members][keep], states[members][keep], schema,
                           action.schema, slots, active, part, branch, lookups,
                           self.slot_exists, self.probability, self.effect_reward,
                           self.term_counts)
        lookups.flush()
        if branch is None:  # jointly, the branch of slot o is o
            branch = np.broadcast_to(np.arange(k, dtype=np.int16)[None, :, None],
                                     (n_r, k, 1))
        self.parts = self._part_structure(part, branch)
        self._part_ids.open = False  # a member's part no row has is unknown to the agent
        self.slot_virtual = self._virtual(part, branch, self.slot_exists)
        """(rows, K): slots that take a virtual "nothing happens" branch: the agent, told the
        outcomes, knows the true model never lands there."""

    def _action_targets(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """The states whose slots action ``j``'s groups are built over, and the row of each
        (-1: none). Dense, every state, so that the factored parts are the same whatever the
        layout (a goal state's pattern included)."""
        if self.dense:
            first = self._first_rows
            return np.arange(len(self.states)), np.where(first >= 0, first + j, -1)
        rows = self._action_rows[j]
        return self.row_state[rows], rows

    @functools.cached_property
    def _first_rows(self) -> np.ndarray:
        """A dense layout's first row of each state (its action 0's), -1 at a goal state."""
        n_a = len(self.task.actions)
        per_state = np.where(self.goal, 0, n_a)
        return np.where(self.goal, -1, np.cumsum(per_state) - per_state).astype(np.int64)

    def _fill(self, rows: np.ndarray, state_ids: np.ndarray, schema: int, schema_name: str,
              slots: list, active: list, part: np.ndarray, branch: np.ndarray | None,
              successor: _Lookups, exists: np.ndarray, probability: np.ndarray,
              effect_reward: np.ndarray, term_counts: np.ndarray) -> None:
        """Write one group's slots (the same active parts in all its rows, of these states)
        into the arrays; the successors' ids through ``successor``, which looks them up many
        groups at a time (its caller flushes it)."""
        ids = [self._part_ids.id_of(schema, schema_name, p) for p in active]
        part[rows[:, None], np.arange(len(ids))[None, :]] = ids
        states = self.states[state_ids]
        for o, (p, outcome, branches) in enumerate(slots):
            nxt, rew = outcome.apply(states)
            successor.add(rows, o, state_keys(nxt))
            exists[rows, o] = True
            probability[rows, o] = p
            effect_reward[rows, o] = rew
            term_counts[rows, o] = outcome.term_counts(states, term_counts.shape[2])
            if branch is not None:
                branch[rows[:, None], o, np.arange(len(branches))[None, :]] = branches

    def _part_structure(self, part: np.ndarray, branch: np.ndarray) -> PartStructure:
        info = list(zip(*self._part_ids.info, strict=True)) if self._part_ids.info else [()] * 8
        width = max((len(p) for p in info[5]), default=1)
        probability = np.zeros((len(self._part_ids.info), width))
        for i, p in enumerate(info[5]):
            probability[i, : len(p)] = p
        columns = [np.array(c, dtype=np.int64) for c in info[:4]]
        return PartStructure(part, branch, columns[0], columns[1], columns[2], columns[3],
                             np.array(info[4], dtype=bool), probability, tuple(info[6]),
                             np.array(info[7], dtype=bool))

    def _virtual(self, part: np.ndarray, branch: np.ndarray, exists: np.ndarray) -> np.ndarray:
        """A slot is virtual where one of its parts takes its virtual branch (probability 0)."""
        if not self.parts.n_parts:
            return np.zeros_like(exists)
        safe = np.maximum(part, 0)
        on_virtual = ((part >= 0) & self.parts.virtual[safe])[:, None, :] & (
            branch == self.parts.no_change[safe][:, None, :])
        return on_virtual.any(axis=2) & exists

    def _groups(self, action: GroundAction, states: np.ndarray
                ) -> list[tuple[np.ndarray, list, list]]:
        """The action's slots over these states (indices), in groups of the same active parts:
        (positions among ``states``, slots, active parts)."""
        return (self._factored_slots(action, states) if self.factored
                else self._joint_slots(action, states))

    def _joint_slots(self, action: GroundAction, states: np.ndarray
                     ) -> list[tuple[np.ndarray, list, list]]:
        """One group of all states: the action's joint outcomes as one part."""
        if action.outcomes is None:
            raise ProtocolError(
                f"{action.name} has more than {MAX_JOINT_OUTCOMES} joint outcomes (a factored "
                "effect): learn its probabilities per part with --granularity factored")
        branches, no_change = _branches(action.outcomes)
        slots = [(o.probability, o, (i,)) for i, o in enumerate(branches)]
        return [(np.arange(len(states)), slots,
                 [(0, tuple(o.probability for o in branches), no_change,
                   len(action.outcomes) == 1, no_change == len(action.outcomes))])]

    def _factored_slots(self, action: GroundAction, states: np.ndarray
                        ) -> list[tuple[np.ndarray, list, list]]:
        """Per pattern of active parts, the states showing it and the product of the parts'
        branches (the slots)."""
        n_words = self.states.shape[1]
        if not action.parts:
            return [(np.arange(len(states)), [(1.0, _nothing(n_words), ())], [])]
        if not len(states):
            return []
        patterns, inverse = np.unique(action.active_parts(self.states[states]), axis=0,
                                      return_inverse=True)
        inverse = np.asarray(inverse).reshape(-1)
        groups = []
        for i, pattern in enumerate(patterns):
            parts = [p for p, on in zip(action.parts, pattern, strict=True) if on]
            options = [_branches(p.outcomes) for p in parts]
            slots = []
            for choice in itertools.product(*(range(len(b)) for b, _ in options)):
                chosen = [branches[c] for (branches, _), c in zip(options, choice, strict=True)]
                joint = product([(o,) for o in chosen], n_words)[0]
                slots.append((math.prod(o.probability for o in chosen), joint, choice))
            active = [(p.lifted, tuple(o.probability for o in b), nc, len(p.outcomes) == 1,
                       nc == len(p.outcomes)) for p, (b, nc) in zip(parts, options, strict=True)]
            groups.append((np.flatnonzero(inverse == i), slots, active))
        return groups

    def _build_rewards(self, rmax: float | None) -> None:
        step, goal_reward = self.task.step_reward, self.task.goal_reward
        known = self.successor >= 0
        reaches_goal = np.zeros_like(known, dtype=bool)
        reaches_goal[known] = self.goal[self.successor[known]]
        self.reaches_goal = reaches_goal
        self.step_reward = step
        self._fires = self.term_counts.any(axis=2)
        self.outcome_reward = self.effect_reward + step + goal_reward * reaches_goal
        # reward features: term firings, then step and goal where the task has them
        terms = self.task.reward_terms
        # (name, amount, its feature in a failed attempt): the step reward is paid, no goal
        extra = [e for e in (("step", step, 1.0), ("goal", goal_reward, 0.0)) if e[1]]
        self.reward_names = [t.name for t in terms] + [name for name, _, _ in extra]
        self.reward_weights = [t.amount for t in terms] + [amount for _, amount, _ in extra]
        self.failure_features = np.array([0.0] * len(terms) + [f for _, _, f in extra])
        self.reward_features = np.zeros((self.n_rows, 0, len(self.reward_names)))
        if "rewards" in self.hidden:  # built only where learned: (rows, K) per feature
            self.reward_features = self._features(self.term_counts, reaches_goal)
        """(rows, K, F) per slot (only when rewards are hidden): the slot's reward is
        ``reward_features @ reward_weights``; a failed attempt has ``failure_features``."""
        # the trap's rewards: the optimistic bound of agent/bounds.py, or R_max if given. With
        # the amounts hidden the bound is computed from them all the same: as in R-max, the
        # agent is assumed to know a bound on the rewards, and this one is the tightest
        self.bounds = value_bounds(step_reward=step, goal_reward=goal_reward,
                                   effect_rewards=self.effect_reward[self.slot_exists],
                                   gamma=self.gamma, horizon=self.horizon)
        if rmax is not None:
            self.bounds = self.bounds.with_rmax(rmax)
        self.rmax = self.bounds.trap_reward

    def _features(self, term_counts: np.ndarray, reaches_goal: np.ndarray) -> np.ndarray:
        columns = [term_counts.astype(np.float64)]
        if self.task.step_reward:
            columns.append(np.ones((*reaches_goal.shape, 1)))
        if self.task.goal_reward:
            columns.append(reaches_goal[..., None].astype(np.float64))
        return np.concatenate(columns, axis=-1)

    # ------------------------------------------------------------------ the layout
    def _layout(self) -> SlotLayout:
        n_s, k, n_r = len(self.states), self.max_outcomes, self.n_rows
        slots = k + 2
        per_state = np.bincount(self.row_state, minlength=n_s)
        state_ptr = np.zeros(n_s + 2, dtype=np.int64)
        state_ptr[1:n_s + 1] = np.cumsum(per_state)
        state_ptr[n_s + 1] = state_ptr[n_s] + 1  # the trap's row
        row_action = np.append(self.row_action, 0).astype(np.int32)
        next_state = np.full((n_r + 1, slots), n_s, dtype=np.int32)
        reward = np.full((n_r + 1, slots), self.bounds.trap_entry)
        reward[-1] = self.bounds.trap_reward  # the trap's own row
        next_state[:-1, :k] = np.where(self.successor >= 0, self.successor, n_s)
        reward[:-1, :k] = self.outcome_reward
        next_state[:-1, k] = self.row_state
        reward[:-1, k] = self.step_reward
        names = tuple(a.name for a in self.task.actions)
        aggregate = None if self.aggregate is None else np.append(self.aggregate, 0).astype(
            np.int8)
        return SlotLayout(n_s, len(self.task.actions), k, np.flatnonzero(~self.goal),
                          state_ptr, row_action, np.arange(n_r + 2, dtype=np.int64) * slots,
                          next_state, reward, names, aggregate)

    def true_probabilities(self) -> np.ndarray:
        """(rows, slots) probabilities of the true model in the learning semantics."""
        k = self.max_outcomes
        prob = np.zeros((self.n_rows + 1, k + 2))
        app = self.applicable
        prob[:-1, :k] = np.where(app[:, None], self.probability, 0.0)
        prob[:-1, k] = np.where(app, 1.0 - self.probability.sum(axis=1), 1.0)
        prob[-1, k + 1] = 1.0
        np.clip(prob, 0.0, 1.0, out=prob)
        return prob

    def _applicability(self) -> np.ndarray:
        """(rows,): the action applies (every pair row of a sparse layout; no aggregate)."""
        if self.aggregate is not None:
            return self.aggregate == 0
        applicable = np.zeros(self.n_rows, dtype=bool)
        for j, action in enumerate(self.task.actions):
            states, rows = self._action_targets(j)
            keep = rows >= 0
            applicable[rows[keep]] = action.applicable(self.states[states[keep]])
        return applicable

    # ------------------------------------------------------------------ pairs
    @property
    def n_actions(self) -> int:
        return len(self.task.actions)

    def row(self, state: int, action: int) -> int:
        """The layout row of (state, action); -1 for a member of the aggregates."""
        return int(self.layout.find(np.array([state]), np.array([action]))[0])

    def applies(self, state: int, action: int) -> bool:
        row = self.row(state, action)
        return row >= 0 and bool(self.applicable[row])

    def pair(self, state: int, action: int) -> PairSlots:
        """The outcome slots of one pair: its row's, or built for a member of the aggregates
        (an action that does not apply: its successors are looked up, -1 where unreachable,
        as for a row)."""
        row = self.row(state, action)
        if row >= 0:
            return PairSlots(row, bool(self.applicable[row]), bool(self.no_op[row]),
                             self.successor[row], self.slot_exists[row],
                             self.slot_virtual[row], self.probability[row],
                             self.outcome_reward[row], self.reward_features[row],
                             self.parts.part[row], self.parts.branch[row])
        return self._member_pair(state, action)

    def _member_pair(self, state: int, action: int) -> PairSlots:
        k, n_t = self.max_outcomes, len(self.task.reward_terms)
        ground_action = self.task.actions[action]
        successor = np.full((1, k), -1, dtype=np.int64)
        exists = np.zeros((1, k), dtype=bool)
        probability = np.zeros((1, k))
        effect = np.zeros((1, k))
        terms = np.zeros((1, k, n_t), dtype=np.int16)
        part = np.full((1, self._j_max), -1, dtype=np.int32)
        branch = np.zeros((1, k, self._j_max), dtype=np.int16)
        schema = [a.name for a in self.task.domain.actions].index(ground_action.schema)
        lookups = _Lookups(self._index, successor)
        for _, slots, active in self._groups(ground_action, np.array([state])):
            if len(slots) > k or len(active) > self._j_max:
                continue  # a shape no row has: nothing the agent's arrays could hold
            self._fill(np.zeros(1, dtype=np.int64), np.array([state]), schema,
                       ground_action.schema, slots, active, part, branch, lookups, exists,
                       probability, effect, terms)
        lookups.flush()
        if not self.factored:
            branch = np.broadcast_to(np.arange(k, dtype=np.int16)[None, :, None], (1, k, 1))
        reaches = np.zeros((1, k), dtype=bool)
        reaches[successor >= 0] = self.goal[successor[successor >= 0]]
        reward = effect + self.step_reward + self.task.goal_reward * reaches
        same = successor == state
        no_op = bool(np.all((same & ~terms.any(axis=2)) | ~exists))
        features = (self._features(terms, reaches) if "rewards" in self.hidden
                    else np.zeros((1, k, len(self.reward_names))))
        virtual = self._virtual(part, branch, exists) if self.parts.n_parts else exists & False
        return PairSlots(-1, False, no_op, successor[0], exists[0], virtual[0], probability[0],
                         reward[0], features[0], part[0], branch[0])

    def applicability(self) -> np.ndarray:
        """(states, actions) bool: the truth of every precondition in every reachable state
        (goal states' included), for inspection: as big as the dense layout."""
        return np.stack([a.applicable(self.states) for a in self.task.actions], axis=1) \
            if self.task.actions else np.zeros((len(self.states), 0), dtype=bool)

    def applicable_actions(self, state: int) -> np.ndarray:
        """The actions that apply in ``state``, ascending."""
        lay = self.layout
        rows = np.arange(lay.state_ptr[state], lay.state_ptr[state + 1])
        return self.row_action[rows[self.applicable[rows]]]

    def member_blocks(self, actions: np.ndarray, chunk: int = 1 << 16
                      ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """A sparse layout's members among these actions, non-goal states a block at a time:
        (the block's states, (states, actions) bool: the action is a member there, it does
        not apply)."""
        local = np.full(self.n_actions, -1)
        local[actions] = np.arange(len(actions))
        states, lay = self.layout.row_states, self.layout
        step = max(1, chunk // max(len(actions), 1))
        for start in range(0, len(states), step):
            block = states[start:start + step]
            member = np.ones((len(block), len(actions)), dtype=bool)
            rows = np.arange(lay.state_ptr[block[0]], lay.state_ptr[block[-1] + 1])
            rows = rows[self.applicable[rows]]
            inside = local[self.row_action[rows]]
            keep = inside >= 0
            member[np.searchsorted(block, self.row_state[rows[keep]]), inside[keep]] = False
            yield block, member

    def lowest_member(self, actions: np.ndarray) -> np.ndarray:
        """(S,): a sparse layout's lowest member per state among these actions (ascending;
        -1: none)."""
        out = np.full(len(self.states), -1, dtype=np.int64)
        if len(actions):
            for block, member in self.member_blocks(actions):
                out[block] = lowest_of(member, actions)
        return out

    def member_no_op(self, states: np.ndarray, action: int, keep: bool = True) -> np.ndarray:
        """Whether the action changes nothing in these states (indices), applied or not: its
        every outcome keeps the state and fires no reward term. An action whose joint
        outcomes are too many to list is taken to change something. ``keep``: computed once
        for every state and kept as bits (an eighth of a byte per state); else for these
        states only."""
        states = np.asarray(states, dtype=np.int64)
        if not keep and action not in self._no_op_bits:
            return self._no_op(self.states[states], action)
        bits = self._no_op_bits.get(action)
        if bits is None:
            same = np.concatenate([self._no_op(self.states[start:start + (1 << 16)], action)
                                   for start in range(0, len(self.states), 1 << 16)])
            bits = self._no_op_bits[action] = np.packbits(same, bitorder="little")
        return ((bits[states >> 3] >> (states & 7).astype(np.uint8)) & 1).astype(bool)

    def _no_op(self, rows: np.ndarray, action: int) -> np.ndarray:
        outcomes = self.task.actions[action].outcomes
        if outcomes is None:
            return np.zeros(len(rows), dtype=bool)
        same = np.ones(len(rows), dtype=bool)
        for outcome in outcomes:
            nxt, _ = outcome.apply(rows)
            same &= np.all(nxt == rows, axis=1)
            same &= ~outcome.term_counts(rows, len(self.task.reward_terms)).any(axis=1)
        return same

    # ------------------------------------------------------------------ simulation
    def is_terminal(self, state: int) -> bool:
        return bool(self.goal[state])

    def step(self, state: int, action: int, rng: np.random.Generator) -> tuple[float, int]:
        """Execute ``action`` in ``state`` under the true model: (reward, next state)."""
        row = self.row(state, action)
        if row < 0 or not self.applicable[row]:
            return self.step_reward, state
        cumulative = np.cumsum(self.probability[row])
        o = int(np.searchsorted(cumulative, rng.random(), side="right"))
        if o >= len(cumulative) or self.successor[row, o] < 0:
            return self.step_reward, state  # the leftover mass: nothing happens
        return float(self.outcome_reward[row, o]), int(self.successor[row, o])

    @property
    def waiting_value(self) -> float:
        """The value from s0 of a world where nothing applies: every attempt fails and pays the
        step reward, H times (discounted). An agent whose learners believe that (MBP's
        preconditions before any positive example, MBP's "nothing happens" before m samples)
        plans to wait and reports this U_A(s0)."""
        return self.step_reward * discounted_steps(self.gamma, self.horizon)

    @property
    def rewards_told(self) -> bool:
        """The agent knows every reward amount, so an observed reward tells outcomes apart."""
        return "rewards" not in self.hidden

    def consistent_outcomes(self, state: int, action: int, next_state: int,
                            reward: float | None = None,
                            pair: PairSlots | None = None) -> np.ndarray:
        """(K,) bool: the slots of the pair (``pair``, when already looked up) that explain the
        observation: they lead to ``next_state`` and, where the amounts are told and ``reward``
        was observed, pay it.
        Virtual slots ("nothing happens" where no told outcome is that, probability 0) never
        explain an observation: where only one does, the action did not apply (no slot)."""
        pair = self.pair(state, action) if pair is None else pair
        consistent = (pair.successor == next_state) & ~pair.slot_virtual
        if reward is not None and self.rewards_told:  # np.isclose costs 100 us a call here
            consistent &= np.abs(pair.outcome_reward - reward) <= REWARD_TOLERANCE
        return consistent

    def shows_applied(self, state: int, action: int, next_state: int,
                      reward: float | None = None) -> bool:
        """Whether the observation proves that the action applied: the state changed, or (the
        amounts told) the reward is not what a failed attempt pays (the step reward), as when a
        move that fails inside its ``probabilistic`` still pays the cost written beside it."""
        if next_state != state:
            return True
        return reward is not None and self.rewards_told and not math.isclose(
            reward, self.step_reward, rel_tol=0.0, abs_tol=REWARD_TOLERANCE)
