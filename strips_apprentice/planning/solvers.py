"""Exact planners on any :class:`~strips_apprentice.grounding.mdp.ArrayMDP`.

Values are expected returns ``E[sum_{t=0}^{H-1} gamma^t r_t]`` (Sutton and Barto; the paper's
section 2.1 with a horizon). Terminal states (no rows) have value 0. One Bellman backup is
``Q = r + gamma * (T @ V)`` on the (rows x states) CSR matrix ``T``, then a segment maximum over
each state's rows.

A deterministic policy is an array of row indices, one per state (-1 for terminal states); a
stochastic policy is an array of weights, one per row, summing to 1 over each state's rows; a
non-stationary (finite-horizon) policy is a 2-d array whose row ``t`` is the policy used with
``t + 1`` steps to go.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.budget import release_freed_memory
from strips_apprentice.grounding.mdp import ArrayMDP, row_expected_reward

if TYPE_CHECKING:
    import scipy.sparse as sp

    from strips_apprentice.planning.ssp import DeadEnds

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

    def __len__(self) -> int:
        return 1 + len(self.states)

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
        """The deterministic policy to follow with ``steps_to_go`` steps left."""
        if self.stages is None:
            return self.policy
        return self.stages[min(steps_to_go, len(self.stages)) - 1]


def bellman_backup(mdp: ArrayMDP, values: np.ndarray, gamma: float) -> np.ndarray:
    """Q(s, a) for every row, given V."""
    return mdp.expected_reward + gamma * (mdp.transition_matrix @ values)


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
    per row. A backup is one CSR mat-vec in the MDP's row order, then, for the n states with
    ``c`` actions, ``c`` gathers of their k-th rows (a stride through the rows, no permuted copy
    of the matrix) and ``c - 1`` element-wise maxima over length-n arrays: far cheaper than a
    segment maximum over rows of varying length (``np.maximum.reduceat``). Each row's arithmetic
    is that of :func:`bellman_backup`, so the values are bitwise those of it and
    :func:`state_max`, and the argmax rows those of :func:`greedy_policy` (the first best row).
    """

    def __init__(self, mdp: ArrayMDP) -> None:
        import scipy.sparse as sp  # imported when first needed: a fast start for the CLI

        self.n_states, self.n_rows = mdp.n_states, mdp.n_rows
        index = np.int32 if max(mdp.n_rows, mdp.n_entries, mdp.n_states) < 2**31 else np.int64
        # scipy only reads these arrays in a mat-vec (nothing here canonicalises the matrix)
        self.matrix = sp.csr_matrix(
            (mdp.probability, mdp.next_state.astype(index, copy=False),
             mdp.row_ptr.astype(index, copy=False)),
            shape=(mdp.n_rows, mdp.n_states), copy=False)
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

    def q(self, values: np.ndarray, gamma: float) -> np.ndarray:
        """Q(s, a) for every row, in the MDP's row order (as :func:`bellman_backup`)."""
        q = self.matrix @ values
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
        row_buffer = np.empty(largest, dtype=self._first.dtype)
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


def q_values(mdp: ArrayMDP, values: np.ndarray, gamma: float) -> np.ndarray:
    return bellman_backup(mdp, values, gamma)


def value_iteration(mdp: ArrayMDP, gamma: float, epsilon: float = 1e-6,
                    max_iterations: int = 1_000_000,
                    initial_values: np.ndarray | None = None,
                    progress: Progress | None = None) -> Solution:
    """Discounted value iteration (gamma < 1), from ``initial_values`` (warm start) or 0;
    ``progress(iteration, residual)`` after every sweep.

    Stops when the Bellman residual ``||V_{k+1} - V_k||_inf`` falls below
    ``epsilon * (1 - gamma) / (2 * gamma)``, which makes the greedy policy epsilon-optimal and
    ``V_{k+1}`` within epsilon/2 of V* (Puterman, Theorem 6.3.1; Williams and Baird).
    """
    if not 0 <= gamma < 1:
        raise PlanningError(f"value iteration needs 0 <= gamma < 1, not {gamma}; "
                            "use a finite horizon for gamma = 1")
    if epsilon <= 0:
        raise PlanningError(f"epsilon must be positive, not {epsilon}")
    threshold = epsilon * (1 - gamma) / (2 * gamma) if gamma > 0 else 0.0
    values = np.zeros(mdp.n_states) if initial_values is None else np.array(initial_values,
                                                                           dtype=np.float64)
    if values.shape != (mdp.n_states,):
        raise PlanningError(f"initial values need shape ({mdp.n_states},), not {values.shape}")
    values[mdp.terminal] = 0.0
    residual = math.inf
    iterations = 0
    sweep = GroupedBackup(mdp)
    while iterations < max_iterations:
        new = sweep.backup(values, gamma)
        residual = float(np.max(np.abs(new - values))) if mdp.n_states else 0.0
        values = new
        iterations += 1
        if progress is not None:
            progress(iterations, residual)
        if residual <= threshold:
            break
    else:
        raise PlanningError(f"value iteration did not converge in {max_iterations} sweeps "
                            f"(residual {residual:g})")
    q, policy = sweep.greedy(values, gamma)
    return Solution(values, q, policy, iterations, residual, gamma, math.inf)


