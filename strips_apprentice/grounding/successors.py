"""A lazy successor function over a :class:`GroundTask`, for heuristic search from s0.

State rows in, per applicable action the outcome distribution out, with the same semantics as
:func:`~strips_apprentice.grounding.reachability.reachable_mdp` (goal states absorbing and not
expanded; a dead end self-looping on :data:`STUCK` at the step reward when the domain charges one;
transition rewards = reward effects + step reward + goal reward on entering the goal) but without
enumerating the reachable space: only the rows asked for are expanded.

Outcomes are computed by :meth:`GroundAction.successors` (the one call that gives an action's
outcome distribution); applicability, for a small batch, by a vectorised pre-filter on the
preconditions' necessary literals (exact for conjunctions, the STRIPS case; the others then by
:meth:`GroundAction.applicable`), and for a large one by :meth:`GroundAction.applicable`, action
by action on 1-d word columns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from strips_apprentice.grounding.conditions import GroundCondition
from strips_apprentice.grounding.task import MAX_OUTCOMES, GroundAction, GroundTask

_FILTER_CELLS = 1 << 21
"""States x actions per pre-filter block (bounds its temporary arrays to a few MiB)."""

_FILTER_MAX_ROWS = 512
"""Batches up to this many rows use the pre-filter (one pass for all actions: the search's small
batches); larger ones test action by action on 1-d columns (ten times faster at 65,536 rows)."""

STUCK = "(no applicable action)"
"""The pseudo-action of a dead end that keeps paying the step reward (a self-loop)."""


@dataclass(frozen=True, eq=False)
class Expansion:
    """Outcome distributions of the applicable actions in a batch of states, CSR-like.

    ``row_state[k]`` is the index (into the rows expanded) of row ``k``'s state, rows sorted by
    state then action id; ``row_ptr`` gives each row's entries; ``next_rows`` ``(E, W)``,
    ``probability`` and ``reward`` (the full transition reward) one value per entry. Entries of
    probability 0 are dropped; a state without rows is a terminal dead end.
    """

    row_state: np.ndarray
    row_action: np.ndarray
    row_ptr: np.ndarray
    next_rows: np.ndarray
    probability: np.ndarray
    reward: np.ndarray

    @property
    def n_rows(self) -> int:
        return len(self.row_action)


def _necessary_literals(pre: GroundCondition | bool, n_words: int) -> tuple[np.ndarray, ...]:
    if isinstance(pre, bool):
        zero = np.zeros(n_words, dtype=np.uint64)
        return zero, zero
    return pre.pos, pre.neg


class Successors:
    """The successor function of a ground task (see the module docstring).

    ``action_names`` has one more name than the task has actions: :data:`STUCK`, the id
    ``len(task.actions)``, used only where the domain charges a step reward.
    """

    def __init__(self, task: GroundTask) -> None:
        self.task = task
        self.n_words = task.n_words
        self.initial_state = task.initial_state
        self.action_names = (*(a.name for a in task.actions), STUCK)
        self.stuck = len(task.actions)
        live = [i for i, a in enumerate(task.actions) if a.precondition is not False]
        self._live = np.asarray(live, dtype=np.int64)
        masks = [_necessary_literals(task.actions[i].precondition, self.n_words) for i in live]
        shape = (len(live), self.n_words)
        self._pos = np.array([m[0] for m in masks], dtype=np.uint64).reshape(shape)
        self._neg = np.array([m[1] for m in masks], dtype=np.uint64).reshape(shape)
        # a constant True precondition or a plain conjunction: the pre-filter is exact
        self._exact = np.array([_exact(task.actions[i].precondition) for i in live], dtype=bool)
        self.outcome_bound = np.array([_outcome_bound(a) for a in task.actions], dtype=np.int64)
        """At most this many outcome entries per row of each action (for sizing before
        allocating)."""

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.task.is_goal(rows)

    def _candidates(self, rows: np.ndarray) -> np.ndarray:
        """(n, live actions) bool: the necessary literals of each precondition hold."""
        n, n_live = len(rows), len(self._live)
        out = np.empty((n, n_live), dtype=bool)
        block = max(1, _FILTER_CELLS // max(n_live, 1))
        for start in range(0, n, block):
            part = rows[start:start + block]
            ok = np.ones((len(part), n_live), dtype=bool)
            for w in range(self.n_words):
                column = part[:, w:w + 1]
                pos, neg = self._pos[:, w], self._neg[:, w]
                ok &= (column & pos) == pos
                ok &= (column & neg) == 0
            out[start:start + block] = ok
        return out

    def applicable(self, rows: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """(action id, indices of the rows where it applies) for every action applicable in
        some row, by action id."""
        out = []
        if len(rows) <= _FILTER_MAX_ROWS:
            candidates = self._candidates(rows)
            for j in np.flatnonzero(candidates.any(axis=0)):
                action_id = int(self._live[j])
                idx = np.flatnonzero(candidates[:, j])
                if not self._exact[j]:
                    idx = idx[self.task.actions[action_id].applicable(rows[idx])]
                    if not len(idx):
                        continue
                out.append((action_id, idx))
            return out
        for action_id in self._live:
            idx = np.flatnonzero(self.task.actions[action_id].applicable(rows))
            if len(idx):
                out.append((int(action_id), idx))
        return out

    def expand(self, rows: np.ndarray) -> Expansion:
        """The outcome distribution of every applicable action in every row of ``rows``
        (none of which should be a goal state: goal states are absorbing)."""
        rows = np.ascontiguousarray(rows, dtype=np.uint64).reshape(-1, self.n_words)
        task = self.task
        srcs, acts, counts, nexts, probs, rewards = [], [], [], [], [], []
        for action_id, idx in self.applicable(rows):
            nxt, prob, rew = task.actions[action_id].successors(rows[idx])
            keep = prob > 0
            srcs.append(idx)
            acts.append(np.full(len(idx), action_id, dtype=np.int32))
            counts.append(keep.sum(axis=1))
            nexts.append(nxt[keep])
            probs.append(prob[keep])
            rewards.append(rew[keep])
        if task.step_reward:
            has_rows = np.zeros(len(rows), dtype=bool)
            for idx in srcs:
                has_rows[idx] = True
            dead = np.flatnonzero(~has_rows)
            if len(dead):  # every attempt is charged and changes nothing: a self-loop
                srcs.append(dead)
                acts.append(np.full(len(dead), self.stuck, dtype=np.int32))
                counts.append(np.ones(len(dead), dtype=np.int64))
                nexts.append(rows[dead])
                probs.append(np.ones(len(dead)))
                rewards.append(np.zeros(len(dead)))
        if not srcs:
            return Expansion(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int32),
                             np.zeros(1, dtype=np.int64),
                             np.zeros((0, self.n_words), dtype=np.uint64), np.zeros(0),
                             np.zeros(0))
        row_state = np.concatenate(srcs)
        row_action = np.concatenate(acts)
        count = np.concatenate(counts)
        order = np.lexsort((row_action, row_state))
        old_ptr = np.concatenate(([0], np.cumsum(count)))
        new_count = count[order]
        row_ptr = np.concatenate(([0], np.cumsum(new_count))).astype(np.int64)
        gather = (np.repeat(old_ptr[:-1][order] - row_ptr[:-1], new_count)
                  + np.arange(row_ptr[-1]))
        next_rows = np.concatenate(nexts)[gather]
        reward = np.concatenate(rewards)[gather] + task.step_reward
        if task.goal_reward:
            reward += task.goal_reward * task.is_goal(next_rows)
        return Expansion(row_state[order], row_action[order], row_ptr, next_rows,
                         np.concatenate(probs)[gather], reward)


def _outcome_bound(action: GroundAction) -> int:
    if action.outcomes is not None:
        return max(len(action.outcomes), 1)
    return min(math.prod(max(len(p.outcomes), 1) for p in action.parts), MAX_OUTCOMES)


def _exact(precondition: GroundCondition | bool) -> bool:
    """A constant precondition or a plain conjunction: the pre-filter decides it exactly."""
    return isinstance(precondition, bool) or precondition.is_conjunction
