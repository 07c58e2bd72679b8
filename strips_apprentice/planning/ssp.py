"""Stochastic shortest paths: gamma = 1, an infinite horizon, the expected total reward until the
goal, with a rule for dead ends (states from which the goal cannot be reached, where every
policy's undiscounted return may be -inf).

Dead-end rules (:data:`DEAD_END_RULES`):

- ``penalty`` (fSSPUDE; mdp-lib's and the IPPC's convention): the agent may give up in any state
  at a fixed cost D (``--dead-end-penalty``, default 500, mdp-lib's ``dead_end_cost``): V(s) =
  max(-D, max_a Q(s, a)) in every state with actions. A dead end that keeps paying a step reward
  is worth -D; one where nothing more can be paid (no step reward) stays at 0.
- ``maxprob`` (iSSPUDE, Kolobov, Mausam and Weld, UAI 2012: an infinite dead-end penalty): first
  the largest goal probability P*(s) (MAXPROB, value iteration from 0 with reward 1 on entering
  the goal), then, among the actions that keep it, the largest expected reward *conditioned on
  reaching the goal*: the SSP whose transitions are ``T(s, a, s') P*(s') / P*(s)`` over the kept
  actions. States with P*(s) = 0 are dead ends, valued -inf; ``goal_probability`` holds P*.

Stopping. Undiscounted value iteration has no contraction factor, so the discounted rule does not
apply. It starts from V_0 = 0 and stops when the residual ``r = max |V_k+1 - V_k|`` is at most
epsilon (mdp-lib's convention). The bound it gives: for the greedy policy pi of V = V_k,
``V - V_pi = (I - P_pi)^-1 (V - B V)``, so ``|V(s) - V_pi(s)| <= r N_pi(s)`` where N_pi(s) is the
expected number of steps of pi from s until it stops (goal, or giving up), when pi is proper.
Where every reward is <= 0, V_0 = 0 >= V* and the iterates decrease monotonically, staying upper
bounds, so ``V*(s) - V_pi(s) <= r N_pi(s)``. Where every reward is >= 0 (as MAXPROB), the
iterates increase monotonically to V* (the least fixed point; a start above it could stall at a
larger one in a zero-reward cycle), and the residual gives no a-priori bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.planning.backup import (
    DEFAULT_PENALTY,
    DeadEnds,
    GroupedBackup,
    Progress,
    Solution,
    bellman_backup,
    goal_flags,
    row_entries,
)

__all__ = ["DEAD_END_RULES", "DEFAULT_PENALTY", "MAXPROB_TOLERANCE", "DeadEnds", "goal_flags",
           "ssp_value_iteration"]

MAXPROB_TOLERANCE = 1e-3
"""MAXPROB runs to ``epsilon * MAXPROB_TOLERANCE``: the conditioning divides by P*."""


def _undiscounted_vi(mdp: ArrayMDP, epsilon: float, floor: float | None,
                     max_iterations: int, progress: Progress | None = None,
                     first: int = 1) -> tuple[np.ndarray, float, int, GroupedBackup]:
    """Sweeps from V = 0 until the residual is at most ``epsilon``; ``progress(iteration,
    residual)`` after each, the iterations counted from ``first``."""
    values = np.zeros(mdp.n_states)
    nonterminal = ~mdp.terminal
    sweep = GroupedBackup(mdp)
    residual = math.inf
    for iteration in range(1, max_iterations + 1):
        new = sweep.backup(values, 1.0)
        if floor is not None:
            np.maximum(new, floor, out=new, where=nonterminal)
        residual = float(np.max(np.abs(new - values))) if mdp.n_states else 0.0
        values = new
        if progress is not None:
            progress(first + iteration - 1, residual)
        if residual <= epsilon:
            return values, residual, iteration, sweep
    raise PlanningError(f"SSP value iteration did not converge in {max_iterations} sweeps "
                        f"(residual {residual:g}); a zero-reward cycle or a dead end without "
                        "a penalty may keep it from converging")


def _penalty(mdp: ArrayMDP, epsilon: float, dead_ends: DeadEnds,
             max_iterations: int, progress: Progress | None = None) -> Solution:
    values, residual, iterations, sweep = _undiscounted_vi(mdp, epsilon, dead_ends.floor,
                                                           max_iterations, progress)
    q, policy = sweep.greedy(values, 1.0)
    return Solution(values, q, policy, iterations, residual, 1.0, math.inf,
                    dead_ends=dead_ends)


def _maxprob(mdp: ArrayMDP, epsilon: float, dead_ends: DeadEnds,
             max_iterations: int, progress: Progress | None = None) -> Solution:
    goal = goal_flags(mdp)
    entering = goal[mdp.next_state].astype(np.float64)
    probability_mdp = ArrayMDP(mdp.state_ptr, mdp.row_action, mdp.row_ptr, mdp.next_state,
                               mdp.probability, entering, mdp.action_names, mdp.initial_state,
                               mdp.goal)
    tolerance = epsilon * MAXPROB_TOLERANCE
    p, _, p_iterations, _ = _undiscounted_vi(probability_mdp, tolerance, None, max_iterations,
                                             progress)
    p_full = np.where(goal, 1.0, p)
    q_p = bellman_backup(probability_mdp, p, 1.0)
    row_state = mdp.row_state
    keep = (q_p >= p[row_state] - 10 * tolerance) & (p[row_state] > 0)
    # the conditioned SSP over the kept rows: T(s,a,s') P*(s') / P*(s)
    rows = np.flatnonzero(keep)
    entries, counts = row_entries(mdp.row_ptr, rows)
    weight = mdp.probability[entries] * p_full[mdp.next_state[entries]]
    live = weight > 0
    entry_row = np.repeat(np.arange(len(rows)), counts)
    row_mass = np.bincount(entry_row, weights=weight, minlength=len(rows))
    new_counts = np.bincount(entry_row[live], minlength=len(rows))
    conditioned = ArrayMDP(
        np.concatenate(([0], np.cumsum(np.bincount(row_state[rows],
                                                   minlength=mdp.n_states)))).astype(np.int64),
        mdp.row_action[rows], np.concatenate(([0], np.cumsum(new_counts))).astype(np.int64),
        mdp.next_state[entries[live]], weight[live] / row_mass[entry_row[live]],
        mdp.reward[entries[live]], mdp.action_names, mdp.initial_state, mdp.goal)
    values, residual, iterations, sweep = _undiscounted_vi(conditioned, epsilon, None,
                                                           max_iterations, progress,
                                                           p_iterations + 1)
    q_kept, policy_kept = sweep.greedy(values, 1.0)
    dead = ~goal & (p <= 0)
    values = np.where(dead, -math.inf, values)
    q = np.full(mdp.n_rows, -math.inf)
    q[rows] = q_kept
    policy = (np.where(policy_kept >= 0, rows[np.maximum(policy_kept, 0)], -1) if len(rows)
              else np.full(mdp.n_states, -1))
    # a dead end still needs an action for simulation: its first one
    stuck = dead & ~mdp.terminal
    policy[stuck] = mdp.state_ptr[:-1][stuck]
    return Solution(values, q, policy.astype(np.int32), p_iterations + iterations, residual,
                    1.0, math.inf, dead_ends=dead_ends, goal_probability=p_full)


DeadEndSolver = Callable[[ArrayMDP, float, DeadEnds, int, Progress | None], Solution]
DEAD_END_RULES: dict[str, DeadEndSolver] = {"penalty": _penalty, "maxprob": _maxprob}
"""The solver of each dead-end rule (the names are :data:`DEAD_END_RULE_NAMES`)."""


def ssp_value_iteration(mdp: ArrayMDP, epsilon: float = 1e-6,
                        dead_ends: DeadEnds | None = None,
                        max_iterations: int = 1_000_000,
                        progress: Progress | None = None) -> Solution:
    """Value iteration for the SSP (gamma = 1, infinite horizon) under a dead-end rule (see the
    module docstring for the rules and the stopping argument); ``progress(iteration,
    residual)`` after every sweep (MAXPROB's two passes counted on)."""
    if epsilon <= 0:
        raise PlanningError(f"epsilon must be positive, not {epsilon}")
    dead_ends = dead_ends if dead_ends is not None else DeadEnds()
    return DEAD_END_RULES[dead_ends.rule](mdp, epsilon, dead_ends, max_iterations, progress)