def backward_induction(mdp: ArrayMDP, horizon: int, gamma: float = 1.0,
                       keep_stages: bool = True,
                       progress: Progress | None = None) -> Solution:
    """Finite-horizon optimal values ``V_H`` by ``H`` backups from ``V_0 = 0`` (0 <= gamma <= 1);
    ``progress(iteration, residual)`` after every backup (residual = max |V_k - V_k-1|).

    With ``keep_stages`` the non-stationary optimal policy is kept (``stages[t]`` for ``t + 1``
    steps to go), as :class:`StageChanges`. Once a backup leaves the values unchanged every later
    stage is the same, so the induction stops there (``iterations`` tells how many backups were
    made).
    """
    if horizon < 0 or int(horizon) != horizon:
        raise PlanningError(f"the horizon must be a whole number >= 0, not {horizon}")
    if not 0 <= gamma <= 1:
        raise PlanningError(f"gamma must be in [0, 1], not {gamma}")
    values = np.zeros(mdp.n_states)
    first: np.ndarray | None = None
    changed: list[np.ndarray] = []
    rows: list[np.ndarray] = []
    last: np.ndarray | None = None
    iterations = 0
    sweep = GroupedBackup(mdp)
    previous = values
    for _ in range(int(horizon)):
        stage = np.full(mdp.n_states, -1, dtype=np.int32) if keep_stages else None
        new = sweep.backup(values, gamma, stage)
        iterations += 1
        if stage is not None:
            if last is None:
                first = stage
            else:
                moved = np.flatnonzero(stage != last).astype(np.int32)
                changed.append(moved)
                rows.append(stage[moved])
            last = stage
        converged = np.array_equal(new, values)
        if progress is not None:
            progress(iterations, float(np.max(np.abs(new - values), initial=0.0)))
        previous, values = values, new
        if converged:
            break
    # Q with the full horizon to go: one more backup of V_{H-1}
    if last is not None:
        q, policy = sweep.q(previous, gamma), last
    elif horizon:
        q, policy = sweep.greedy(previous, gamma)
    else:
        q, policy = np.zeros(mdp.n_rows), np.full(mdp.n_states, -1, dtype=np.int32)
    stages = StageChanges(first, tuple(changed), tuple(rows)) if first is not None else None
    return Solution(values, q, policy, iterations, 0.0, gamma, horizon, stages)


def solve(mdp: ArrayMDP, gamma: float, horizon: float = math.inf, epsilon: float = 1e-6,
          initial_values: np.ndarray | None = None,
          dead_ends: DeadEnds | None = None,
          progress: Progress | None = None) -> Solution:
    """Backward induction for a finite horizon (a whole number: 2.5 is refused, not rounded),
    value iteration for an infinite one: discounted for gamma < 1, the stochastic shortest path
    under ``dead_ends`` for gamma = 1 (:mod:`strips_apprentice.planning.ssp`).
    ``progress(iteration, residual)`` follows the sweeps."""
    if math.isinf(horizon):
        if gamma >= 1:
            from strips_apprentice.planning.ssp import ssp_value_iteration  # ssp imports us

            return ssp_value_iteration(mdp, epsilon, dead_ends, progress=progress)
        return value_iteration(mdp, gamma, epsilon, initial_values=initial_values,
                               progress=progress)
    return backward_induction(mdp, horizon, gamma,  # type: ignore[arg-type]  # checks it
                              progress=progress)


