"""The states reachable from the initial state, and the MDP over them (breadth first, in layers).

Every layer is expanded in chunks of its states, with array operations: for each ground action,
the chunk's rows where its precondition holds, then each outcome applied to all of them at once.
New states are found in a :class:`StateIndex`, an open-addressing hash table over the state rows.
Goal states are absorbing and not expanded. A dead end (no applicable action) is terminal, or,
when the domain charges a step reward, keeps paying it through a self-loop of the pseudo-action
``(no applicable action)``.

Limits. A chunk is sized so that its successor arrays stay near :data:`CHUNK_BYTES`, counted from
the applicable actions before they are allocated; ``max_states`` is checked after every chunk
and a :class:`~strips_apprentice.grounding.budget.MemoryBudget` before every chunk and every
growth of the index (the bytes held, plus the chunk's, plus the assembly's), so a problem too
large stops with a :class:`GroundingError` naming the count reached, before memory runs out.

Layout. States get ids in the order they are found, so the frontier of every layer is a
contiguous range of ids and its chunks, taken in order, produce the MDP's rows already sorted by
(state, action): each chunk's rows and entries are stored in their final dtypes and order, and
the :class:`ArrayMDP` is their concatenation, field by field (each chunk's copy freed as it is
copied).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from strips_apprentice.errors import GroundingError
from strips_apprentice.grounding.budget import MemoryBudget, release_freed_memory
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.successors import STUCK, Successors
from strips_apprentice.grounding.task import GroundTask

DEFAULT_MAX_STATES = 2_000_000

CHUNK_BYTES = 1 << 26
"""Bytes of successor arrays one chunk of a layer may allocate (64 MiB)."""

_TRIM_BYTES = 1 << 24
"""Bytes of chunks freed between two :func:`release_freed_memory` calls of the assembly."""

_FIRST_CHUNK = 256
"""States in a layer's first chunk; later chunks are sized from the measured successors."""

__all__ = ["DEFAULT_MAX_STATES", "STUCK", "GroundMDP", "StateIndex", "reachable_mdp",
           "state_keys"]


def state_keys(rows: np.ndarray) -> np.ndarray:
    """One key per state row: the word itself, or the row's bytes (what :meth:`StateIndex.lookup`
    takes)."""
    rows = np.ascontiguousarray(rows, dtype=np.uint64)
    if rows.shape[1] == 1:
        return rows[:, 0].copy()
    return rows.view(np.dtype((np.void, rows.shape[1] * 8))).ravel()


_MIX = np.uint64(0x9E3779B97F4A7C15)
_FINAL = np.uint64(0xBF58476D1CE4E5B9)


def _hash(rows: np.ndarray) -> np.ndarray:
    """A 64-bit hash of each row (words folded with a multiply-xorshift; wrapping arithmetic)."""
    h = np.zeros(len(rows), dtype=np.uint64)
    for w in range(rows.shape[1]):
        h ^= rows[:, w]
        h *= _MIX
        h ^= h >> np.uint64(29)
    h *= _FINAL
    h ^= h >> np.uint64(32)
    return h


