"""Exact planners on any :class:`~strips_apprentice.grounding.mdp.ArrayMDP`: value iteration,
backward induction, policy evaluation, and :func:`solve`, the one dispatch on the horizon and
gamma (the agents and teachers plan through it). The Bellman kernel they share is
:mod:`strips_apprentice.planning.backup`.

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
from typing import TYPE_CHECKING

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.budget import MemoryBudget, format_size
from strips_apprentice.grounding.mdp import MATVEC_BYTES_PER_ENTRY, ArrayMDP, numpy_matvec
from strips_apprentice.planning.backup import (
    DeadEnds,
    GroupedBackup,
    Progress,
    Solution,
    StageChanges,
    bellman_backup,
    greedy_policy,
    state_max,
    stopping_threshold,
)
from strips_apprentice.planning.ssp import ssp_value_iteration

if TYPE_CHECKING:
    import scipy.sparse as sp

__all__ = ["DeadEnds", "GroupedBackup", "Progress", "Solution", "StageChanges",
           "backward_induction", "bellman_backup", "evaluate_policy", "greedy_policy",
           "solve", "solver_bytes", "state_max", "value_iteration"]

SOLVER_BYTES_PER_ROW = 16
"""Bytes an exact planner allocates per row beside the MDP: the expected reward and Q of each
row (float64). With :data:`SOLVER_BYTES_PER_STATE`, against the peak that tracemalloc measured
over the MDP (scipy imported before): shipped blocksworld p7 (65,990 states, 373,154 rows) 8.1 MB
for backward induction with its stages (estimate 10.2 MB), 7.0 MB for SSP value iteration; p8
(695,417 states, 4,189,502 rows) 83 MB (estimate 112 MB); p6 (7,057 states) 1.6 MB (estimate
1.0 MB: some 0.6 MB that do not grow with the problem)."""
SOLVER_BYTES_PER_STATE = 64
"""Per state: the values before and after a sweep, the residual's temporaries, the grouping of
states by action count and the policy."""
MAXPROB_BYTES_PER_ENTRY = 128
"""Per transition, the MAXPROB rule's two auxiliary MDPs (the goal-entry rewards, the
conditioned copy and their index temporaries): 91 MB measured on p7's 746,308 transitions."""

def solver_bytes(mdp: ArrayMDP, horizon: float, dead_ends: DeadEnds | None = None) -> int:
    """Bytes :func:`solve` allocates beside the MDP at its peak, before a finite horizon's
    stage policies (which :func:`backward_induction` counts as they grow)."""
    need = SOLVER_BYTES_PER_ROW * mdp.n_rows + SOLVER_BYTES_PER_STATE * mdp.n_states
    if numpy_matvec(mdp.n_entries):  # a small MDP's first products are numpy's (MatVec)
        need += MATVEC_BYTES_PER_ENTRY * mdp.n_entries
    if math.isinf(horizon) and dead_ends is not None and dead_ends.rule == "maxprob":
        need += MAXPROB_BYTES_PER_ENTRY * mdp.n_entries
    return need


def _solver_name(gamma: float, horizon: float) -> str:
    if not math.isinf(horizon):
        return "backward induction"
    return "SSP value iteration" if gamma >= 1 else "value iteration"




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
    threshold = stopping_threshold(gamma, math.inf, epsilon)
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
                       progress: Progress | None = None,
                       budget: MemoryBudget | None = None, held: int = 0) -> Solution:
    """Finite-horizon optimal values ``V_H`` by ``H`` backups from ``V_0 = 0`` (0 <= gamma <= 1);
    ``progress(iteration, residual)`` after every backup (residual = max |V_k - V_k-1|).

    With ``keep_stages`` the non-stationary optimal policy is kept (``stages[t]`` for ``t + 1``
    steps to go), as :class:`StageChanges`. Once a backup leaves the values unchanged every later
    stage is the same, so the induction stops there (``iterations`` tells how many backups were
    made).

    ``budget``: before every backup, ``held`` bytes (the caller's, the MDP and the working arrays
    included) and the stages kept so far, with the next stage's policy, must fit; else a
    :class:`~strips_apprentice.errors.GroundingError` says after how many backups it stopped.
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
    kept = 0  # bytes of the stage policies kept
    for _ in range(int(horizon)):
        if budget is not None and keep_stages:
            budget.check_room(held + kept, 4 * mdp.n_states,
                              f"backward induction stopped after {iterations} of "
                              f"{int(horizon)} backups on the reachable MDP of "
                              f"{mdp.n_states:,} states, its stage policies holding "
                              f"{format_size(kept)}", "try a shorter horizon")
        stage = np.full(mdp.n_states, -1, dtype=np.int32) if keep_stages else None
        new = sweep.backup(values, gamma, stage)
        iterations += 1
        if stage is not None:
            if last is None:
                first = stage
                kept += stage.nbytes
            else:
                moved = np.flatnonzero(stage != last).astype(np.int32)
                changed.append(moved)
                rows.append(stage[moved])
                kept += 2 * moved.nbytes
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
          progress: Progress | None = None,
          budget: MemoryBudget | None = None, held: int = 0) -> Solution:
    """Backward induction for a finite horizon (a whole number: 2.5 is refused, not rounded),
    value iteration for an infinite one: discounted for gamma < 1, the stochastic shortest path
    under ``dead_ends`` for gamma = 1 (:mod:`strips_apprentice.planning.ssp`).
    ``progress(iteration, residual)`` follows the sweeps.

    ``budget``: the planner's own arrays (:func:`solver_bytes`, then backward induction's
    stages as they grow) must fit in it beside the ``held`` bytes (the caller's: the MDP, its
    states); else a :class:`~strips_apprentice.errors.GroundingError` says where it stopped,
    before anything is allocated."""
    if budget is not None:
        need = solver_bytes(mdp, horizon, dead_ends)
        budget.check_room(held, need,
                          f"{_solver_name(gamma, horizon)} stopped before its first backup, "
                          f"with the reachable MDP of {mdp.n_states:,} states and "
                          f"{mdp.n_entries:,} transitions built")
        held += need
    if math.isinf(horizon):
        if gamma >= 1:
            return ssp_value_iteration(mdp, epsilon, dead_ends, progress=progress)
        return value_iteration(mdp, gamma, epsilon, initial_values=initial_values,
                               progress=progress)
    return backward_induction(mdp, horizon, gamma,  # type: ignore[arg-type]  # checks it
                              progress=progress, budget=budget, held=held)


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
