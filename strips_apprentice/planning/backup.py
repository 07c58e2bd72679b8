"""The ground floor of planning: the Bellman kernel and the values every planner shares.

Values are expected returns ``E[sum_{t=0}^{H-1} gamma^t r_t]`` (Sutton and Barto; the paper's
section 2.1 with a horizon). Terminal states (no rows) have value 0. One Bellman backup is
``Q = r + gamma * (T @ V)`` on the (rows x states) CSR matrix ``T``, then a segment maximum over
each state's rows.

A deterministic policy is an array of row indices, one per state (-1 for terminal states); a
stochastic policy is an array of weights, one per row, summing to 1 over each state's rows; a
non-stationary (finite-horizon) policy is a 2-d array whose row ``t`` is the policy used with
``t + 1`` steps to go.

This module imports nothing else of :mod:`strips_apprentice.planning`: the exact solvers, the
SSP rules and the searches all stand on it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, cast

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.budget import release_freed_memory
from strips_apprentice.grounding.mdp import ArrayMDP, MatVec, row_expected_reward

DEFAULT_PENALTY = 500.0
"""mdp-lib's ``dead_end_cost``."""

DEAD_END_RULE_NAMES = ("penalty", "maxprob")
"""The dead-end rules of an SSP (:mod:`strips_apprentice.planning.ssp` solves each)."""


@dataclass(frozen=True)
class DeadEnds:
    """How an SSP treats dead ends: ``rule`` one of :data:`DEAD_END_RULE_NAMES`."""

    rule: str = "penalty"
    penalty: float = DEFAULT_PENALTY

    def __post_init__(self) -> None:
        if self.rule not in DEAD_END_RULE_NAMES:
            raise PlanningError(f"unknown dead-end rule '{self.rule}'; choose one of "
                                f"{', '.join(DEAD_END_RULE_NAMES)}")
        if not self.penalty > 0:
            raise PlanningError(f"the dead-end penalty must be positive, not {self.penalty}")

    def describe(self) -> str:
        if self.rule == "penalty":
            return f"dead-end penalty {self.penalty:g} (give up at cost D, fSSPUDE)"
        return "MAXPROB, then the best reward given the goal is reached (iSSPUDE)"

    @property
    def floor(self) -> float | None:
        """The lowest value a state with actions can have (-D), None without a penalty."""
        return -self.penalty if self.rule == "penalty" else None


def stopping_threshold(gamma: float, horizon: float, epsilon: float) -> float:
    """The Bellman residual at which value iteration and the searches stop: 0 for a finite
    horizon (its backups are exact), ``epsilon`` for an SSP (gamma = 1, mdp-lib's rule, see
    :mod:`strips_apprentice.planning.ssp`), ``epsilon (1 - gamma) / (2 gamma)`` for gamma < 1,
    which makes the greedy policy epsilon-optimal and V within epsilon/2 of V* (Puterman,
    Theorem 6.3.1; Williams and Baird)."""
    if not math.isinf(horizon):
        return 0.0
    if gamma == 1:
        return epsilon
    return epsilon * (1 - gamma) / (2 * gamma) if gamma > 0 else 0.0


def goal_flags(mdp: ArrayMDP) -> np.ndarray:
    """The goal states (the terminal ones where the MDP does not say)."""
    return mdp.goal if mdp.goal is not None else mdp.terminal


def ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The concatenation of ``arange(starts[i], starts[i] + counts[i])`` (int64 arrays): the
    entries of a set of CSR rows from their first entries and lengths."""
    ends = counts.cumsum()
    total = int(ends[-1]) if len(ends) else 0
    return (starts - ends + counts).repeat(counts) + np.arange(total)


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)``, the sorted distinct values of an array (flattened), by numpy's own
    sort-and-compare path: the same values and dtype, without ``np.unique``'s first call
    importing ``numpy.ma`` (10-15 ms of the start-up, to ask whether the array is masked).
    Integers: numpy hashes them, then sorts, the same result; floats: numpy sorts them as here,
    and where NaNs are present (its ``equal_nan`` rule) this is ``np.unique`` itself."""
    aux = np.sort(values, axis=None)
    if aux.dtype.kind in "cfmM" and len(aux) and np.isnan(aux[-1]):
        return np.unique(values)
    keep = np.empty(len(aux), dtype=bool)
    keep[:1] = True
    np.not_equal(aux[1:], aux[:-1], out=keep[1:])
    return aux[keep]