class StateIndex:
    """State rows -> ids (0, 1, ... in the order added): an open-addressing hash table with
    linear probing, at most half full, probed for a whole batch of rows at once. The rows live
    in one array grown by doubling (its unused tail is never touched, so it takes no memory)."""

    def __init__(self, n_words: int, capacity: int = 1024) -> None:
        self.n_words = n_words
        self.count = 0
        self._rows = np.zeros((capacity, n_words), dtype=np.uint64)
        self._table = np.full(_table_size(capacity), -1, dtype=np.int32)

    @classmethod
    def of_rows(cls, rows: np.ndarray) -> StateIndex:
        """An index whose ids are the rows' positions (rows must be distinct)."""
        rows = np.ascontiguousarray(rows, dtype=np.uint64)
        index = cls(rows.shape[1], max(len(rows), 1))
        index._rows[:len(rows)] = rows
        index.count = len(rows)
        index._insert(np.arange(len(rows), dtype=np.int64))
        return index

    @property
    def rows(self) -> np.ndarray:
        """The known state rows, by id (a view)."""
        return self._rows[:self.count]

    @property
    def nbytes(self) -> int:
        return self.count * self.n_words * 8 + self._table.nbytes

    def growth_bytes(self, extra: int) -> int:
        """Bytes :meth:`add` would allocate to make room for ``extra`` more rows."""
        need = self.count + extra
        grow = 0
        if need > len(self._rows):
            grow += 2 * self.count * self.n_words * 8  # the new rows array, filled to count
        if _table_size(need) > len(self._table):
            grow += _table_size(need) * 4
        return grow

    def _probe(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(id of each row or -1, the slot where its probe ended)."""
        mask = len(self._table) - 1
        slot = (_hash(rows) & np.uint64(mask)).astype(np.int64)
        ids = self._table[slot]  # the first probe, for every row at once
        unsettled = self._differs(ids, rows)
        pending = np.flatnonzero(unsettled & (ids >= 0))  # occupied by another row: go on
        ids[unsettled] = -1
        while len(pending):
            here = (slot[pending] + 1) & mask
            slot[pending] = here
            occupant = self._table[here]
            other = self._differs(occupant, rows[pending]) & (occupant >= 0)
            found = occupant >= 0
            found &= ~other
            ids[pending[found]] = occupant[found]
            pending = pending[other]
        return ids, slot

    def _differs(self, ids: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Where the known row ``ids`` (-1: none) is not ``rows``, word by word on columns."""
        known = self._rows[ids]  # -1 reads the last row: compared, then discarded by the caller
        out = known[:, 0] != rows[:, 0]
        for w in range(1, self.n_words):
            out |= known[:, w] != rows[:, w]
        out |= ids < 0
        return out

    def _insert(self, ids: np.ndarray) -> None:
        """Put the known rows ``ids`` (none in the table yet, all distinct) into the table."""
        mask = len(self._table) - 1
        slot = (_hash(self._rows[ids]) & np.uint64(mask)).astype(np.int64)
        pending = np.arange(len(ids))
        while len(pending):
            here = slot[pending]
            free = self._table[here] < 0
            # of several rows probing one free slot the first takes it; the others look again
            _, first = np.unique(here[free], return_index=True)
            winners = np.flatnonzero(free)[first]
            self._table[here[winners]] = ids[pending[winners]]
            taken = np.zeros(len(pending), dtype=bool)
            taken[winners] = True
            busy = ~free
            slot[pending[busy]] = (here[busy] + 1) & mask
            pending = pending[~taken]

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """Ids of the :func:`state_keys` ``keys``, -1 where unknown."""
        rows = np.ascontiguousarray(keys).view(np.uint64).reshape(-1, self.n_words)
        return self._probe(rows)[0]

    def add(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add the rows not yet known, in the order they first appear. Returns the ids of the
        added rows and the id of every row given."""
        rows = np.ascontiguousarray(rows, dtype=np.uint64).reshape(-1, self.n_words)
        ids, _ = self._probe(rows)
        unknown = np.flatnonzero(ids < 0)
        if not len(unknown):
            return np.zeros(0, dtype=np.int64), ids
        _, first, inverse = np.unique(state_keys(rows[unknown]), return_index=True,
                                      return_inverse=True)
        order = np.argsort(first, kind="stable")  # new ids in order of first appearance
        rank = np.empty(len(order), dtype=np.int64)
        rank[order] = np.arange(len(order))
        added = np.arange(self.count, self.count + len(order), dtype=np.int64)
        self._reserve(self.count + len(order))
        self._rows[added] = rows[unknown[first[order]]]
        self.count += len(order)
        if _table_size(self.count) > len(self._table):
            self._table = np.full(_table_size(self.count), -1, dtype=np.int32)
            self._insert(np.arange(self.count, dtype=np.int64))
        else:
            self._insert(added)
        ids[unknown] = added[rank[np.asarray(inverse).reshape(-1)]]
        return added, ids

    def _reserve(self, n: int) -> None:
        if n > len(self._rows):
            grown = np.empty((max(n, 2 * len(self._rows)), self.n_words), dtype=np.uint64)
            grown[:self.count] = self._rows[:self.count]
            self._rows = grown


def _table_size(n: int) -> int:
    """Slots for n rows: a power of two, at least twice n."""
    return 1 << max(4, (2 * max(n, 1) - 1).bit_length())


@dataclass(frozen=True, eq=False)
class GroundMDP:
    """A task's reachable MDP: ``states[i]`` is the state row of MDP state ``i`` (0 is s0)."""

    task: GroundTask
    mdp: ArrayMDP
    states: np.ndarray
    depth: int

    def describe(self, state: int) -> str:
        atoms = self.task.true_atoms(self.states[state])
        return " ".join(map(str, atoms)) or "(no fluent true)"


class _Pieces:
    """The MDP's rows and entries, chunk by chunk, in their final order and dtypes."""

    def __init__(self) -> None:
        self.state_rows: list[np.ndarray] = []  # rows per state, for every state in id order
        self.row_action: list[np.ndarray] = []
        self.row_size: list[np.ndarray] = []  # entries per row
        self.next_state: list[np.ndarray] = []
        self.probability: list[np.ndarray] = []
        self.reward: list[np.ndarray] = []
        self.nbytes = 0
        self.n_entries = 0
        self.stuck = False

    def append(self, state_rows: np.ndarray, chunk: tuple[np.ndarray, ...] | None) -> None:
        self.state_rows.append(state_rows)
        self.nbytes += state_rows.nbytes
        if chunk is None:
            return
        for store, array in zip((self.row_action, self.row_size, self.next_state,
                                 self.probability, self.reward), chunk, strict=True):
            store.append(array)
            self.nbytes += array.nbytes
        self.n_entries += len(chunk[2])

    def assembly_bytes(self) -> int:
        """Bytes the assembly adds at its peak: the largest final field (8 bytes an entry)."""
        return 8 * self.n_entries


def _concatenate(pieces: list[np.ndarray], dtype: type) -> np.ndarray:
    """One exactly-sized array of the pieces, each freed once copied."""
    out: np.ndarray = np.empty(sum(len(p) for p in pieces), dtype=dtype)
    at = freed = 0
    pieces.reverse()  # popped from the end, in order
    while pieces:
        piece = pieces.pop()
        out[at: at + len(piece)] = piece
        at += len(piece)
        freed += piece.nbytes
        del piece
        if freed > _TRIM_BYTES:
            release_freed_memory()
            freed = 0
    release_freed_memory()
    return out


def _pointers(sizes: list[np.ndarray]) -> np.ndarray:
    """CSR pointers (0, then running totals) of the sizes, int32 where the total allows."""
    total = sum(int(s.sum(dtype=np.int64)) for s in sizes)
    out = np.empty(sum(len(s) for s in sizes) + 1, dtype=np.int32 if total < 2**31 else np.int64)
    out[0] = 0
    at, running = 1, 0
    while sizes:
        piece = sizes.pop(0)
        window = out[at: at + len(piece)]
        np.cumsum(piece, dtype=out.dtype, out=window)
        np.add(window, running, out=window)
        running = int(out[at + len(piece) - 1]) if len(piece) else running
        at += len(piece)
    return out


def reachable_mdp(task: GroundTask, max_states: int = DEFAULT_MAX_STATES, *,
                  max_memory: int | MemoryBudget | None = None,
                  progress: Callable[[int], None] | None = None) -> GroundMDP:
    """Breadth-first expansion from ``task.initial_state`` into an :class:`ArrayMDP`.

    ``max_memory`` is the budget in bytes (None: :func:`~strips_apprentice.grounding.budget.
    default_max_memory`), or a :class:`MemoryBudget` the caller shares with what it does next
    (the planner's arrays); ``progress(n_states)`` is called after every chunk with the number
    of states found so far.
    """
    budget = max_memory if isinstance(max_memory, MemoryBudget) else MemoryBudget(max_memory)
    successors = Successors(task)
    index = StateIndex(task.n_words)
    index.add(task.initial_state[None, :])
    goal = np.zeros(1024, dtype=bool)
    goal[0] = task.is_goal(task.initial_state[None, :])[0]
    pieces = _Pieces()
    layer_start, layer_end, depth = 0, 1, 0
    chunk_states = _FIRST_CHUNK
    while layer_start < layer_end:
        at, layer_rows = layer_start, False
        while at < layer_end:
            ids = np.arange(at, min(at + chunk_states, layer_end))
            expand = ids[~goal[ids]]
            rows = index.rows[expand]
            applicable = successors.applicable(rows)
            bound = sum(len(idx) * int(successors.outcome_bound[a]) for a, idx in applicable)
            need = bound * (16 * task.n_words + 112)  # next rows twice, keys, merge temporaries
            if need > CHUNK_BYTES and len(ids) > 1:
                chunk_states = max(1, len(ids) * CHUNK_BYTES // need // 2)
                continue  # a smaller chunk, counted again before anything is allocated
            held = index.nbytes + pieces.nbytes + len(goal)
            budget.check(held, need + index.growth_bytes(bound) + pieces.assembly_bytes(),
                         index.count, depth)
            new_ids, chunk = _expand_chunk(task, applicable, expand, rows, index)
            if index.count > max_states:
                raise GroundingError(
                    f"more than {max_states:,} reachable states (found {index.count:,} within "
                    f"{depth + 1} steps of the initial state); raise --max-states or solve a "
                    "smaller problem")
            if index.count > len(goal):
                goal = np.resize(goal, max(index.count, 2 * len(goal)))
            goal[new_ids] = task.is_goal(index.rows[new_ids])
            layer_rows |= bool(chunk)
            pieces.append(*_finish_chunk(task, ids, chunk, goal, pieces))
            at = int(ids[-1]) + 1
            if need * 4 < CHUNK_BYTES:
                chunk_states *= 2
            if progress is not None:
                progress(index.count)
        layer_start, layer_end = layer_end, index.count
        depth += layer_rows  # layers with a transition (as many as steps from s0, plus one)
    del successors
    n_states = index.count
    states = index.rows
    del index
    return GroundMDP(task, _assemble(task, pieces, n_states, goal[:n_states].copy()), states,
                     depth)


def _expand_chunk(task: GroundTask, applicable: list[tuple[int, np.ndarray]],
                  sources: np.ndarray, rows: np.ndarray, index: StateIndex,
                  ) -> tuple[np.ndarray, list[tuple[np.ndarray, ...]]]:
    """(ids of the new states, one merged piece per applicable action: see _merge_outcomes)."""
    layer = []
    for action_id, idx in applicable:
        nexts, probs, rewards = task.actions[action_id].successors(rows[idx])
        layer.append((idx, action_id, nexts, probs, rewards))
    if not layer:
        return np.zeros(0, dtype=np.int64), []
    all_next = np.concatenate([n.reshape(-1, task.n_words) for _, _, n, _, _ in layer])
    new_ids, next_ids = index.add(all_next)
    del all_next
    chunk, offset = [], 0
    for idx, action_id, _, probs, rewards in layer:
        n, k = probs.shape
        ids = next_ids[offset: offset + n * k].reshape(n, k)
        offset += n * k
        chunk.append(_merge_outcomes(sources[idx], action_id, ids, probs, rewards))
    return new_ids, chunk
def _merge_outcomes(src: np.ndarray, action_id: int, ids: np.ndarray, probs: np.ndarray,
                    rewards: np.ndarray) -> tuple[np.ndarray, ...]:
    """One row per source state; outcomes with the same next state and reward are merged into
    the first of them (probabilities added in outcome order), the rest keeping their order.

    Sorting by (row, next state, reward) groups the equal ones: O(n K log(n K)) where comparing
    every pair of outcomes was O(n K^2) (SysAdmin's 512 outcomes per action)."""
    n, k = probs.shape
    if k <= _PAIRWISE_OUTCOMES and not _any_equal_outcomes(ids, probs, rewards):
        keep = probs > 0  # nothing to merge: the entries of positive probability, in order
        return (src, np.full(len(src), action_id, dtype=np.int32), keep.sum(axis=1),
                ids[keep].astype(np.int32), probs[keep], rewards[keep])
    flat_p = probs.ravel()
    position = np.flatnonzero(flat_p > 0)  # flat index: row * k + outcome
    row, nxt, rew, p = position // k, ids.ravel()[position], rewards.ravel()[position], \
        flat_p[position]
    order = np.lexsort((rew, nxt, row))  # stable: within a group, outcome order is kept
    row, nxt, rew, p, position = row[order], nxt[order], rew[order], p[order], position[order]
    first = np.ones(len(row), dtype=bool)
    first[1:] = (row[1:] != row[:-1]) | (nxt[1:] != nxt[:-1]) | (rew[1:] != rew[:-1])
    starts = np.flatnonzero(first)
    # bincount adds in array order, as the pairwise loop did (reduceat may sum pairwise)
    merged = np.bincount(np.cumsum(first) - 1, weights=p, minlength=len(starts))
    back = np.lexsort((position[starts], row[starts]))  # groups in their first outcome's order
    starts, merged = starts[back], merged[back]
    return (src, np.full(len(src), action_id, dtype=np.int32),
            np.bincount(row[starts], minlength=n), nxt[starts].astype(np.int32), merged,
            rew[starts])


_PAIRWISE_OUTCOMES = 8
"""Up to this many outcomes, equal pairs are looked for before sorting (most actions have none)."""


def _any_equal_outcomes(ids: np.ndarray, probs: np.ndarray, rewards: np.ndarray) -> bool:
    k = probs.shape[1]
    positive = probs > 0
    for later in range(1, k):
        for earlier in range(later):
            same = ids[:, later] == ids[:, earlier]
            same &= rewards[:, later] == rewards[:, earlier]
            same &= positive[:, later]
            same &= positive[:, earlier]
            if same.any():
                return True
    return False


def _finish_chunk(task: GroundTask, ids: np.ndarray, chunk: list[tuple[np.ndarray, ...]],
                  goal: np.ndarray, pieces: _Pieces,
                  ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
    """The chunk's rows sorted by (state, action), entries in the same order, in their final
    dtypes, with the full transition reward (reward effects + step reward + goal reward on
    entering the goal). With a step reward, a state where no action applies still costs it at
    every step left (every attempt is charged and changes nothing): one self-loop row of the
    pseudo-action :data:`STUCK` per such dead end. Without a step reward dead ends stay terminal
    (value 0). Also returns the number of rows of every state of ``ids``."""
    if task.step_reward:
        has_rows = np.zeros(len(ids), dtype=bool)
        for piece in chunk:
            has_rows[piece[0] - ids[0]] = True
        dead = np.flatnonzero(~has_rows & ~goal[ids]) + ids[0]
        if len(dead):
            n = len(dead)
            chunk.append((dead, np.full(n, len(task.actions), dtype=np.int32),
                          np.ones(n, dtype=np.int64), dead.astype(np.int32), np.ones(n),
                          np.zeros(n)))
            pieces.stuck = True
    state_rows = np.zeros(len(ids), dtype=np.int32)
    if not chunk:
        return state_rows, None
    src = np.concatenate([c[0] for c in chunk])
    act = np.concatenate([c[1] for c in chunk])
    size = np.concatenate([c[2] for c in chunk]).astype(np.int32)
    nxt = np.concatenate([c[3] for c in chunk])
    prob = np.concatenate([c[4] for c in chunk])
    rew = np.concatenate([c[5] for c in chunk])
    chunk.clear()
    state_rows += np.bincount(src - ids[0], minlength=len(ids)).astype(np.int32)
    order = np.lexsort((act, src))
    first = np.cumsum(size) - size  # each row's first entry before sorting
    new_size = size[order]
    gather = (np.repeat(first[order] - (np.cumsum(new_size) - new_size), new_size)
              + np.arange(int(new_size.sum())))
    nxt = nxt[gather]
    reward = rew[gather] + task.step_reward + task.goal_reward * goal[nxt]
    return state_rows, (act[order], new_size, nxt, prob[gather], reward)


def _assemble(task: GroundTask, pieces: _Pieces, n_states: int, is_goal: np.ndarray) -> ArrayMDP:
    """The ArrayMDP of the pieces (consumed: each chunk's copy is freed once copied)."""
    names = tuple(a.name for a in task.actions)
    if pieces.stuck:
        names = (*names, STUCK)
    state_ptr = _pointers(pieces.state_rows)
    row_ptr = _pointers(pieces.row_size)
    return ArrayMDP(
        state_ptr=state_ptr,
        row_action=_concatenate(pieces.row_action, np.int32),
        row_ptr=row_ptr,
        next_state=_concatenate(pieces.next_state, np.int32),
        probability=_concatenate(pieces.probability, np.float64),
        reward=_concatenate(pieces.reward, np.float64),
        action_names=names,
        initial_state=0,
        goal=is_goal,
    )
