"""The growable arrays of the explicit graph and the memory they hold, checked against the
``--max-memory`` budget before they grow: the states' rows and entries (:class:`Store`), stored
once, and the search nodes (:class:`Stages`), which keep only what differs between the stages
of a state (its value, greedy row and flags)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from strips_apprentice.grounding.budget import MemoryBudget
from strips_apprentice.planning.backup import ranges


class Memory:
    """The bytes a search holds, checked against a :class:`MemoryBudget` before it grows: the
    capacity of its arrays, and an estimate of its Python objects (the rows kept as lists,
    :data:`PY_BYTES_PER_KEPT_ENTRY`). A negative ``extra`` gives bytes back."""

    def __init__(self, budget: MemoryBudget) -> None:
        self.budget = budget
        self.held = 0
        self.generated: Callable[[], int] = lambda: 0
        """The states generated so far (for the message)."""

    def grow(self, extra: int) -> None:
        if extra > 0 and self.held + extra > self.budget.limit:
            n = self.generated()
            self.budget.refuse(self.held, extra,
                               f"the search generated {n:,} state{'s' * (n != 1)}",
                               "try another heuristic")
        self.held += extra


ENTRIES_KEPT = 1 << 16
"""Entries of the rows that :meth:`~strips_apprentice.planning.search.graph.Search.rows_of`
keeps as Python lists (then all dropped and rebuilt as they are met again)."""
PY_BYTES_PER_KEPT_ENTRY = 200
"""An entry kept as Python lists, with its share of its rows' lists and tuples (100 to 250 B:
some 13 MiB for :data:`ENTRIES_KEPT`)."""
GREEDY_KEPT = 1 << 14
"""Nodes whose greedy successors an infinite-horizon search keeps as Python lists for its
traversals (then all dropped): the small layers of the greedy graph, met again and again."""
PY_BYTES_PER_GREEDY_KEPT = 300
"""A kept successor list with its dict entry (about 220 B for 4 successors; at most 4.7 MiB
for :data:`GREEDY_KEPT` lists)."""
GROWTH = 1.25
"""The factor by which a full array grows: each growth copies (about 4 copies per item in all,
2 for doubling), and the budget counts the capacity, at most this many times what is used
(doubling would hold up to 2)."""
ARENA_GROWTH = 1.25
"""The same for the arena of :class:`Stages`, most of a finite horizon's bytes: compacted when
full into one this many times what is live (each compaction copies only the live slots)."""


class Grow:
    """An appendable numpy array (capacity growing by :data:`GROWTH`), its growth counted in
    ``memory``."""

    def __init__(self, dtype: type | np.dtype, width: int | None = None, fill: float = 0,
                 memory: Memory | None = None) -> None:
        self._shape = () if width is None else (width,)
        self._fill = fill
        self.memory = memory
        self.data = np.full((64, *self._shape), fill, dtype=dtype)
        if memory is not None:
            memory.grow(self.data.nbytes)
        self.n = 0

    def extend(self, values: np.ndarray) -> int:
        start = self.n
        self.reserve(start + len(values))
        self.data[start:start + len(values)] = values
        self.n += len(values)
        return start

    def reserve(self, size: int) -> None:
        if size > len(self.data):
            self.resize(max(size, int(GROWTH * len(self.data))))

    def resize(self, capacity: int, dtype: type | np.dtype | None = None) -> None:
        """Reallocate to ``capacity`` items (and another dtype), keeping the first ``n``."""
        dtype = self.data.dtype if dtype is None else np.dtype(dtype)
        bigger = np.full((capacity, *self._shape), self._fill, dtype=dtype)
        if self.memory is not None:
            self.memory.grow(bigger.nbytes - self.data.nbytes)
        bigger[:self.n] = self.data[:self.n]
        self.data = bigger

    @property
    def view(self) -> np.ndarray:
        return self.data[:self.n]


def index_dtype(limit: int) -> type:
    """The smallest signed integer type that holds every index below ``limit``."""
    for dtype in (np.int8, np.int16, np.int32):
        if limit <= np.iinfo(dtype).max:
            return dtype
    return np.int64


class Store:
    """Rows and entries of the expanded states, each state's rows contiguous and each row's
    entries contiguous, so a row's entries run from ``e0[r]`` to ``e0[r + 1]`` (``e0`` keeps one
    more item than there are rows). ``next`` holds state ids, below ``max_states``."""

    def __init__(self, max_states: int, n_actions: int, memory: Memory | None = None) -> None:
        self.row0 = Grow(np.int64, fill=-1, memory=memory)   # per state; -1: not expanded
        self.nrows = Grow(np.int32, memory=memory)
        self.action = Grow(index_dtype(max(n_actions, 1)), memory=memory)  # per row
        self.e0 = Grow(np.int64, memory=memory)              # per row, and one more
        self.e0.extend(np.zeros(1, dtype=np.int64))
        self.next = Grow(index_dtype(max_states), memory=memory)  # per entry
        self.prob = Grow(np.float64, memory=memory)
        self.reward = Grow(np.float64, memory=memory)

    def grow_owners(self, n: int) -> None:
        for g in (self.row0, self.nrows):
            g.reserve(n)
            g.n = max(g.n, n)

    def add(self, owners: np.ndarray, row_owner: np.ndarray, action: np.ndarray,
            row_ptr: np.ndarray, nxt: np.ndarray, prob: np.ndarray, reward: np.ndarray) -> None:
        """Rows sorted by owner (``row_owner`` an index into ``owners``)."""
        counts = np.bincount(row_owner, minlength=len(owners))
        base = self.action.extend(action)
        self.row0.data[owners] = base + np.cumsum(counts) - counts
        self.nrows.data[owners] = counts
        e_base = self.next.extend(nxt)
        self.prob.extend(prob)
        self.reward.extend(reward)
        self.e0.n -= 1  # the end of the last row becomes the start of the first new one
        self.e0.extend(e_base + row_ptr)

    def entry_counts(self, rows: np.ndarray) -> np.ndarray:
        return self.e0.data[rows + 1] - self.e0.data[rows]


GENERATED, EXPANDED, TERMINAL, MARK = 1, 2, 4, 8
"""The flag bits of a node: generated (its value set from the heuristic), expanded (its
successors generated), terminal (a goal, no steps to go, or a dead end) and met by the
greedy traversal under way (a finite horizon's)."""


class Stages:
    """The search nodes and what differs between them: the value V_t(s) (float64), the greedy
    row as an offset into the state's rows (-1: none) and the flag bits, in one arena of slots.

    For a finite horizon H a node is a pair (state s, steps to go t), named by the key
    ``s (H + 1) + t``; each state has a window of consecutive steps to go ``[lo[s], lo[s] +
    width[s])`` at the slots ``base[s]...``, so node (s, t) lives at slot ``base[s] + t -
    lo[s]``. A window that must widen moves to the arena's end (with slack on the side it grew,
    the stage values of a state filling nearly all of the range between its extremes), and the
    arena, when full, is compacted into a new one (the windows moved away from left behind),
    :data:`ARENA_GROWTH` times what is live. Any move or compaction increments ``epoch``
    (slots kept elsewhere are then stale). For an infinite horizon the key, the slot and the
    state are the same number (the width-1 window)."""

    def __init__(self, horizon: int | None, memory: Memory) -> None:
        self.memory = memory
        self.finite = horizon is not None
        self.horizon = horizon if horizon is not None else 0
        self.stride = self.horizon + 1
        self.epoch = 0
        self.used = 0
        self.capacity = 0
        self.value = np.zeros(0, dtype=np.float64)
        self.best = np.zeros(0, dtype=np.int8)
        self.flags = np.zeros(0, dtype=np.uint8)
        self._realloc(64)
        if self.finite:
            window = index_dtype(self.stride + 1)
            self.base = Grow(np.int64, memory=memory)
            self.lo = Grow(window, memory=memory)
            self.width = Grow(window, memory=memory)

    @property
    def bytes_per_slot(self) -> int:
        return self.value.itemsize + self.best.itemsize + self.flags.itemsize

    def _realloc(self, capacity: int, moves: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> None:
        """New arrays of ``capacity`` slots holding the old slots ``moves[0]`` at ``moves[1]``
        (all of the first ``used`` in place, if None)."""
        self.memory.grow(capacity * self.bytes_per_slot - self.capacity * self.bytes_per_slot)
        value = np.zeros(capacity, dtype=np.float64)
        best = np.full(capacity, -1, dtype=self.best.dtype)
        flags = np.zeros(capacity, dtype=np.uint8)
        src, dst = (np.arange(self.used), np.arange(self.used)) if moves is None else moves
        value[dst], best[dst], flags[dst] = self.value[src], self.best[src], self.flags[src]
        self.value, self.best, self.flags, self.capacity = value, best, flags, capacity

    def widen_best(self, max_rows: int) -> None:
        """Make the greedy-row offsets hold ``max_rows - 1``."""
        dtype = np.dtype(index_dtype(max_rows))
        if dtype.itemsize > self.best.itemsize:
            self.memory.grow(self.capacity * (dtype.itemsize - self.best.itemsize))
            self.best = self.best.astype(dtype)

    # ------------------------------------------------------------------ slots
    def slots(self, keys: np.ndarray) -> np.ndarray:
        if not self.finite:
            return keys
        states, togo = np.divmod(keys, self.stride)
        return self.base.data[states] + (togo - self.lo.data[states])

    def slot(self, key: int) -> int:
        if not self.finite:
            return key
        state, togo = divmod(key, self.stride)
        return self.base.data.item(state) + togo - self.lo.data.item(state)

    def cover(self, states: np.ndarray, togo: np.ndarray, n_states: int) -> None:
        """Make slots for the nodes (states, togo) (sorted by state, then togo, no repeats)
        among ``n_states`` states."""
        if not self.finite:
            if n_states > self.capacity:
                self.used = self.capacity
                self._realloc(max(n_states, int(GROWTH * self.capacity)))
            self.used = max(self.used, n_states)
            return
        for g in (self.base, self.lo, self.width):
            g.reserve(n_states)
            g.n = max(g.n, n_states)
        if not len(states):
            return
        first = np.flatnonzero(np.concatenate(([True], states[1:] != states[:-1])))
        last = np.concatenate((first[1:], [len(states)])) - 1
        s = states[first]
        t_min, t_max = togo[first], togo[last]
        lo = self.lo.data[s].astype(np.int64)
        width = self.width.data[s].astype(np.int64)
        has = width > 0
        below = has & (t_min < lo)
        above = has & (t_max > lo + width - 1)
        move = ~has | below | above
        if not move.any():
            return
        s, lo, width, has = s[move], lo[move], width[move], has[move]
        below, above = below[move], above[move]
        new_lo = np.where(has, np.minimum(lo, t_min[move]), t_min[move])
        new_hi = np.where(has, np.maximum(lo + width - 1, t_max[move]), t_max[move])
        slack = np.maximum((new_hi - new_lo + 1) // 4, 2)
        new_lo = np.maximum(new_lo - np.where(below | ~has, slack, 0), 0)
        new_hi = np.minimum(new_hi + np.where(above | ~has, slack, 0), self.horizon)
        self._move(s, new_lo, new_hi - new_lo + 1, lo, width)

    def _move(self, s: np.ndarray, new_lo: np.ndarray, new_width: np.ndarray, old_lo: np.ndarray,
              old_width: np.ndarray) -> None:
        """Give the states ``s`` the windows ``[new_lo, new_lo + new_width)``, keeping their
        old slots' contents."""
        self.epoch += 1
        total = int(new_width.sum())
        if self.used + total > self.capacity:  # compact every window into a new arena
            width = self.width.data[:self.width.n].astype(np.int64)
            base = self.base.data[:self.base.n]
            live = np.flatnonzero(width > 0)
            moved = np.zeros(len(width), dtype=bool)
            moved[s] = True
            stay = live[~moved[live]]
            # the new layout: the staying windows, then the moved ones
            widths = np.concatenate((width[stay], new_width))
            bases = np.cumsum(widths) - widths
            used = int(widths.sum())
            src = np.concatenate((ranges(base[stay], width[stay]),
                                  ranges(base[s], old_width)))
            dst_start = np.concatenate((bases[:len(stay)],
                                        bases[len(stay):] + (old_lo - new_lo)))
            dst = ranges(dst_start, np.concatenate((width[stay], old_width)))
            self.used = used
            self._realloc(max(64, int(ARENA_GROWTH * used)), (src, dst))
            self.base.data[stay] = bases[:len(stay)]
            self.base.data[s] = bases[len(stay):]
            self.lo.data[s] = new_lo
            self.width.data[s] = new_width
            return
        bases = self.used + np.cumsum(new_width) - new_width
        src = ranges(self.base.data[s], old_width)
        dst = ranges(bases + (old_lo - new_lo), old_width)
        self.value[dst], self.best[dst], self.flags[dst] = (
            self.value[src], self.best[src], self.flags[src])
        self.used += total
        self.base.data[s] = bases
        self.lo.data[s] = new_lo
        self.width.data[s] = new_width

    def windows(self) -> tuple[np.ndarray, np.ndarray]:
        """(keys, slots) of every slot of every window, by state and then steps to go."""
        if not self.finite:
            keys = np.arange(self.used)
            return keys, keys
        width = self.width.data[:self.width.n].astype(np.int64)
        states = np.repeat(np.arange(len(width)), width)
        slots = ranges(self.base.data[:self.base.n], width)
        togo = slots - np.repeat(self.base.data[:self.base.n], width) + \
            np.repeat(self.lo.data[:self.lo.n].astype(np.int64), width)
        return states * self.stride + togo, slots


_MIX = np.uint64(0x9E3779B97F4A7C15)
_MIX_INT, _WORD = int(_MIX), (1 << 64) - 1
FEW_ROWS = 32
"""Rows up to which :class:`StateTable` finds and inserts in Python, not numpy."""


class StateTable:
    """The ids of the state rows seen so far, in an open-addressing hash table of ids (linear
    probing, at most half full, the rows themselves in ``rows``): 8 to 16 B per state where a
    dict of row keys takes about 150."""

    def __init__(self, rows: Grow, max_states: int, memory: Memory) -> None:
        self.rows = rows
        self.memory = memory
        self.dtype = index_dtype(max_states)
        self.table: np.ndarray = np.full(0, -1, dtype=self.dtype)
        self._rebuild(1024, 0)

    def _hash(self, rows: np.ndarray) -> np.ndarray:
        h = np.zeros(len(rows), dtype=np.uint64)
        for word in range(rows.shape[1]):
            h = (h ^ rows[:, word]) * _MIX
            h ^= h >> np.uint64(29)
        return (h & np.uint64(len(self.table) - 1)).astype(np.int64)

    def _rebuild(self, size: int, n: int) -> None:
        self.memory.grow((size - len(self.table)) * self.table.itemsize)
        self.table = np.full(size, -1, dtype=self.dtype)
        if n:
            self._insert(np.arange(n))

    def _insert(self, ids: np.ndarray) -> None:
        """Place ids of rows not in the table (no two alike)."""
        pos = self._hash(self.rows.data[ids])
        mask = len(self.table) - 1
        table = self.table
        while len(ids):
            free = table[pos] < 0
            # one id per free position claims it (the last written); the others probe on
            table[pos[free]] = ids[free]
            rest = table[pos] != ids
            ids, pos = ids[rest], (pos[rest] + 1) & mask

    def find(self, rows: np.ndarray) -> np.ndarray:
        """The ids of the rows (-1: not seen)."""
        if len(rows) <= FEW_ROWS:
            return self._find_few(rows)
        ids = np.full(len(rows), -1, dtype=np.int64)
        pos = self._hash(rows)
        todo = np.arange(len(rows))
        mask = len(self.table) - 1
        data = self.rows.data
        while len(todo):
            found = self.table[pos].astype(np.int64)
            filled = found >= 0
            same = filled.copy()
            if rows.shape[1] == 1:
                same[filled] = data[found[filled], 0] == rows[todo[filled], 0]
            else:
                same[filled] = (data[found[filled]] == rows[todo[filled]]).all(axis=1)
            ids[todo[same]] = found[same]
            on = filled & ~same
            todo, pos = todo[on], (pos[on] + 1) & mask
        return ids

    def _find_few(self, rows: np.ndarray) -> np.ndarray:
        """:meth:`find` in Python, for a few rows (LRTDP's expansions: a dozen numpy calls on a
        few rows cost more than probing them one by one): the same hash, mod 2**64."""
        mask = len(self.table) - 1
        slot = self.table.item
        data = self.rows.data
        one = rows.shape[1] == 1
        item = data.item
        ids = []
        for words in rows.tolist():
            h = 0
            for w in words:
                h = ((h ^ w) * _MIX_INT) & _WORD
                h ^= h >> 29
            pos = h & mask
            while True:
                found = slot(pos)
                if found < 0 or (item(found, 0) == words[0] if one
                                 else data[found].tolist() == words):
                    break
                pos = (pos + 1) & mask
            ids.append(found)
        return np.array(ids, dtype=np.int64)

    def add(self, first: int, n: int) -> None:
        """Enter the rows ``first .. first + n - 1`` of ``rows`` (new, no two alike)."""
        if 2 * (first + n) > len(self.table):
            size = len(self.table)
            while 2 * (first + n) > size:
                size *= 2
            self._rebuild(size, first + n)
        elif n <= FEW_ROWS:
            self._insert_few(first, n)
        else:
            self._insert(np.arange(first, first + n))

    def _insert_few(self, first: int, n: int) -> None:
        """:meth:`_insert` in Python, one id after another (a probe sequence may then differ
        from the batched insertion's, never what :meth:`find` returns)."""
        mask = len(self.table) - 1
        table = self.table
        slot = table.item
        for i, words in enumerate(self.rows.data[first:first + n].tolist(), start=first):
            h = 0
            for w in words:
                h = ((h ^ w) * _MIX_INT) & _WORD
                h ^= h >> 29
            pos = h & mask
            while slot(pos) >= 0:
                pos = (pos + 1) & mask
            table[pos] = i
