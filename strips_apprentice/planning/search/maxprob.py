"""Goal-probability problems (an SSP whose only reward is on entering the goal, MAXPROB)
solved by a step-cost search and an evaluation of its policy from below."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.reachability import STUCK
from strips_apprentice.grounding.successors import Expansion
from strips_apprentice.planning.backup import (
    Solution,
    bellman_backup,
    goal_flags,
    ranges,
    row_entries,
)
from strips_apprentice.planning.heuristics import Heuristic, RewardBounds
from strips_apprentice.planning.search.graph import SearchResult
from strips_apprentice.planning.search.models import GUIDE, SearchModel, heuristic_of

GOAL_ENTRY_STEPS = 1_000_000
"""Sweeps of the goal-probability evaluation at most (each one more step of the policy)."""


def is_maxprob(model: SearchModel, gamma: float, horizon: float) -> bool:
    return gamma == 1 and math.isinf(horizon) and model.goal_reward_only


class _StepCostModel:
    """The auxiliary SSP of a goal-probability problem: the same transitions, each costing 1,
    and a dead end without actions self-looping (so that the dead-end penalty prices it)."""

    def __init__(self, model: SearchModel) -> None:
        self.model = model
        self.n_words = model.n_words
        self.initial_state = model.initial_state
        names = model.action_names
        self.action_names = names if STUCK in names else (*names, STUCK)
        self.stuck = self.action_names.index(STUCK)
        self.bounds = RewardBounds(-1.0, -1.0)
        self.goal_reward_only = False
        self.goal_reward = 0.0
        self.heuristics: Mapping[str, Callable[[], Heuristic]] = model.heuristics

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.model.is_goal(rows)


    def expand(self, rows: np.ndarray) -> Expansion:
        exp = self.model.expand(rows)
        has_rows = np.zeros(len(rows), dtype=bool)
        has_rows[exp.row_state] = True
        dead = np.flatnonzero(~has_rows)
        if not len(dead):
            return Expansion(exp.row_state, exp.row_action, exp.row_ptr, exp.next_rows,
                             exp.probability, np.full(len(exp.probability), -1.0))
        row_state = np.concatenate((exp.row_state, dead))
        order = np.argsort(row_state, kind="stable")
        counts = np.concatenate((np.diff(exp.row_ptr), np.ones(len(dead), dtype=np.int64)))
        old_ptr = np.concatenate(([0], np.cumsum(counts)))
        row_ptr = np.concatenate(([0], np.cumsum(counts[order]))).astype(np.int64)
        gather = ranges(old_ptr[:-1][order], counts[order])
        next_rows = np.concatenate((exp.next_rows, rows[dead]))[gather]
        probability = np.concatenate((exp.probability, np.ones(len(dead))))[gather]
        actions = np.concatenate((exp.row_action,
                                  np.full(len(dead), self.stuck, dtype=np.int32)))
        return Expansion(row_state[order], actions[order], row_ptr, next_rows, probability,
                         np.full(len(probability), -1.0))


def goal_probability(mdp: ArrayMDP, policy: np.ndarray, tolerance: float,
                     max_sweeps: int = GOAL_ENTRY_STEPS) -> tuple[np.ndarray, float, int]:
    """P_k(s): the probability that ``policy`` (a row per state, -1: stop) enters the goal
    within k steps, for the first k at which P_k(root) >= 1 - tolerance or P_k stops changing
    (a change below 1e-15). P_k rises monotonically to the goal probability P_pi, so every
    P_k is a lower bound on it. Returns P_k, the last change and k."""
    import scipy.sparse as sp  # imported when first needed: a fast start for the CLI

    goal = goal_flags(mdp)
    acting = np.flatnonzero((policy >= 0) & ~goal)
    rows = policy[acting].astype(np.int64)
    entries, counts = row_entries(mdp.row_ptr, rows)
    matrix = sp.csr_matrix((mdp.probability[entries],
                            (np.repeat(acting, counts), mdp.next_state[entries])),
                           shape=(mdp.n_states, mdp.n_states))
    p = goal.astype(np.float64)
    change = math.inf
    for sweep in range(1, max_sweeps + 1):
        new = np.where(goal, 1.0, matrix @ p)
        change = float(np.max(new - p))
        p = new
        if p[mdp.initial_state] >= 1 - tolerance or change < 1e-15:
            return p, change, sweep
    return p, change, max_sweeps


def maxprob_search(planner: Callable[..., SearchResult], model: SearchModel, epsilon: float,
                   dead_end_penalty: float | None, max_states: int,
                   rng: np.random.Generator | None, max_memory: int | None = None
                   ) -> SearchResult:
    """An SSP whose only reward is G on entering the goal (IPPC-2008 blocksworld p05) is the
    MAXPROB problem: V*(s) = G P*(s), with zero-reward cycles everywhere, where an optimistic
    search stalls (every value stays at the bound G; Kolobov et al.'s FRET exists for that).
    Instead, two bounds that must meet:

    - *lower*: ``planner`` solves the auxiliary SSP where every step costs 1 (guided by
      :data:`GUIDE`, no admissibility needed), whose greedy policy pi is closed on the explicit
      graph; its goal probability is evaluated from below (:func:`goal_probability`), so
      ``G P_k(s0) <= G P_pi(s0) <= V*(s0)``;
    - *upper*: ``G`` where h_max reaches the goal in the relaxation, else 0.

    It returns pi with values ``G P_k`` (0 in goal states: G is paid on entering) when
    ``upper - lower <= epsilon`` (pi is then epsilon-optimal), and raises otherwise (dead
    ends the step costs trade for the penalty, or a policy that gives up: ``--planner vi
    --dead-ends maxprob`` solves those exactly)."""
    result = _bounded(planner, model, math.inf, epsilon, dead_end_penalty, max_states, rng,
                      max_memory)
    lower, upper = result.stats.bounds or (0.0, 0.0)
    if upper - lower > epsilon:
        raise PlanningError(
            f"goal-probability search: the policy found reaches the goal with probability "
            f"{lower / model.goal_reward:.6g} (after {result.solution.iterations:,} steps), the "
            f"bound is {upper / model.goal_reward:.6g}; dead ends or a policy that gives up keep "
            "them apart: use --planner vi --dead-ends maxprob")
    return result


def maxprob_within(planner: Callable[..., SearchResult], model: SearchModel, horizon: int,
                   epsilon: float, dead_end_penalty: float | None, max_states: int,
                   rng: np.random.Generator | None, max_memory: int | None = None
                   ) -> SearchResult:
    """A finite horizon H with gamma = 1 and the goal the only reward: V*_H(s) = G P*_H(s),
    the best probability of entering the goal within H steps. The policy pi of
    :func:`maxprob_search`'s auxiliary SSP, run for H steps, gives ``G P_pi,H(s0) <= V*_H(s0)``
    (:func:`goal_probability` with at most H sweeps); the bound above is ``G`` where h_max
    reaches the goal in at most H steps of the relaxation, else 0. Both are returned (the
    stats' ``bounds``, its residual their gap) whether or not they meet within epsilon: pi is
    stationary, so where the horizon cuts its runs short the gap stays open, and the caller
    reports it."""
    return _bounded(planner, model, horizon, epsilon, dead_end_penalty, max_states, rng,
                    max_memory)


def _bounded(planner: Callable[..., SearchResult], model: SearchModel, horizon: float,
             epsilon: float, dead_end_penalty: float | None, max_states: int,
             rng: np.random.Generator | None, max_memory: int | None) -> SearchResult:
    """The auxiliary search, its policy's goal probability within ``horizon`` steps, and the
    two bounds (:func:`maxprob_search`)."""
    start = time.perf_counter()
    seeded = {} if rng is None else {"rng": rng}  # ILAO* draws nothing
    aux = planner(_StepCostModel(model), 1.0, math.inf, epsilon, GUIDE,
                  dead_end_penalty=dead_end_penalty, max_states=max_states,
                  max_memory=max_memory, **seeded)
    goal_reward = model.goal_reward
    mdp = aux.mdp
    goal = goal_flags(mdp)
    steps = GOAL_ENTRY_STEPS if math.isinf(horizon) else int(horizon)
    probability, _, sweeps = goal_probability(mdp, aux.solution.policy,
                                              epsilon / goal_reward, max_sweeps=steps)
    values = np.where(goal, 0.0, goal_reward * probability)  # G is paid on entering
    distance = float(heuristic_of(model, "hmax").steps(model.initial_state[None, :])[0])
    upper = goal_reward if 0 < distance <= horizon else 0.0
    lower = float(values[mdp.initial_state])
    explicit = ArrayMDP(mdp.state_ptr, mdp.row_action, mdp.row_ptr, mdp.next_state,
                        mdp.probability, np.where(goal[mdp.next_state], goal_reward, 0.0),
                        mdp.action_names, mdp.initial_state, mdp.goal)
    solution = Solution(values, bellman_backup(explicit, values, 1.0), aux.solution.policy,
                        aux.solution.iterations + sweeps, upper - lower, 1.0, horizon,
                        goal_probability=probability)
    stats = dataclasses.replace(aux.stats, heuristic=f"{GUIDE} (then P_pi)",
                                residual=upper - lower, threshold=epsilon,
                                seconds=time.perf_counter() - start, bounds=(lower, upper))
    return SearchResult(explicit, solution, aux.states, aux.node_togo, stats)
