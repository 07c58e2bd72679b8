"""A lazy successor function over a :class:`GroundTask`, for heuristic search from s0 and for the
breadth-first reachability.

State rows in, per applicable action the outcome distribution out, with the same semantics as
:func:`~strips_apprentice.grounding.reachability.reachable_mdp` (goal states absorbing and not
expanded; a dead end self-looping on :data:`STUCK` at the step reward when the domain charges one;
transition rewards = reward effects + step reward + goal reward on entering the goal) but without
enumerating the reachable space: only the rows asked for are expanded.

Outcomes are computed by :meth:`GroundAction.successors` (the one call that gives an action's
outcome distribution), or, for actions with unconditional outcomes and a plain conjunctive
precondition, for all of them at once (:class:`_PlainActions`). Applicability goes through an
index of the actions by one key atom each (:class:`_KeyedActions`): a row is tested only against
the actions filed under the atoms true in it, by the preconditions' necessary literals (exact for
conjunctions, the STRIPS case; the others then by :meth:`GroundAction.applicable`).
"""

from __future__ import annotations

import functools
import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from strips_apprentice.grounding.conditions import GroundCondition
from strips_apprentice.grounding.task import MAX_OUTCOMES, GroundAction, GroundTask

_FILTER_CELLS = 1 << 21
"""Cells (rows x key atoms, or pairs x words) per block of the applicability test: bounds its
temporary arrays to a few tens of MiB."""

_PLAIN_BYTES = 64 << 20
"""Largest table of plain actions' outcomes (:class:`_PlainActions`) built; past it every action
goes through :meth:`GroundAction.successors`."""

_CALL_ROWS = 2000
"""The fixed cost of testing one action on a batch (a few numpy calls), in rows' worth of work:
the unit of :meth:`_KeyedActions.cost`."""

