"""The MDP in array form: CSR-like arrays from (state, action) rows to outcome entries.

Layout, for ``S`` states, ``K`` state-action rows and ``E`` outcome entries::

    state_ptr   (S+1,) int32|64 rows of state s are state_ptr[s] : state_ptr[s+1]
    row_action  (K,)   int32    action id of each row (an index into action_names)
    row_ptr     (K+1,) int32|64 entries of row k are row_ptr[k] : row_ptr[k+1]
    next_state  (E,)   int32    s' of each entry
    probability (E,)   float64  T(s, a, s'); each row sums to 1
    reward      (E,)   float64  R(s, a, s') of the entry

The pointers are int32 where their totals fit (the reachable MDP's), so that the planners' CSR
matrix is these very arrays, not a copy. Probabilities and rewards stay float64: the files' own
numbers (0.1, 1/3...) are not float32 numbers, and the planners' values must be those of the
MDP the file describes, to 1e-6 and beyond.

A state with no rows is terminal: goal states (absorbing, reward 0) and dead ends (no applicable
action) alike. Nothing here knows where the MDP came from: planners take any ArrayMDP, grounded,
learned or written by hand (:meth:`ArrayMDP.from_table`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from strips_apprentice.errors import PlanningError

if TYPE_CHECKING:
    import scipy.sparse as sp


@dataclass(frozen=True, eq=False)
class ArrayMDP:
    state_ptr: np.ndarray
    row_action: np.ndarray
    row_ptr: np.ndarray
    next_state: np.ndarray
    probability: np.ndarray
    reward: np.ndarray
    action_names: tuple[str, ...]
    initial_state: int = 0
    goal: np.ndarray | None = None  # (S,) bool, where known

    def __post_init__(self) -> None:
        s, k, e = self.n_states, self.n_rows, len(self.next_state)
        if len(self.state_ptr) != s + 1 or self.state_ptr[0] != 0 or self.state_ptr[-1] != k:
            raise PlanningError("state_ptr must run from 0 to the number of rows")
        if len(self.row_ptr) != k + 1 or self.row_ptr[0] != 0 or self.row_ptr[-1] != e:
            raise PlanningError("row_ptr must run from 0 to the number of entries")
        if len(self.probability) != e or len(self.reward) != e or len(self.row_action) != k:
            raise PlanningError("entry arrays must all have one value per entry")
        if e and (self.next_state.min() < 0 or self.next_state.max() >= s):
            raise PlanningError("next_state holds an index outside the states")
        if k and np.any(np.diff(self.row_ptr) == 0):
            raise PlanningError("every state-action row needs at least one outcome entry")
        if not 0 <= self.initial_state < max(s, 1):
            raise PlanningError(f"initial state {self.initial_state} is not a state")

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        return len(self.state_ptr) - 1

    @property
    def n_rows(self) -> int:
        return len(self.row_ptr) - 1

    @property
    def n_entries(self) -> int:
        return len(self.next_state)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.state_ptr, self.row_action, self.row_ptr,
                                      self.next_state, self.probability, self.reward))

    # ------------------------------------------------------------------ derived arrays
    @cached_property
    def row_state(self) -> np.ndarray:
        """The state of each row."""
        return np.repeat(np.arange(self.n_states, dtype=np.int64), np.diff(self.state_ptr))

    @cached_property
    def terminal(self) -> np.ndarray:
        """States with no rows."""
        return self.state_ptr[1:] == self.state_ptr[:-1]

    @cached_property
    def expected_reward(self) -> np.ndarray:
        """r(s, a) = sum over s' of T(s, a, s') R(s, a, s'), per row."""
        if not self.n_rows:
            return np.zeros(0)
        return row_expected_reward(self)

    @cached_property
    def transition_matrix(self) -> sp.csr_matrix:
        """T as a (rows x states) CSR matrix: ``T @ V`` is the expected next value per row."""
        import scipy.sparse as sp  # imported when first needed: a fast start for the CLI

        # copies: scipy may canonicalise (sort, merge duplicate s' of a row) its arrays in place
        return sp.csr_matrix(
            (self.probability.copy(), self.next_state.copy(), self.row_ptr.copy()),
            shape=(self.n_rows, self.n_states))

    @cached_property
    def row_starts(self) -> np.ndarray:
        """The first row of every non-terminal state (for segment max / argmax)."""
        return self.state_ptr[:-1][~self.terminal]

    def rows_of(self, state: int) -> range:
        return range(int(self.state_ptr[state]), int(self.state_ptr[state + 1]))

    def entries_of(self, row: int) -> range:
        return range(int(self.row_ptr[row]), int(self.row_ptr[row + 1]))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_table(
        cls,
        table: Mapping[int, Mapping[int | str, Sequence[tuple[float, int, float]]]],
        n_states: int | None = None,
        action_names: Sequence[str] | None = None,
        initial_state: int = 0,
    ) -> ArrayMDP:
        """Build from a Gymnasium-style table ``P[s][a] = [(prob, next_state, reward), ...]``.

        States missing from the table (or with no actions) are terminal. Actions may be ints
        (indices into ``action_names``) or names.
        """
        names: list[str] = list(action_names or [])
        index = {n: i for i, n in enumerate(names)}
        size = n_states if n_states is not None else 1 + max(
            [s for s in table] + [t for acts in table.values() for outs in acts.values()
                                  for _, t, _ in outs], default=-1)
        outside = [s for s in table if not 0 <= s < size]
        if outside:
            raise PlanningError(f"state {outside[0]} of the table is outside the {size} states")
        state_ptr, row_action, row_ptr = [0], [], [0]
        next_state, prob, reward = [], [], []
        for s in range(size):
            for a, outcomes in table.get(s, {}).items():
                if isinstance(a, str):
                    if a not in index:
                        index[a] = len(names)
                        names.append(a)
                    a = index[a]
                elif a < 0:
                    raise PlanningError(f"state {s}: action index {a} is negative")
                elif a >= len(names):
                    names.extend(str(i) for i in range(len(names), a + 1))
                if not outcomes:
                    raise PlanningError(f"state {s}, action {a}: no outcomes")
                total = sum(p for p, _, _ in outcomes)
                if abs(total - 1) > 1e-9 or any(p < 0 for p, _, _ in outcomes):
                    raise PlanningError(f"state {s}, action {a}: probabilities sum to {total}")
                for p, t, r in outcomes:
                    next_state.append(t)
                    prob.append(p)
                    reward.append(r)
                row_action.append(a)
                row_ptr.append(len(next_state))
            state_ptr.append(len(row_action))
        return cls(
            state_ptr=np.asarray(state_ptr, dtype=np.int64),
            row_action=np.asarray(row_action, dtype=np.int32),
            row_ptr=np.asarray(row_ptr, dtype=np.int64),
            next_state=np.asarray(next_state, dtype=np.int32),
            probability=np.asarray(prob, dtype=np.float64),
            reward=np.asarray(reward, dtype=np.float64),
            action_names=tuple(names),
            initial_state=initial_state,
        )


_REWARD_BLOCK = 1 << 20
"""Rows per block of :func:`row_expected_reward` (its products take 8 MiB, not 8 B per entry)."""


def row_expected_reward(mdp: ArrayMDP) -> np.ndarray:
    """r(s, a) = sum over s' of T(s, a, s') R(s, a, s') per row, in blocks of rows: each row's
    sum is the same ``np.add.reduceat`` over its own entries as over the whole array."""
    out = np.empty(mdp.n_rows)
    ptr = mdp.row_ptr
    for r0 in range(0, mdp.n_rows, _REWARD_BLOCK):
        r1 = min(r0 + _REWARD_BLOCK, mdp.n_rows)
        e0, e1 = int(ptr[r0]), int(ptr[r1])
        out[r0:r1] = np.add.reduceat(mdp.probability[e0:e1] * mdp.reward[e0:e1],
                                     ptr[r0:r1] - e0)
    return out
