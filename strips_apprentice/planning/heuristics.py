"""Admissible heuristics for heuristic search: upper bounds on V*, from a lower bound on the
number of steps to the goal and bounds on the rewards.

Rewards are maximised, so an admissible heuristic h has h(s) >= V*(s). Every heuristic here has
two parts:

- a *distance*: a lower bound L(s) on the number of transitions needed to enter the goal (inf
  where it cannot be entered); ``hmax`` takes h_max with unit costs in the all-outcomes
  determinization (every outcome of every ground action its own deterministic action) under the
  delete relaxation (negative and disjunctive preconditions dropped, conditional adds taken as
  unconditional: all optimistic, so L stays a lower bound); ``blind`` takes L = 1 for every
  non-goal state (mdp-lib's zero heuristic: no distance information);
- :func:`value_bound`, which turns L, the steps to go and gamma into an upper bound on the return
  given ``step`` (the largest reward of a transition that does not enter the goal) and ``goal``
  (the largest reward of one that does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.task import GroundTask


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
def _bits(rows: np.ndarray, n_atoms: int) -> np.ndarray:
    as_bytes = np.ascontiguousarray(rows, dtype="<u8").view(np.uint8)
    return np.unpackbits(as_bytes, axis=1, bitorder="little")[:, :n_atoms].astype(bool)


class HMax:
    """h_max with unit costs in the all-outcomes determinization under the delete relaxation.

    Layer by layer for a whole batch of states: an action becomes applicable once its positive
    precondition atoms are all reached, then adds every atom any of its outcomes adds (two
    matrix products per layer). ``steps`` is the first layer in which every positive goal atom
    is reached.
    """

    def __init__(self, task: GroundTask) -> None:
        self.n_atoms = len(task.atoms)
        live = [a for a in task.actions if a.precondition is not False]
        pre = np.zeros((len(live), self.n_atoms), dtype=np.float32)
        add = np.zeros((len(live), self.n_atoms), dtype=np.float32)
        for i, action in enumerate(live):
            if not isinstance(action.precondition, bool):
                pre[i, list(action.precondition.pos_bits)] = 1
            for change in action.changes():
                add[i, list(change.add_bits)] = 1
        self._pre_t = np.ascontiguousarray(pre.T)
        self._need = pre.sum(axis=1) - 0.5
        self._add = add
        goal = task.goal
        self._unreachable = goal is False
        goal_atoms = sorted(goal.pos_bits) if not isinstance(goal, bool) else []
        self._goal = np.zeros(self.n_atoms, dtype=np.float32)
        self._goal[goal_atoms] = 1
        self._goal_need = len(goal_atoms) - 0.5
        self._is_goal = task.is_goal

    def steps(self, rows: np.ndarray) -> np.ndarray:
        n = len(rows)
        out = np.full(n, math.inf)
        goal = self._is_goal(rows)
        out[goal] = 0.0
        if self._unreachable:
            return out
        active = np.flatnonzero(~goal)
        reached = _bits(rows[active], self.n_atoms).astype(np.float32)
        count = reached.sum(axis=1)
        layer = 0
        while len(active):
            layer += 1
            applicable = ((reached @ self._pre_t) >= self._need).astype(np.float32)
            reached = np.minimum(reached + applicable @ self._add, 1.0)
            done = (reached @ self._goal) >= self._goal_need
            grown = reached.sum(axis=1)
            moving = ~done & (grown > count)
            if done.any():
                out[active[done]] = layer
            if not moving.all():
                active, reached, grown = active[moving], reached[moving], grown[moving]
            count = grown
        return out