def row_entries(row_ptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the entries of ``rows`` of a CSR ``row_ptr``, concatenated in order; each row's
    entry count)."""
    counts = row_ptr[rows + 1] - row_ptr[rows]
    return ranges(row_ptr[rows], counts), counts


Progress = Callable[[int, float], None]
"""``progress(iteration, residual)``: a planner's hook, called after every sweep."""


@dataclass(frozen=True, eq=False)
class StageChanges:
    """A non-stationary deterministic policy kept as its changes: the policy with 1 step to go
    (``first``), then for every further step the states whose row changes (``states[t - 1]``)
    and their new rows (``rows[t - 1]``). Successive stages of backward induction differ in few
    states, so this takes a few bytes per state where the dense (stages x states) array takes 4
    per state and stage."""

    first: np.ndarray
    states: tuple[np.ndarray, ...] = ()
    rows: tuple[np.ndarray, ...] = ()
    _checkpoints: list[np.ndarray] = field(default_factory=list, repr=False)

    CHECKPOINT = 8
    """Every so many stages a whole policy is kept, built on first use, for :meth:`at`."""

    def __len__(self) -> int:
        return 1 + len(self.states)

    def _checkpoint(self, stage: int) -> tuple[int, np.ndarray]:
        """The kept policy at or below stage index ``stage`` (0-based): (its index, it)."""
        if not self._checkpoints:
            current = self.first.copy()
            self._checkpoints.append(current.copy())
            for t, (states, rows) in enumerate(zip(self.states, self.rows, strict=True),
                                               start=1):
                current[states] = rows
                if t % self.CHECKPOINT == 0:
                    self._checkpoints.append(current.copy())
        index = min(stage // self.CHECKPOINT, len(self._checkpoints) - 1)
        return index * self.CHECKPOINT, self._checkpoints[index]

    def at(self, steps_to_go: int) -> np.ndarray:
        """The policy with ``steps_to_go`` steps left (clipped to the stages kept), from the
        nearest kept policy below and at most ``CHECKPOINT - 1`` changes."""
        stage = min(max(steps_to_go, 1), len(self)) - 1
        base, kept = self._checkpoint(stage)
        out = kept.copy()
        for t in range(base, stage):
            out[self.states[t]] = self.rows[t]
        return out

    def row_at(self, state: int, steps_to_go: int) -> int:
        """One state's row with ``steps_to_go`` steps left: :meth:`at` for one state."""
        stage = min(max(steps_to_go, 1), len(self)) - 1
        base, kept = self._checkpoint(stage)
        row = int(kept[state])
        for t in range(base, stage):
            states = self.states[t]
            i = int(np.searchsorted(states, state))
            if i < len(states) and states[i] == state:
                row = int(self.rows[t][i])
        return row

    def mapped(self, rows: Callable[[np.ndarray], np.ndarray]) -> StageChanges:
        """The same policy with every row mapped (to another model's rows, say)."""
        return StageChanges(rows(self.first), self.states, tuple(rows(r) for r in self.rows))

    @property
    def nbytes(self) -> int:
        return self.first.nbytes + sum(a.nbytes for a in (*self.states, *self.rows))

    def dense(self) -> np.ndarray:
        """The (stages x states) array: row ``t`` is the policy with ``t + 1`` steps to go."""
        out = np.empty((len(self), len(self.first)), dtype=self.first.dtype)
        out[0] = self.first
        for t, (states, rows) in enumerate(zip(self.states, self.rows, strict=True), start=1):
            out[t] = out[t - 1]
            out[t, states] = rows
        return out


@dataclass(frozen=True, eq=False)
class Solution:
    """What a planner returns.

    ``values[s]`` is V(s) (with the full horizon to go); ``policy`` the greedy deterministic
    policy (row per state, -1 where terminal); ``stages`` the non-stationary policy of a
    finite-horizon solve (``stages[t]`` with ``t + 1`` steps to go) when it was kept, built on
    first use from ``stage_changes`` (and kept: changes made to it stay).
    ``residual`` is the last Bellman residual (value iteration) or 0 (backward induction).
    An SSP solve (gamma = 1, infinite horizon) records its ``dead_ends`` rule and, under
    MAXPROB, the goal probability of every state.
    """

    values: np.ndarray
    q_values: np.ndarray
    policy: np.ndarray
    iterations: int
    residual: float
    gamma: float
    horizon: float
    stage_changes: StageChanges | None = field(default=None, repr=False)
    dead_ends: DeadEnds | None = None
    goal_probability: np.ndarray | None = field(default=None, repr=False)

    @cached_property
    def stages(self) -> np.ndarray | None:
        return None if self.stage_changes is None else self.stage_changes.dense()

    def value(self, state: int) -> float:
        return float(self.values[state])

    def policy_at(self, steps_to_go: int) -> np.ndarray:
        """The deterministic policy to follow with ``steps_to_go`` steps left (from the
        (stages x states) array once it is built, else from the changes)."""
        if self.stage_changes is None:
            return self.policy
        if "stages" in self.__dict__:
            stages = self.__dict__["stages"]
            return stages[min(steps_to_go, len(stages)) - 1]
        return self.stage_changes.at(steps_to_go)

    def row_at(self, state: int, steps_to_go: int) -> int:
        """``policy_at(steps_to_go)[state]`` without building a whole policy."""
        if self.stage_changes is None or "stages" in self.__dict__:
            return int(self.policy_at(steps_to_go)[state])
        return self.stage_changes.row_at(state, steps_to_go)


def bellman_backup(mdp: ArrayMDP, values: np.ndarray, gamma: float) -> np.ndarray:
    """Q(s, a) for every row, given V."""
    return mdp.expected_reward + gamma * mdp.matvec(values)


def state_max(mdp: ArrayMDP, q: np.ndarray) -> np.ndarray:
    """max over each state's rows; 0 for terminal states."""
    out = np.zeros(mdp.n_states)
    if mdp.n_rows:
        out[~mdp.terminal] = np.maximum.reduceat(q, mdp.row_starts)
    return out


def greedy_policy(mdp: ArrayMDP, q: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
    """The row of each state with the largest Q (the first among ties); -1 for terminal states."""
    if values is None:
        values = state_max(mdp, q)
    policy = np.full(mdp.n_states, -1, dtype=np.int32)
    if not mdp.n_rows:
        return policy
    best = np.flatnonzero(q >= values[mdp.row_state])
    owner = mdp.row_state[best]
    # rows are sorted by state, so the first best row of a state starts a run of its owner
    first = np.ones(len(best), dtype=bool)
    first[1:] = owner[1:] != owner[:-1]
    policy[owner[first]] = best[first]
    return policy


_BLOCK_ROWS = 1 << 17
"""Rows per cache block of the grouped backup (1 MiB of Q values)."""


class GroupedBackup:
    """Bellman backups with the states grouped by how many actions they have.

    The transition matrix is the MDP's own arrays seen as CSR (shared, not copied, where their
    dtypes already agree: int32 pointers and next states), and the expected rewards one value
    per row. A backup is one CSR mat-vec in the MDP's row order (:class:`MatVec`: numpy's while
    the work is small, scipy's after; bitwise the same), then, for the n states with
    ``c`` actions, ``c`` gathers of their k-th rows (a stride through the rows, no permuted copy
    of the matrix) and ``c - 1`` element-wise maxima over length-n arrays: far cheaper than a
    segment maximum over rows of varying length (``np.maximum.reduceat``). Each row's arithmetic
    is that of :func:`bellman_backup`, so the values are bitwise those of it and
    :func:`state_max`, and the argmax rows those of :func:`greedy_policy` (the first best row).
    """

    def __init__(self, mdp: ArrayMDP) -> None:
        self.n_states, self.n_rows = mdp.n_states, mdp.n_rows
        index: type[np.signedinteger[Any]] = (
            np.int32 if max(mdp.n_rows, mdp.n_entries, mdp.n_states) < 2**31 else np.int64)
        next_state = mdp.next_state.astype(index, copy=False)
        row_ptr = mdp.row_ptr.astype(index, copy=False)

        def matrix() -> Any:
            import scipy.sparse as sp  # imported when the work pays it (MatVec): a fast start

            # scipy only reads these arrays in a mat-vec (nothing here canonicalises the matrix)
            return sp.csr_matrix((mdp.probability, next_state, row_ptr),
                                 shape=(mdp.n_rows, mdp.n_states), copy=False)

        self.matvec = MatVec(mdp.probability, next_state, row_ptr, matrix)
        """``T @ V`` (numpy where the work is small, else scipy's CSR mat-vec: bitwise one)."""
        counts = np.diff(mdp.state_ptr)
        # states by (block of rows, action count): a block's Q values stay in cache while its
        # groups are gathered (a gather through the whole Q array per group was 2x slower)
        live = np.flatnonzero(counts > 0)
        block = mdp.state_ptr[live] // _BLOCK_ROWS
        key = block * (int(counts.max(initial=0)) + 1) + counts[live]
        order = np.argsort(key, kind="stable")
        self._states = live[order].astype(index)
        self._first = mdp.state_ptr[self._states].astype(index)
        key = key[order]
        cuts = np.flatnonzero(np.diff(key)) + 1
        starts = np.concatenate(([0], cuts)).astype(np.int64)
        ends = np.concatenate((cuts, [len(key)])).astype(np.int64)
        self.groups = [(int(a), int(b), int(counts[self._states[a]]))
                       for a, b in zip(starts, ends, strict=True) if b > a]
        """(start, end, c): states ``_states[start:end]`` have c rows each, from ``_first``."""
        del key, order, block, live
        self.reward = row_expected_reward(mdp, compact=True)
        release_freed_memory()  # the set-up's temporaries, before the sweeps allocate theirs

    @property
    def matrix(self) -> Any:
        """T as a scipy.sparse CSR matrix over the MDP's own arrays (scipy imported here)."""
        return self.matvec.matrix

    def q(self, values: np.ndarray, gamma: float) -> np.ndarray:
        """Q(s, a) for every row, in the MDP's row order (as :func:`bellman_backup`)."""
        q = self.matvec(values)
        if gamma != 1:  # times 1 changes no bit: one pass over the rows saved
            q *= gamma
        q += self.reward
        return q

    def backup(self, values: np.ndarray, gamma: float,
               policy: np.ndarray | None = None) -> np.ndarray:
        """max_a Q(s, a) per state (0 where terminal); the argmax rows go into ``policy``."""
        q = self.q(values, gamma)
        new = np.zeros(self.n_states)
        largest = max((end - start for start, end, _ in self.groups), default=0)
        best_buffer, other_buffer = np.empty(largest), np.empty(largest)
        # the rows' index type (int32 or int64), which numpy's stubs cannot follow
        row_buffer = cast("np.ndarray[Any, np.dtype[np.signedinteger[Any]]]",
                          np.empty(largest, dtype=self._first.dtype))
        slot_buffer = np.empty(largest, dtype=self._first.dtype)
        for start, end, c in self.groups:
            n = end - start
            first, best, other = self._first[start:end], best_buffer[:n], other_buffer[:n]
            np.take(q, first, out=best)
            row = row_buffer[:n]
            row[:] = first
            slot = slot_buffer[:n] if policy is not None else None
            if slot is not None:
                slot[:] = 0
            for k in range(1, c):
                row += 1
                np.take(q, row, out=other)
                if slot is not None:  # the first best row: only a strictly larger Q moves it
                    np.copyto(slot, k, where=other > best)
                np.maximum(best, other, out=best)
            states = self._states[start:end]
            new[states] = best
            if policy is not None and slot is not None:
                policy[states] = first + slot
        return new

    def greedy(self, values: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """(Q per row, the greedy policy: first best row per state, -1 where terminal)."""
        policy = np.full(self.n_states, -1, dtype=np.int32)
        self.backup(values, gamma, policy)
        return self.q(values, gamma), policy
