"""The growable arrays of the explicit graph and the memory they hold, checked against the
``--max-memory`` budget before they grow."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from strips_apprentice.grounding.budget import MemoryBudget


class Memory:
    """The bytes a search holds, checked against a :class:`MemoryBudget` before it grows: the
    capacity of its arrays, and an estimate of its Python objects (the state and node keys'
    dict entries and the greedy successor lists, :data:`PY_BYTES_PER_STATE` and
    :data:`PY_BYTES_PER_NODE`)."""

    def __init__(self, budget: MemoryBudget) -> None:
        self.budget = budget
        self.held = 0
        self.generated: Callable[[], int] = lambda: 0
        """The states generated so far (for the message)."""

    def grow(self, extra: int) -> None:
        if self.held + extra > self.budget.limit:
            n = self.generated()
            self.budget.refuse(self.held, extra,
                               f"the search generated {n:,} state{'s' * (n != 1)}",
                               "try another heuristic")
        self.held += extra


PY_BYTES_PER_STATE = 150
"""A generated state's entry in a dict of keys, with its key and value (measured with
tracemalloc: 116 B for one-word state rows, 141 B for two-word ones); a finite horizon's node
keys are counted the same."""
PY_BYTES_PER_NODE = 220
"""A node's greedy successor list (measured: 224 B for a list of 4 successor ids)."""
ENTRIES_KEPT = 1 << 16
"""Entries of the rows that :meth:`~strips_apprentice.planning.search.graph.Search.rows_of`
keeps as Python lists (100 to 250 B each with their rows' lists: some 15 MiB at most)."""


class Grow:
    """An appendable numpy array (capacity doubling), its growth counted in ``memory``."""

    def __init__(self, dtype: type | np.dtype, width: int | None = None, fill: float = 0,
                 memory: Memory | None = None) -> None:
        self._shape = () if width is None else (width,)
        self._fill = fill
        self.memory = memory
        self.data = np.full((64, *self._shape), fill, dtype=dtype)
        self.n = 0

    def extend(self, values: np.ndarray) -> int:
        start = self.n
        self.reserve(start + len(values))
        self.data[start:start + len(values)] = values
        self.n += len(values)
        return start

    def reserve(self, size: int) -> None:
        if size > len(self.data):
            capacity = max(size, 2 * len(self.data))
            if self.memory is not None:
                self.memory.grow((capacity - len(self.data)) * self.data[:1].nbytes)
            bigger = np.full((capacity, *self._shape), self._fill, dtype=self.data.dtype)
            bigger[:self.n] = self.data[:self.n]
            self.data = bigger

    @property
    def view(self) -> np.ndarray:
        return self.data[:self.n]


class Store:
    """Rows and entries of expanded owners (states or nodes), each owner's rows contiguous."""

    def __init__(self, memory: Memory | None = None) -> None:
        self.row0 = Grow(np.int64, fill=-1, memory=memory)   # per owner; -1: not expanded
        self.nrows = Grow(np.int64, memory=memory)
        self.action = Grow(np.int32, memory=memory)          # per row
        self.e0 = Grow(np.int64, memory=memory)
        self.ne = Grow(np.int64, memory=memory)
        self.next = Grow(np.int64, memory=memory)            # per entry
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
        self.e0.extend(e_base + row_ptr[:-1])
        self.ne.extend(np.diff(row_ptr))