_SAMPLE_ROWS = 256
"""Rows whose candidate actions are counted to estimate a batch's."""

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
        pres = [task.actions[i].precondition for i in live]
        # a constant True precondition or a plain conjunction: the necessary literals decide it
        self._exact = np.array([isinstance(p, bool) or p.is_conjunction for p in pres],
                               dtype=bool)
        self._keyed = _KeyedActions(self._live, pres, self.n_words)
        self._plain_table: _PlainActions | None = None
        self.outcome_bound = np.array([_outcome_bound(a) for a in task.actions], dtype=np.int64)
        """At most this many outcome entries per row of each action (for sizing before
        allocating)."""

    @property
    def _plain(self) -> _PlainActions:
        """Built on first use: only the search's :meth:`expand` reads it."""
        if self._plain_table is None:
            self._plain_table = _PlainActions(self.task, self._live, self._exact)
        return self._plain_table

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.task.is_goal(rows)

    def _pairs(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row index, position into the live actions) of every applicable pair, sorted by
        position then row."""
        r, j = self._keyed.pairs(rows)
        inexact = ~self._exact[j]
        if inexact.any():  # disjunctive preconditions: their necessary literals held
            ok = np.ones(len(r), dtype=bool)
            starts = np.flatnonzero(inexact & np.r_[True, j[1:] != j[:-1]])
            for start in starts:
                end = start + np.searchsorted(j[start:], j[start], side="right")
                action = self.task.actions[int(self._live[j[start]])]
                ok[start:end] = action.applicable(rows[r[start:end]])
            r, j = r[ok], j[ok]
        return r, j

    def applicable(self, rows: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """(action id, indices of the rows where it applies) for every action applicable in
        some row, by action id.

        Through the key-atom index, or action by action on 1-d word columns where that is
        cheaper: few ground actions against a large batch (blocks world's breadth-first layers),
        which the estimate of :meth:`_KeyedActions.cost` decides."""
        if self._keyed.cost(rows) > len(self._live) * max(len(rows), _CALL_ROWS):
            out = []
            for action_id in self._live.tolist():
                idx = np.flatnonzero(self.task.actions[action_id].applicable(rows))
                if len(idx):
                    out.append((action_id, idx))
            return out
        return self._by_action(*self._pairs(rows))

    def _by_action(self, r: np.ndarray, j: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """Pairs sorted by position (:meth:`_pairs`) as (action id, its rows), by action id."""
        if not len(j):
            return []
        cuts = np.flatnonzero(j[1:] != j[:-1]) + 1
        return [(int(self._live[j[c]]), idx)
                for c, idx in zip(np.r_[0, cuts].tolist(), np.split(r, cuts), strict=True)]

    @functools.cached_property
    def _one_by_one(self) -> _OneByOne | None:
        """Built on first use, where every live action is plain and decided by its necessary
        literals and no axiom derives atoms; else None."""
        simple = (self.task.axioms is None and bool(self._exact.all())
                  and bool((self._plain.column_of >= 0).all()))
        return _OneByOne(self) if simple else None

    def expand(self, rows: np.ndarray) -> Expansion:
        """The outcome distribution of every applicable action in every row of ``rows``
        (none of which should be a goal state: goal states are absorbing)."""
        rows = np.ascontiguousarray(rows, dtype=np.uint64).reshape(-1, self.n_words)
        if len(rows) <= FEW_ROWS and (few := self._one_by_one) is not None:
            return few.expand(rows)
        task = self.task
        srcs, acts, counts, nexts, probs, rewards = [], [], [], [], [], []
        r, j = self._pairs(rows)
        plain = self._plain
        if len(plain.action):  # all plain actions in one vectorised step
            k = plain.column_of[j]
            is_plain = k >= 0
            idx, k = r[is_plain], k[is_plain]
            if len(idx):
                order = np.lexsort((k, idx))  # by state, then action (plain ids ascend with k)
                idx, k = idx[order], k[order]
                nxt = (rows[idx][:, None, :] & plain.keep[k]) | plain.add[k]
                if task.axioms is not None:  # the derived atoms of each outcome recomputed
                    nxt = task.axioms.close(nxt.reshape(-1, self.n_words)).reshape(nxt.shape)
                prob = plain.probability[k]
                keep = prob > 0
                srcs.append(idx)
                acts.append(plain.action[k])
                counts.append(keep.sum(axis=1))
                nexts.append(nxt[keep])
                probs.append(prob[keep])
                rewards.append(plain.reward[k][keep])
            r, j = r[~is_plain], j[~is_plain]
        for action_id, idx in self._by_action(r, j):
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
        if len(srcs) == 1:  # one chunk is already sorted by state, then action
            row_state, row_action = srcs[0], acts[0]
            row_ptr = np.concatenate(([0], np.cumsum(counts[0]))).astype(np.int64)
            next_rows, probability, reward = nexts[0], probs[0], rewards[0] + task.step_reward
        else:
            row_state = np.concatenate(srcs)
            row_action = np.concatenate(acts)
            count = np.concatenate(counts)
            order = np.lexsort((row_action, row_state))
            old_ptr = np.concatenate(([0], np.cumsum(count)))
            new_count = count[order]
            row_ptr = np.concatenate(([0], np.cumsum(new_count))).astype(np.int64)
            gather = (np.repeat(old_ptr[:-1][order] - row_ptr[:-1], new_count)
                      + np.arange(row_ptr[-1]))
            row_state, row_action = row_state[order], row_action[order]
            next_rows = np.concatenate(nexts)[gather]
            probability = np.concatenate(probs)[gather]
            reward = np.concatenate(rewards)[gather] + task.step_reward
        if task.goal_reward:
            reward += task.goal_reward * task.is_goal(next_rows)
        return Expansion(row_state, row_action, row_ptr, next_rows, probability, reward)


class _KeyedActions:
    """Which live actions may apply in which rows, found through one key atom per action.

    Each action whose precondition needs some fluent atom true is filed under one such atom, the
    one the fewest actions need (gridworld's moves under their ``(at ?from)``); actions that need
    none are candidates in every row. A row is tested only against the actions filed under the
    key atoms true in it, by the necessary literals of their preconditions, so the work per row
    follows the actions that may apply there, not all ground actions (25,600 ground moves on an
    80 x 80 grid, 4 of them possible in a state).
    """

    def __init__(self, live: np.ndarray, pres: list[GroundCondition | bool],
                 n_words: int) -> None:
        pos_bits = [frozenset() if isinstance(p, bool) else p.pos_bits for p in pres]
        uses = Counter(b for bits in pos_bits for b in bits)
        keys = np.array([min(bits, key=lambda b: (uses[b], b)) if bits else -1
                         for bits in pos_bits], dtype=np.int64)
        self.everywhere = np.flatnonzero(keys < 0)
        keyed = np.flatnonzero(keys >= 0)
        self.by_key = keyed[np.argsort(keys[keyed], kind="stable")]  # positions into live
        self.key_bits, self.key_start, self.key_count = np.unique(
            keys[self.by_key], return_index=True, return_counts=True)
        self.key_word = self.key_bits // 64
        self.key_shift = (self.key_bits % 64).astype(np.uint64)
        shape = (len(live), n_words)
        zero = np.zeros(n_words, dtype=np.uint64)
        self.pos = np.array([zero if isinstance(p, bool) else p.pos for p in pres],
                            dtype=np.uint64).reshape(shape)
        self.neg = np.array([zero if isinstance(p, bool) else p.neg for p in pres],
                            dtype=np.uint64).reshape(shape)
        self.n_words = n_words

    def _candidates_per_row(self, rows: np.ndarray) -> float:
        true = ((rows[:, self.key_word] >> self.key_shift) & np.uint64(1)).astype(bool)
        return float((true @ self.key_count).mean()) + len(self.everywhere) if len(rows) else 0.0

    def cost(self, rows: np.ndarray) -> float:
        """Estimated work of :meth:`pairs` on ``rows``, in the unit of testing one action on one
        row word by word: a scan of the key atoms per row, and a test and a sort per candidate
        pair (counted on the first rows)."""
        n = len(rows)
        per_row = self._candidates_per_row(rows[:_SAMPLE_ROWS])
        return n * len(self.key_bits) + n * per_row * (self.n_words + 4)

    def pairs(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row index, position into live) of every pair whose necessary literals hold, sorted
        by position then row."""
        n = len(rows)
        found_r, found_j = [], []
        block = max(1, _FILTER_CELLS // max(len(self.key_bits), 1))
        for start in range(0, n, block):
            part = rows[start:start + block]
            true = ((part[:, self.key_word] >> self.key_shift) & np.uint64(1)).astype(bool)
            r, k = np.nonzero(true)
            counts = self.key_count[k]
            ends = np.cumsum(counts)
            offsets = np.repeat(self.key_start[k] - ends + counts, counts) + np.arange(
                int(ends[-1]) if len(ends) else 0)
            r, j = np.repeat(r + start, counts), self.by_key[offsets]
            if len(self.everywhere):
                r = np.concatenate((r, np.repeat(np.arange(start, start + len(part)),
                                                 len(self.everywhere))))
                j = np.concatenate((j, np.tile(self.everywhere, len(part))))
            ok = self._hold(rows, r, j)
            found_r.append(r[ok])
            found_j.append(j[ok])
        r = np.concatenate(found_r) if found_r else np.zeros(0, dtype=np.int64)
        j = np.concatenate(found_j) if found_j else np.zeros(0, dtype=np.int64)
        if len(self.everywhere):
            order = np.lexsort((r, j))
        else:  # r ascends already: a stable sort by j keeps it ascending within each action
            order = np.argsort(j.astype(np.min_scalar_type(max(len(self.pos), 1))),
                               kind="stable")
        return r[order], j[order]

    def _hold(self, rows: np.ndarray, r: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Whether the necessary literals of action ``j[i]`` hold in row ``r[i]``, word by word
        on 1-d columns."""
        ok = np.ones(len(r), dtype=bool)
        for w in range(self.n_words):
            state = rows[r, w]
            pos, neg = self.pos[j, w], self.neg[j, w]
            ok &= (state & pos) == pos
            ok &= (state & neg) == 0
        return ok


class _PlainActions:
    """The live actions decided by their necessary literals whose outcomes are unconditional, as
    padded tables (probability 0 pads): their successors in a batch of states are one array
    expression, ``(row & keep) | add``, instead of one :meth:`GroundAction.successors` call per
    action (the search's small batches are dominated by those calls). Empty where the tables
    would pass :data:`_PLAIN_BYTES`."""

    def __init__(self, task: GroundTask, live: np.ndarray, exact: np.ndarray) -> None:
        chosen = [j for j, i in enumerate(live.tolist()) if exact[j] and _plain(task.actions[i])]
        outcomes = [task.actions[int(live[j])].outcomes or () for j in chosen]
        k = max((len(o) for o in outcomes), default=0)
        if 16 * len(chosen) * k * task.n_words > _PLAIN_BYTES:
            chosen, outcomes, k = [], [], 0
        self.column_of = np.full(len(live), -1, dtype=np.int64)
        self.column_of[chosen] = np.arange(len(chosen))
        self.action = live[np.asarray(chosen, dtype=np.int64)].astype(np.int32)
        shape = (len(chosen), k, task.n_words)
        self.keep = np.full(shape, np.iinfo(np.uint64).max, dtype=np.uint64)
        self.add = np.zeros(shape, dtype=np.uint64)
        self.probability = np.zeros((len(chosen), k))
        self.reward = np.zeros((len(chosen), k))
        for a, action_outcomes in enumerate(outcomes):
            for o, outcome in enumerate(action_outcomes):
                change = outcome.unconditional
                self.keep[a, o] = ~change.delete
                self.add[a, o] = change.add
                self.probability[a, o] = outcome.probability
                self.reward[a, o] = change.reward


FEW_ROWS = 8
"""Rows up to which :meth:`Successors.expand` goes one row at a time in Python
(:class:`_OneByOne`), where it may: 25 us for one row of IPPC-2006 blocksworld p01 and 57 for
three, against 107 and 131 us for the numpy path (triangle tireworld p03: 26 and 35 against 58
and 63); LRTDP expands a few rows at a time."""


class _OneByOne:
    """:meth:`Successors.expand` of a few rows in Python, for tasks whose live actions are all
    plain (:class:`_PlainActions`) and decided by their necessary literals: a row as one
    Python int (its words side by side), the actions filed under its true key atoms
    (:class:`_KeyedActions`) tested on it, then their outcomes from the plain tables. The same
    rows, entries and numbers as the numpy path (rows by state then action; the rewards summed
    by the same numpy expressions)."""

    def __init__(self, successors: Successors) -> None:
        keyed, plain = successors._keyed, successors._plain
        self.successors = successors
        self.n_words = successors.n_words
        by_key = keyed.by_key.tolist()
        self.by_bit: dict[int, list[int]] = {
            bit: by_key[start:start + count] for bit, start, count in zip(
                keyed.key_bits.tolist(), keyed.key_start.tolist(), keyed.key_count.tolist(),
                strict=True)}
        self.everywhere = keyed.everywhere.tolist()
        self.pos = [_joined(p) for p in keyed.pos.tolist()]
        self.neg = [_joined(n) for n in keyed.neg.tolist()]
        live = successors._live.tolist()
        self.action = live
        self.outcomes: list[list[tuple[int, int, float, float]]] = []
        keep, add = plain.keep.tolist(), plain.add.tolist()
        probability, reward = plain.probability.tolist(), plain.reward.tolist()
        for j in range(len(live)):
            k = int(plain.column_of[j])
            self.outcomes.append([(_joined(keep[k][o]), _joined(add[k][o]), p, reward[k][o])
                                  for o, p in enumerate(probability[k]) if p > 0])

    def expand(self, rows: np.ndarray) -> Expansion:
        successors = self.successors
        task = successors.task
        by_bit, everywhere, pos, neg = self.by_bit, self.everywhere, self.pos, self.neg
        row_state: list[int] = []
        row_action: list[int] = []
        row_ptr = [0]
        next_rows: list[int] = []
        probability: list[float] = []
        reward: list[float] = []
        for i, words in enumerate(rows.tolist()):
            x = _joined(words)
            candidates = list(everywhere)
            rest = x
            while rest:
                low = rest & -rest
                found = by_bit.get(low.bit_length() - 1)
                if found is not None:
                    candidates.extend(found)
                rest ^= low
            candidates.sort()
            before = len(row_action)
            for j in candidates:
                p = pos[j]
                if x & p == p and not x & neg[j]:
                    for keep, add, q, r in self.outcomes[j]:
                        next_rows.append((x & keep) | add)
                        probability.append(q)
                        reward.append(r)
                    row_state.append(i)
                    row_action.append(self.action[j])
                    row_ptr.append(len(next_rows))
            if len(row_action) == before and task.step_reward:  # a dead end's charged self-loop
                next_rows.append(x)
                probability.append(1.0)
                reward.append(0.0)
                row_state.append(i)
                row_action.append(successors.stuck)
                row_ptr.append(len(next_rows))
        n = self.n_words
        nxt = np.array([[(v >> (64 * w)) & _WORD for w in range(n)] for v in next_rows],
                       dtype=np.uint64).reshape(-1, n)
        rewards = np.array(reward, dtype=np.float64) + task.step_reward
        if task.goal_reward:
            rewards += task.goal_reward * task.is_goal(nxt)
        return Expansion(np.array(row_state, dtype=np.int64),
                         np.array(row_action, dtype=np.int32),
                         np.array(row_ptr, dtype=np.int64), nxt,
                         np.array(probability, dtype=np.float64), rewards)


_WORD = (1 << 64) - 1


def _joined(words: list[int]) -> int:
    """A row's words as one int, word w at bits 64 w and up (bit b of the row is bit b)."""
    out = 0
    for w, word in enumerate(words):
        out |= word << (64 * w)
    return out


def _plain(action: GroundAction) -> bool:
    return action.outcomes is not None and not any(o.is_conditional for o in action.outcomes)


def _outcome_bound(action: GroundAction) -> int:
    if action.outcomes is not None:
        return max(len(action.outcomes), 1)
    return min(math.prod(max(len(p.outcomes), 1) for p in action.parts), MAX_OUTCOMES)
