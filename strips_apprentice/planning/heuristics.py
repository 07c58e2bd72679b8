"""Admissible heuristics for heuristic search: upper bounds on V*, from a lower bound on the
number of steps to the goal and bounds on the rewards.

Rewards are maximised, so an admissible heuristic h has h(s) >= V*(s). Every heuristic here has
two parts:

- a *distance*: a lower bound L(s) on the number of transitions needed to enter the goal (inf
  where it cannot be entered); ``hmax`` takes h_max with unit costs in the all-outcomes
  determinization (every outcome of every ground action its own deterministic action) under the
  delete relaxation (negative and disjunctive preconditions dropped, conditional adds taken as
  unconditional: all optimistic, so L stays a lower bound); ``blind`` takes L = 1 for every
  non-goal state (mdp-lib's zero heuristic: no distance information); on an explicit MDP,
  :class:`ExactDistance` takes the exact distance in its all-outcomes determinization;
- :func:`value_bound`, which turns L, the steps to go and gamma into an upper bound on the return
  given ``step`` (the largest reward of a transition that does not enter the goal) and ``goal``
  (the largest reward of one that does).

Every distance is an object of one small protocol (:class:`Heuristic`: ``steps(rows)``), built
by the caller and passed to the search.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.conditions import mask
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.task import GroundTask
from strips_apprentice.planning.backup import sorted_unique


class Heuristic(Protocol):
    """A distance to the goal of a batch of state rows (one row of words per state)."""

    def steps(self, rows: np.ndarray) -> np.ndarray:
        """A lower bound on the transitions needed to enter the goal, per row (inf: it cannot
        be entered; 0 in the goal); a *guide* (:class:`GoalCount`) may overestimate it."""
        ...


class Blind:
    """L = 1 outside the goal, 0 in it (mdp-lib's zero heuristic: no distance information)."""

    def __init__(self, is_goal: Callable[[np.ndarray], np.ndarray]) -> None:
        self._is_goal = is_goal

    def steps(self, rows: np.ndarray) -> np.ndarray:
        return np.where(self._is_goal(rows), 0.0, 1.0)


class Weighted:
    """Another distance times a constant ``weight`` (a guide's tuning, no bound)."""

    def __init__(self, distance: Heuristic, weight: float) -> None:
        self.distance, self.weight = distance, weight

    def steps(self, rows: np.ndarray) -> np.ndarray:
        return self.weight * self.distance.steps(rows)


class ExactDistance:
    """The exact distance to a terminal state of an explicit :class:`ArrayMDP` in its
    all-outcomes determinization (a backward breadth-first search, on first use); a state row
    is the state's id. Its terminal states are the "goal": nothing is paid after them."""

    def __init__(self, mdp: ArrayMDP) -> None:
        self.mdp = mdp
        self._distance: np.ndarray | None = None

    def steps(self, rows: np.ndarray) -> np.ndarray:
        if self._distance is None:
            self._distance = self._backward_distances()
        return self._distance[rows[:, 0].astype(np.int64)]

    def _backward_distances(self) -> np.ndarray:
        mdp = self.mdp
        dist = np.full(mdp.n_states, math.inf)
        dist[mdp.terminal] = 0
        entry_state = mdp.row_state[np.repeat(np.arange(mdp.n_rows), np.diff(mdp.row_ptr))]
        frontier = mdp.terminal.copy()
        level = 0
        while frontier.any():
            level += 1
            sources = sorted_unique(entry_state[frontier[mdp.next_state]])
            sources = sources[np.isinf(dist[sources])]
            dist[sources] = level
            frontier = np.zeros(mdp.n_states, dtype=bool)
            frontier[sources] = True
        return dist


@dataclass(frozen=True)
class RewardBounds:
    """``step``: the largest reward of a transition that does not enter the goal; ``goal``: the
    largest reward of one that does (after which nothing more is paid)."""

    step: float
    goal: float


def _geometric(k: np.ndarray, gamma: float) -> np.ndarray:
    """sum_{i<k} gamma^i, for k >= 0 (inf allowed)."""
    k = np.asarray(k, dtype=np.float64)
    if gamma == 1:
        return k
    return (1 - np.power(gamma, k)) / (1 - gamma)


def value_bound(steps: np.ndarray, togo: np.ndarray | float, gamma: float,
                bounds: RewardBounds, penalty: float | None = None) -> np.ndarray:
    """An upper bound on the optimal return of states at least ``steps`` transitions from the
    goal (0 for goal states, inf for unreachable) with ``togo`` steps left (inf allowed).

    A trajectory entering the goal on transition k (0-based, k >= L - 1) earns at most
    ``step * S(k) + gamma^k * goal`` with S(k) = sum_{i<k} gamma^i, and one that never enters it
    at most ``step * S(togo)``. With ``step <= 0`` the first is non-increasing in k when gamma = 1,
    ``goal >= 0`` or ``step <= (1 - gamma) goal``, so its maximum is at k = L - 1; otherwise
    ``step * S(L - 1)`` bounds both. With ``step > 0`` the bound is ``step * S(togo) + max(goal,
    0)``, infinite for an undiscounted infinite horizon (an error: no admissible bound).
    ``penalty`` (SSP with a dead-end penalty D) raises every bound to at least -D.
    """
    steps = np.asarray(steps, dtype=np.float64)
    togo = np.broadcast_to(np.asarray(togo, dtype=np.float64), steps.shape)
    rho, rho_goal = bounds.step, bounds.goal
    never = rho * _geometric(togo, gamma) if rho else np.zeros(steps.shape)
    if rho > 0:
        if gamma == 1 and np.isinf(togo).any():
            raise PlanningError("no admissible heuristic: a positive reward before the goal "
                                "with gamma = 1 and an infinite horizon (use --planner vi)")
        out = never + max(rho_goal, 0.0)
    else:
        finite = np.where(np.isfinite(steps), steps, 1.0)
        before = rho * _geometric(np.maximum(finite - 1, 0), gamma) if rho else 0.0
        if gamma == 1 or rho_goal >= 0 or rho <= (1 - gamma) * rho_goal:
            enter = before + np.power(gamma, np.maximum(finite - 1, 0)) * rho_goal
            reach = np.maximum(enter, never)
        else:
            reach = np.broadcast_to(before, steps.shape)
        out = np.where(np.isfinite(steps) & (steps <= togo), reach, never)
    out = np.where(steps == 0, 0.0, out)
    if penalty is not None:
        out = np.maximum(out, -penalty)
    return np.asarray(out, dtype=np.float64)


# ---------------------------------------------------------------------- distances
_BLOCK_CELLS = 1 << 21
"""States x actions x words per h_max block (bounds its temporary arrays to 16 MiB)."""


class HMax:
    """h_max with unit costs in the all-outcomes determinization under the delete relaxation.

    Layer by layer for a whole batch of states, on the state rows' own 64-bit words: an action
    becomes applicable once its positive precondition atoms are all reached, then adds every
    atom any of its outcomes adds. ``steps`` is the first layer in which every positive goal
    atom is reached. Bit operations, not matrix products: a float product would go through
    BLAS, whose threads slow small products down by up to 50x on a loaded machine.
    """

    def __init__(self, task: GroundTask) -> None:
        n_words = task.n_words
        live = [a for a in task.actions if a.precondition is not False]
        # derived atoms (recursive axioms) no action adds: relaxed to free, which keeps h admissible
        derived = frozenset() if task.axioms is None else task.axioms.bits
        self._pre = np.array([mask(set() if isinstance(a.precondition, bool)
                                   else a.precondition.pos_bits - derived, n_words) for a in live],
                             dtype=np.uint64).reshape(len(live), n_words)
        self._add = np.array([mask(set().union(*(c.add_bits for c in a.changes())), n_words)
                              for a in live], dtype=np.uint64).reshape(len(live), n_words)
        goal = task.goal
        self._unreachable = goal is False
        self._goal = mask(set() if isinstance(goal, bool) else goal.pos_bits - derived, n_words)
        self._is_goal = task.is_goal
        # the preconditions, adds and goal split by word, one contiguous array per word
        self._by_word = ([np.ascontiguousarray(self._pre[:, k]) for k in range(n_words)],
                         [np.ascontiguousarray(self._add[:, k]) for k in range(n_words)],
                         [np.uint64(self._goal[k]) for k in range(n_words)])

    def steps(self, rows: np.ndarray) -> np.ndarray:
        out = np.full(len(rows), math.inf)
        goal = self._is_goal(rows)
        out[goal] = 0.0
        if self._unreachable:
            return out
        todo = np.flatnonzero(~goal)
        block = max(1, _BLOCK_CELLS // max(self._pre.size, 1))
        for start in range(0, len(todo), block):
            active = todo[start:start + block]
            out[active] = self._layers(rows[active])
        return out

    def _layers(self, reached: np.ndarray) -> np.ndarray:
        """The h_max layers of the rows, one (states x actions) pass per word and layer.

        An action once applicable in a state stays so (the relaxed reached set only grows),
        and its adds are in that state's reached set from the next layer on: so an action
        applicable in every state still under way leaves the arrays (on IPPC-2008 triangle
        tireworld p04's batches, 7x less work; a single state keeps only the actions not yet
        applicable)."""
        pre, add, goal = self._by_word
        n_words = len(goal)
        out = np.full(len(reached), math.inf)
        if not n_words:  # no atoms: the goal (empty) is reached in the first layer
            out[:] = 1.0
            return out
        active = np.arange(len(reached))
        words = [reached[:, k] for k in range(n_words)]
        layer = 0
        while True:
            layer += 1
            applicable = (words[0][:, None] & pre[0]) == pre[0]
            for k in range(1, n_words):
                applicable &= (words[k][:, None] & pre[k]) == pre[k]
            grown = [words[k] | np.bitwise_or.reduce(
                np.where(applicable, add[k], np.uint64(0)), axis=1) for k in range(n_words)]
            done = (grown[0] & goal[0]) == goal[0]
            moving = grown[0] != words[0]
            for k in range(1, n_words):
                done &= (grown[k] & goal[k]) == goal[k]
                moving |= grown[k] != words[k]
            out[active[done]] = layer
            moving &= ~done
            if not moving.any():
                return out
            pending = ~applicable[moving].all(axis=0)
            if not pending.all():
                pre, add = [w[pending] for w in pre], [w[pending] for w in add]
            active, words = active[moving], [w[moving] for w in grown]


class GoalCount:
    """The number of positive goal atoms a state lacks, at least 1 outside the goal (0 in it).
    A *guide*, not a bound: one action can add several goal atoms, so it may overestimate the
    steps to the goal. Used only where admissibility is not needed (the policy search of
    :func:`~strips_apprentice.planning.search.maxprob.maxprob_search`, whose guarantee comes from
    evaluating the policy it finds)."""

    def __init__(self, task: GroundTask) -> None:
        goal = task.goal
        self._goal = mask(set() if isinstance(goal, bool) else goal.pos_bits, task.n_words)
        self._is_goal = task.is_goal

    def steps(self, rows: np.ndarray) -> np.ndarray:
        missing = np.unpackbits(np.ascontiguousarray(self._goal & ~rows).view(np.uint8),
                                axis=1).sum(axis=1)
        return np.where(self._is_goal(rows), 0.0, np.maximum(missing, 1).astype(np.float64))
