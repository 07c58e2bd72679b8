"""The arrays every model of a learning task shares: the slot layout of its rows
(:class:`SlotLayout`, dense or sparse), how each row's slots decompose into the parts' branches
(:class:`PartStructure`), and one (state, action) pair's slots (:class:`PairSlots`). Built by
:class:`~strips_apprentice.agent.environment.LearningEnvironment`."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from strips_apprentice.grounding import ArrayMDP


@dataclass(frozen=True, eq=False)
class SlotLayout:
    """Fixed array layout of every model the agent plans on (true or learned).

    Rows are (non-goal state, ground action) pairs, state by state, plus one row for the trap
    state ``S_max`` (index ``n_states``); each row has ``max_outcomes + 2`` entry slots: the
    outcome slots, a self-loop (an attempt that changes nothing), and the trap. Only the
    probabilities (and, when rewards are learned, the rewards) change from one model to the
    next, so building a model is filling an array.

    **Dense or sparse.** A dense layout (``dense``) has a row for every pair, in action order. A
    sparse one, for problems whose pairs do not fit, has a row for each pair whose action
    applies (the reachable MDP's rows) and, in a state where some action does not apply, two
    *aggregate* rows standing for all those pairs (its *members*): every attempt of them fails,
    so in any model the agent plans on each member is a certain stay (predicted inapplicable,
    or changing nothing), a certain step into the trap (a don't-know), or, only where a learner
    says "applies" of an action that does not (:class:`LearningEnvironment`), planned as a
    stay. The first aggregate row is the members' stay, the second their trap;
    :func:`~strips_apprentice.agent.compact.compact_layout` drops either where no member is
    in its class and names a kept one by its lowest member, which is the row the dense layout
    would have kept: both layouts give the same compact model.
    """

    n_states: int
    n_actions: int
    max_outcomes: int
    row_states: np.ndarray  # non-goal states, in row-block order
    state_ptr: np.ndarray
    row_action: np.ndarray  # an aggregate row: its state's lowest member
    row_ptr: np.ndarray
    next_state: np.ndarray  # (rows, slots)
    reward: np.ndarray  # (rows, slots)
    action_names: tuple[str, ...]
    aggregate: np.ndarray | None = None
    """(rows,) int8 of a sparse layout: 0 a pair's row, 1 the members' stay, 2 their trap."""

    @property
    def slots(self) -> int:
        return self.max_outcomes + 2

    @property
    def trap(self) -> int:
        return self.n_states

    @property
    def dense(self) -> bool:
        return self.aggregate is None

    @cached_property
    def row_state(self) -> np.ndarray:
        """The state of each row (the trap's row: ``n_states``)."""
        return np.repeat(np.arange(self.n_states + 1, dtype=np.int64), np.diff(self.state_ptr))

    @cached_property
    def _pair_keys(self) -> tuple[np.ndarray, np.ndarray]:
        """A sparse layout's pair rows and their keys state * n_actions + action, ascending."""
        assert self.aggregate is not None
        rows = np.flatnonzero(self.aggregate == 0)
        return rows, self.row_state[rows] * self.n_actions + self.row_action[rows]

    def find(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The row of each (state, action) pair; -1 for a member of a sparse layout's
        aggregates (its action does not apply there) and for a goal state's pairs."""
        states, actions = np.asarray(states, dtype=np.int64), np.asarray(actions, dtype=np.int64)
        if self.aggregate is None:
            has_rows = self.state_ptr[states + 1] > self.state_ptr[states]
            return np.where(has_rows, self.state_ptr[states] + actions, -1)
        rows, keys = self._pair_keys
        wanted = states * self.n_actions + actions
        at = np.minimum(np.searchsorted(keys, wanted), max(len(keys) - 1, 0))
        found = (keys[at] == wanted) if len(keys) else np.zeros(len(wanted), dtype=bool)
        return np.where(found, rows[at] if len(keys) else -1, -1)

    def row_of(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The row of each (non-goal state, action) pair: in a sparse layout a member's row is
        its state's aggregate stay (a failed attempt)."""
        rows = self.find(states, actions)
        if self.aggregate is None:
            return rows
        return np.where(rows >= 0, rows, self.members_row(np.asarray(states)))

    def members_row(self, states: np.ndarray) -> np.ndarray:
        """A sparse layout's aggregate stay row of each state (-1 where it has none): the last
        two rows of a state with members are its aggregates."""
        states = np.asarray(states, dtype=np.int64)
        end = self.state_ptr[states + 1]
        has = (end - self.state_ptr[states] >= 2) & (self.aggregate is not None)
        last = np.maximum(end - 2, 0)
        agg = self.aggregate if self.aggregate is not None else np.zeros(1, dtype=np.int8)
        ok = has & (agg[np.minimum(last, len(agg) - 1)] == 1)
        return np.where(ok, last, -1)

    def mdp(self, probability: np.ndarray, reward: np.ndarray | None = None) -> ArrayMDP:
        """An ArrayMDP with these (rows, slots) probabilities (and rewards, when changed)."""
        return ArrayMDP(self.state_ptr, self.row_action, self.row_ptr, self.next_state.ravel(),
                        probability.ravel(),
                        (self.reward if reward is None else reward).ravel(),
                        self.action_names, 0)


@dataclass(frozen=True, eq=False)
class PartStructure:
    """How the slots of every (state, action) decompose into parts' branches.

    ``part[s, a, j]``: the id (an index into ``part_schema``) of the j-th active part, -1 past the
    last; ``branch[s, a, o, j]``: the branch of that part in slot ``o``. Jointly there is one part
    per schema (its outcomes are the branches), and ``branch`` is a broadcast view. Each part id
    has ``n_branches`` branches (virtual ones included) with true ``probability``, ``no_change``
    the index of its branch that changes nothing (``virtual`` where that branch is the added
    "nothing happens", of true probability 0), and ``deterministic`` parts (one real branch)
    need no learning. ``lifted`` is the part's leaf in its schema's lifted effect (0 jointly).
    """

    part: np.ndarray
    branch: np.ndarray
    part_schema: np.ndarray
    lifted: np.ndarray
    n_branches: np.ndarray
    no_change: np.ndarray
    deterministic: np.ndarray
    probability: np.ndarray
    names: tuple[str, ...]
    virtual: np.ndarray

    @property
    def n_parts(self) -> int:
        return len(self.part_schema)


@dataclass
class PairSlots:
    """The outcome slots of one (state, action) pair, row or member alike
    (:meth:`LearningEnvironment.pair`)."""

    row: int
    """Its layout row (-1: a member of the aggregates)."""
    applicable: bool
    no_op: bool
    successor: np.ndarray
    slot_exists: np.ndarray
    slot_virtual: np.ndarray
    probability: np.ndarray
    outcome_reward: np.ndarray
    reward_features: np.ndarray
    part: np.ndarray
    branch: np.ndarray