# ---------------------------------------------------------------------- policy evaluation
def _policy_matrix(mdp: ArrayMDP, policy: np.ndarray) -> sp.csr_matrix:
    """(states x rows) weights of a deterministic or stochastic stationary policy."""
    import scipy.sparse as sp  # imported when first needed: a fast start for the CLI

    policy = np.asarray(policy)
    nonterminal = ~mdp.terminal
    if np.issubdtype(policy.dtype, np.integer):
        if policy.shape != (mdp.n_states,):
            raise PlanningError(f"a deterministic policy needs one row per state "
                                f"({mdp.n_states}), not shape {policy.shape}")
        states = np.flatnonzero(nonterminal)
        rows = policy[states]
        bad = (rows < mdp.state_ptr[states]) | (rows >= mdp.state_ptr[states + 1])
        if np.any(bad):
            s = int(states[np.argmax(bad)])
            raise PlanningError(f"the policy picks row {int(policy[s])}, which is not an action "
                                f"of state {s}")
        return sp.csr_matrix((np.ones(len(states)), (states, rows)),
                             shape=(mdp.n_states, mdp.n_rows))
    if policy.shape != (mdp.n_rows,):
        raise PlanningError(f"a stochastic policy needs one weight per row ({mdp.n_rows}), "
                            f"not shape {policy.shape}")
    if np.any(policy < 0):
        raise PlanningError("policy weights must be non-negative")
    totals = np.bincount(mdp.row_state, weights=policy, minlength=mdp.n_states)
    if np.any(np.abs(totals[nonterminal] - 1) > 1e-9):
        s = int(np.flatnonzero(nonterminal & (np.abs(totals - 1) > 1e-9))[0])
        raise PlanningError(f"policy weights of state {s} sum to {totals[s]:g}, not 1")
    return sp.csr_matrix((policy, (mdp.row_state, np.arange(mdp.n_rows))),
                         shape=(mdp.n_states, mdp.n_rows))


def evaluate_policy(mdp: ArrayMDP, policy: np.ndarray, gamma: float,
                    horizon: float = math.inf) -> np.ndarray:
    """V_pi exactly: by ``horizon`` backups for a finite horizon, by a sparse linear solve of
    ``(I - gamma P_pi) V = r_pi`` for an infinite one (gamma < 1, or gamma = 1 for a proper
    policy: one that reaches a terminal state from everywhere with probability 1).

    ``policy`` is deterministic (row per state), stochastic (weight per row) or, for a finite
    horizon, non-stationary (one deterministic policy per number of steps to go).
    """
    policy = np.asarray(policy)
    if policy.ndim == 2:
        if math.isinf(horizon):
            raise PlanningError("a non-stationary policy needs a finite horizon")
        values = np.zeros(mdp.n_states)
        previous: np.ndarray | None = None
        for t in range(int(horizon)):
            stage = policy[min(t, len(policy) - 1)]
            if previous is None or not np.array_equal(stage, previous):
                # the policy's own (states x states) transitions: a backup of its rows only,
                # built again only when the stage changes
                w = _policy_matrix(mdp, stage)
                p_pi, r_pi = w @ mdp.transition_matrix, w @ mdp.expected_reward
                previous = stage
            values = r_pi + gamma * (p_pi @ values)
        return values
    w = _policy_matrix(mdp, policy)
    p_pi = (w @ mdp.transition_matrix).tocsr()
    r_pi = w @ mdp.expected_reward
    if math.isinf(horizon):
        if gamma > 1:
            raise PlanningError(f"gamma must be at most 1, not {gamma}")
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        system = sp.identity(mdp.n_states, format="csc") - gamma * p_pi.tocsc()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", spla.MatrixRankWarning)
            values = np.asarray(spla.spsolve(system, r_pi), dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(values)):  # gamma = 1: a cycle that never stops
            raise PlanningError("the policy is improper: with gamma = 1 some state never "
                                "reaches a terminal state, so its infinite-horizon value is "
                                "undefined")
        return values
    values = np.zeros(mdp.n_states)
    for _ in range(int(horizon)):
        values = r_pi + gamma * (p_pi @ values)
    return values
