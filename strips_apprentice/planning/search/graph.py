"""The explicit graph shared by the searches: the states generated so far, the search nodes
(a state for an infinite horizon, a pair (state, steps to go) for a finite one), their values
(started at an admissible heuristic, :mod:`strips_apprentice.planning.heuristics`), their greedy
rows, and the backups over them; then the graph as an ArrayMDP (:class:`SearchResult`)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from strips_apprentice.errors import GroundingError, PlanningError
from strips_apprentice.grounding.budget import MemoryBudget
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.planning.backup import Solution, bellman_backup, ranges, sorted_unique
from strips_apprentice.planning.heuristics import Heuristic, value_bound
from strips_apprentice.planning.search.arrays import (
    ENTRIES_KEPT,
    EXPANDED,
    FEW_ROWS,
    GENERATED,
    GREEDY_KEPT,
    MARK,
    PY_BYTES_PER_GREEDY_KEPT,
    PY_BYTES_PER_KEPT_ENTRY,
    TERMINAL,
    Grow,
    Memory,
    Stages,
    StateTable,
    Store,
)
from strips_apprentice.planning.search.models import SearchModel

INFINITE = -1
"""Steps to go of a node of an infinite-horizon search."""


def first_best(q: np.ndarray, counts: np.ndarray, rows: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Per segment of ``counts`` rows of ``q``: the maximum and the first row attaining it."""
    starts = np.cumsum(counts) - counts
    best_q = np.maximum.reduceat(q, starts)
    hit = np.flatnonzero(q >= np.repeat(best_q, counts))
    owner = np.repeat(np.arange(len(counts)), counts)[hit]
    first = np.ones(len(hit), dtype=bool)
    first[1:] = owner[1:] != owner[:-1]
    return best_q, rows[hit[first]]


@dataclass(frozen=True)
class SearchStats:
    """``states_expanded``: states whose successors were generated; ``states_generated``:
    states seen at all; ``nodes``: search nodes (= states for infinite horizons)."""

    planner: str
    heuristic: str
    states_expanded: int
    states_generated: int
    nodes: int
    iterations: int
    backups: int
    residual: float
    threshold: float
    seconds: float
    bounds: tuple[float, float] | None = None
    """(lower, upper) bounds on V*(s0) where the value is certified that way
    (:func:`maxprob_search`: the policy's value is the lower one); None: V(s0) is the converged
    value."""
    held: int = 0
    """Bytes the explicit graph held at the end, as the memory budget counts them (the
    capacity of its arrays and the estimate of its Python objects, :class:`Memory`)."""


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The explicit graph as an :class:`ArrayMDP` over the search nodes (node 0 is the root;
    unexpanded nodes have no rows), its :class:`Solution` (greedy policy closed from the root) and
    ``states[i]``, the state row of node i."""

    mdp: ArrayMDP
    solution: Solution
    states: np.ndarray
    node_togo: np.ndarray
    stats: SearchStats


class Search:
    """The explicit graph shared by the planners: the states, their rows and entries stored
    once (:class:`Store`), and the nodes, which keep only what differs between the stages of a
    state (:class:`Stages`: value, greedy row, flags). Nodes are named by their keys, which
    stay while the slots holding them move; a node (s, t)'s rows are its state's, and the
    successor of its entry e is the node (next state of e, t - 1)."""

    def __init__(self, model: SearchModel, gamma: float, horizon: float, heuristic: Heuristic,
                 penalty: float | None, max_states: int, max_memory: int | None = None,
                 heuristic_name: str = "") -> None:
        if not 0 <= gamma <= 1:
            raise PlanningError(f"gamma must be in [0, 1], not {gamma}")
        self.model = model
        self.gamma = gamma
        self.finite = not math.isinf(horizon)
        self.penalty = penalty if (not self.finite and gamma == 1) else None
        if not self.finite and gamma == 1 and not model.bounds.step < 0:
            raise PlanningError(
                "heuristic search for a stochastic shortest path needs every step to cost "
                "(a negative step reward), so that a policy that never stops is worth -inf: "
                "otherwise a zero-reward cycle can keep an optimistic value above V*; use "
                "--planner vi (value iteration from 0), a finite horizon or a discount")
        self.heuristic = heuristic
        self.heuristic_name = heuristic_name
        self.max_states = max_states
        self.memory = memory = Memory(MemoryBudget(max_memory))
        self.rows = Grow(np.uint64, model.n_words, memory=memory)
        self.keys = StateTable(self.rows, max_states, memory)
        memory.generated = lambda: self.rows.n
        self.goal = Grow(np.bool_, memory=memory)
        self.dist = Grow(np.float64, memory=memory)
        self.states = Store(max_states, len(model.action_names), memory)
        self.horizon = int(horizon) if self.finite else INFINITE
        self.stages = Stages(self.horizon if self.finite else None, memory)
        self.stride = self.stages.stride
        self.n_nodes = 0
        self._rows: dict[int, list[Any]] = {}
        self._bound_of: dict[float, float] = {}
        self._greedy_kept: dict[int, tuple[int, list[int]]] = {}
        # an infinite horizon's traversals mark states with the traversal's number (a Python
        # walk reads and writes one item as cheaply as that); a finite one's with a flag bit
        self._met = Grow(np.int32, fill=-1, memory=memory)
        self.traversal = 0
        self._rows_entries = 0
        self.expanded_states = 0
        self.backups = 0
        self.root = int(self.node_ids(self.state_ids(model.initial_state[None, :]),
                                      np.array([self.horizon]))[0])

    # ------------------------------------------------------------------ states and nodes
    def state_ids(self, rows: np.ndarray) -> np.ndarray:
        """Ids of the state rows, registering new ones (goal flag and heuristic distance) in
        the order they first appear."""
        ids = self.keys.find(rows)
        missing = np.flatnonzero(ids < 0)
        if len(missing):
            words = rows[missing, 0] if self.model.n_words == 1 else np.ascontiguousarray(
                rows[missing]).view(np.dtype((np.void, 8 * self.model.n_words))).ravel()
            _, first, inverse = np.unique(words, return_index=True, return_inverse=True)
            rank = np.empty(len(first), dtype=np.int64)
            rank[np.argsort(first, kind="stable")] = np.arange(len(first))
            if self.rows.n + len(first) > self.max_states:
                raise GroundingError(
                    f"the search generated more than {self.max_states:,} states; raise "
                    "--max-states or use a better heuristic")
            ids[missing] = self.rows.n + rank[inverse.ravel()]
            new_rows = rows[missing[np.sort(first)]]
            start = self.rows.extend(new_rows)
            self.keys.add(start, len(new_rows))
            self.goal.extend(self.model.is_goal(new_rows))
            self.dist.extend(self.heuristic.steps(new_rows))
            self.states.grow_owners(self.rows.n)
        return ids

    def node_ids(self, states: np.ndarray, togo: np.ndarray) -> np.ndarray:
        """Keys of the nodes (state, steps to go), generating new ones valued by the
        heuristic (for an infinite horizon: the key is the state, and every state registered
        is a node)."""
        st = self.stages
        if not self.finite:
            n = self.rows.n
            if n > self.n_nodes:
                st.cover(states, togo, n)
                self._met.reserve(n)
                self._met.n = n
                added = np.arange(self.n_nodes, n)
                self._new_nodes(added, np.full(len(added), INFINITE), added)
            return states
        keys = states * self.stride + togo
        unique = sorted_unique(keys)
        s, t = np.divmod(unique, self.stride)
        st.cover(s, t, self.rows.n)
        slots = st.slots(unique)
        fresh = (st.flags[slots] & GENERATED) == 0
        if fresh.any():
            self._new_nodes(s[fresh], t[fresh], slots[fresh])
        return keys

    def _new_nodes(self, states: np.ndarray, togo: np.ndarray, slots: np.ndarray) -> None:
        if not self.finite and len(states) <= FEW_ROWS:
            self._new_states_few(states)
            return
        st = self.stages
        steps_left = np.where(togo == INFINITE, math.inf, togo).astype(np.float64)
        st.value[slots] = value_bound(self.dist.data[states], steps_left, self.gamma,
                                      self.model.bounds, self.penalty)
        terminal = self.goal.data[states] | (togo == 0)
        st.flags[slots] = np.where(terminal, GENERATED | TERMINAL, GENERATED)
        st.best[slots] = -1
        self.n_nodes += len(states)

    def _new_states_few(self, states: np.ndarray) -> None:
        """:meth:`_new_nodes` of a few states of an infinite horizon (a node is its state),
        their values looked up by distance: :func:`value_bound` is the same function of the
        distance for all of them, computed once for each distance met."""
        st = self.stages
        bound = self._bound_of
        dist = self.dist.data[states].tolist()
        missing = sorted({d for d in dist if d not in bound})
        if missing:
            bound.update(zip(missing, value_bound(np.array(missing), math.inf, self.gamma,
                                                  self.model.bounds, self.penalty).tolist(),
                             strict=True))
        st.value[states] = [bound[d] for d in dist]
        st.flags[states] = np.where(self.goal.data[states], GENERATED | TERMINAL, GENERATED)
        st.best[states] = -1
        self.n_nodes += len(states)

    def state_of(self, keys: np.ndarray) -> np.ndarray:
        return keys // self.stride if self.finite else keys

    def is_terminal(self, nodes: np.ndarray) -> np.ndarray:
        """Goal nodes, nodes with no steps to go, and expanded nodes without rows."""
        return (self.flags_of(nodes) & TERMINAL) != 0

    def is_expanded(self, nodes: np.ndarray) -> np.ndarray:
        return (self.flags_of(nodes) & EXPANDED) != 0

    def flags_of(self, nodes: np.ndarray) -> np.ndarray:
        st = self.stages
        return st.flags[st.slots(nodes)]

    def flags_one(self, node: int) -> int:
        st = self.stages
        return int(st.flags.item(st.slot(node)))

    def value_one(self, node: int) -> float:
        st = self.stages
        return float(st.value.item(st.slot(node)))

    def best_one(self, node: int) -> int:
        """The node's greedy row, as an offset into its rows (-1: none)."""
        st = self.stages
        return int(st.best.item(st.slot(node)))

    def values_of(self, nodes: np.ndarray) -> np.ndarray:
        st = self.stages
        return st.value[st.slots(nodes)]

    # ------------------------------------------------------------------ expansion
    def _expand_states(self, states: np.ndarray) -> None:
        states = sorted_unique(states)
        states = states[self.states.row0.data[states] < 0]
        if not len(states):
            return
        exp = self.model.expand(self.rows.data[states])
        nxt = self.state_ids(exp.next_rows)
        self.states.add(states, exp.row_state, exp.row_action, exp.row_ptr, nxt,
                        exp.probability, exp.reward)
        self.stages.widen_best(int(self.states.nrows.data[states].max()))
        self.expanded_states += len(states)

    def expand(self, nodes: np.ndarray, mark_dead: bool = True) -> None:
        """Generate the successors of the (unexpanded, non-terminal) nodes. Without
        ``mark_dead`` the dead ends among them keep their values and stay non-terminal until
        :meth:`mark_dead_one` (LRTDP's batches: a node is marked when its trial meets it)."""
        states = self.state_of(nodes)
        self._expand_states(states)
        g = self.states
        if self.finite:
            counts = g.nrows.data[states]
            rows = ranges(g.row0.data[states], counts)
            ne = g.entry_counts(rows)
            entries = ranges(g.e0.data[rows], ne)
            togo = np.repeat(np.repeat(nodes % self.stride - 1, counts), ne)
            self.node_ids(g.next.data[entries].astype(np.int64), togo)
        else:
            self.node_ids(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        st = self.stages
        slots = st.slots(nodes)
        st.flags[slots] |= EXPANDED
        if mark_dead:
            # a dead end without rows is terminal: it earns nothing more, whatever h said
            dead = slots[g.nrows.data[states] == 0]
            st.value[dead] = 0.0
            st.flags[dead] |= TERMINAL

    def without_rows(self, nodes: np.ndarray) -> np.ndarray:
        """Whether each expanded node is a dead end (its state has no rows)."""
        return self.states.nrows.data[self.state_of(nodes)] == 0

    def mark_dead_one(self, node: int) -> None:
        """What :meth:`expand` does to a dead end: value 0, terminal."""
        st = self.stages
        slot = st.slot(node)
        st.value[slot] = 0.0
        st.flags[slot] |= TERMINAL

    def entries(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray]:
        """Of expanded nodes: their slots and states, their rows (each node's row count and
        the rows, concatenated), the rows' entries (each row's entry count and the entries)
        and each entry's successor slot."""
        st, g = self.stages, self.states
        if self.finite:
            states, togo = np.divmod(nodes, self.stride)
            slots = st.base.data[states] + (togo - st.lo.data[states])
        else:
            states = slots = nodes
        counts = g.nrows.data[states]
        rows, ne, entries, nxt = self._entries_of(states, togo if self.finite else None, counts)
        return slots, states, counts, rows, ne, entries, nxt

    def _entries_of(self, states: np.ndarray, togo: np.ndarray | None, counts: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The first ``counts`` rows of each of the states, each row's entry count, the rows'
        entries and each entry's successor slot (the node one step less to go than ``togo``,
        for a finite horizon)."""
        st, g = self.stages, self.states
        rows = ranges(g.row0.data[states], counts)
        ne = g.entry_counts(rows)
        entries = ranges(g.e0.data[rows], ne)
        nxt = g.next.data[entries]
        if togo is not None:
            below = np.repeat(np.repeat(togo - 1, counts), ne)
            nxt = st.base.data[nxt] + (below - st.lo.data[nxt])
        return rows, ne, entries, nxt

    # ------------------------------------------------------------------ backups
    def _backup(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray]:
        slots, states, counts, rows, ne, entries, nxt = self.entries(nodes)
        g = self.states
        contrib = g.prob.data[entries] * (g.reward.data[entries]
                                          + self.gamma * self.stages.value[nxt])
        q = np.add.reduceat(contrib, np.cumsum(ne) - ne)
        best_q, best_row = first_best(q, counts, rows)
        if self.penalty is not None:
            best_q = np.maximum(best_q, -self.penalty)
        self.backups += len(nodes)
        return slots, states, best_q, best_row

    def backup(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """max_a Q(n, a) and the first best row of each expanded node with rows."""
        _, _, best_q, best_row = self._backup(nodes)
        return best_q, best_row

    def rows_of(self, node: int) -> list[tuple[list[float], list[float], list[int]]]:
        """An expanded node's rows as (probabilities, rewards, successor keys) lists, built on
        first use and kept for at most :data:`ENTRIES_KEPT` entries in all (then all dropped
        and rebuilt as they are met again: the trials keep returning to a few nodes)."""
        kept = self._rows.get(node)
        if kept is None:
            if self._rows_entries >= ENTRIES_KEPT:
                self._rows.clear()
                self.memory.grow(-self._rows_entries * PY_BYTES_PER_KEPT_ENTRY)
                self._rows_entries = 0
            g = self.states
            state, togo = divmod(node, self.stride) if self.finite else (node, 0)
            r0 = int(g.row0.data[state])
            r1 = r0 + int(g.nrows.data[state])
            lo, hi = int(g.e0.data[r0]), int(g.e0.data[r1])
            self.memory.grow((hi - lo) * PY_BYTES_PER_KEPT_ENTRY)
            probs, rewards = g.prob.data[lo:hi].tolist(), g.reward.data[lo:hi].tolist()
            nxt = g.next.data[lo:hi]
            nexts = (nxt.astype(np.int64) * self.stride + (togo - 1)).tolist() if self.finite \
                else nxt.tolist()
            cuts = (g.e0.data[r0:r1 + 1] - lo).tolist()
            self._rows_entries += hi - lo
            rows = [(probs[a:b], rewards[a:b], nexts[a:b]) for a, b in itertools.pairwise(cuts)]
            # [rows, the arena's epoch of the successor slots, the slots by row]
            kept = self._rows[node] = [rows, 0, None if self.finite else [r[2] for r in rows]]
        rows_kept: list[tuple[list[float], list[float], list[int]]] = kept[0]
        return rows_kept

    def _successor_slots(self, node: int) -> list[list[int]]:
        """The slots of :meth:`rows_of`'s successor keys, by row (recomputed after the arena
        moved a window: in Python, a few entries at a time)."""
        kept = self._rows[node]
        st = self.stages
        if kept[1] != st.epoch or kept[2] is None:
            base, lo, stride = st.base.data.item, st.lo.data.item, self.stride
            below = node % stride - 1
            kept[2] = [[base(n // stride) + below - lo(n // stride) for n in r[2]]
                       for r in kept[0]]
            kept[1] = st.epoch
        by_row: list[list[int]] = kept[2]
        return by_row

    def backup_one(self, node: int) -> tuple[float, int]:
        """:meth:`backup` of one expanded node with rows, in Python over the node's rows kept as
        lists (:meth:`rows_of`): LRTDP backs nodes up one at a time, and a dozen numpy calls on
        a few entries cost more than the sums themselves. The same sums in the same order as
        the array backup (rows of up to 8 entries, where numpy's pairwise sum is sequential).
        Returns the value and the best row's offset in the node's rows."""
        value = self.stages.value.item
        gamma = self.gamma
        best, best_row = -math.inf, -1
        if not self.finite:  # an infinite horizon's successor keys are their slots
            kept = self._rows.get(node)
            i = 0
            for probs, rewards, nexts in kept[0] if kept is not None else self.rows_of(node):
                q = 0.0
                for p, r, n in zip(probs, rewards, nexts):  # noqa: B905 - the same length
                    q += p * (r + gamma * value(n))
                if q > best:  # the first best row, as argmax
                    best, best_row = q, i
                i += 1
        else:
            rows = self.rows_of(node)
            successors = self._successor_slots(node)
            for i, ((probs, rewards, _), slots) in enumerate(zip(rows, successors)):  # noqa: B905
                q = 0.0
                for p, r, n in zip(probs, rewards, slots):  # noqa: B905 - the same length
                    q += p * (r + gamma * value(n))
                if q > best:
                    best, best_row = q, i
        if self.penalty is not None:
            best = max(best, -self.penalty)
        self.backups += 1
        return best, best_row

    def update_one(self, node: int) -> float:
        """:meth:`update` of one node; the change."""
        value, row = self.backup_one(node)
        st = self.stages
        slot = st.slot(node)
        change = abs(value - st.value.item(slot))
        st.value[slot] = value
        st.best[slot] = row
        return change

    def set_best_one(self, node: int, row: int) -> None:
        """Make the row of offset ``row`` the node's greedy row."""
        st = self.stages
        st.best[st.slot(node)] = row

    def row_successors(self, nodes: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The successor keys of the rows (absolute, one per node) of expanded nodes."""
        g = self.states
        counts = g.entry_counts(rows)
        successors = g.next.data[ranges(g.e0.data[rows], counts)].astype(np.int64)
        if self.finite:
            successors = successors * self.stride + np.repeat(nodes % self.stride - 1, counts)
        return successors

    def greedy_successors(self, node: int) -> list[int]:
        """The keys of the successors of the node's greedy row."""
        row = self.best_one(node)
        return self.rows_of(node)[row][2] if row >= 0 else []

    def update(self, nodes: np.ndarray) -> float:
        """Back the nodes up in place; the largest change."""
        if not len(nodes):
            return 0.0
        slots, states, new, best = self._backup(nodes)
        st = self.stages
        change = float(np.max(np.abs(new - st.value[slots])))
        st.value[slots] = new
        st.best[slots] = best - self.states.row0.data[states]
        return change

    def set_best(self, nodes: np.ndarray, rows: np.ndarray) -> None:
        """Make ``rows`` (absolute; -1: none) the greedy rows of ``nodes``."""
        st = self.stages
        offset = rows - self.states.row0.data[self.state_of(nodes)]
        st.best[st.slots(nodes)] = np.where(rows >= 0, offset, -1)

    def best_rows(self, nodes: np.ndarray) -> np.ndarray:
        """The greedy rows of ``nodes`` (absolute; -1: none)."""
        st = self.stages
        offset = st.best[st.slots(nodes)].astype(np.int64)
        return np.where(offset >= 0, self.states.row0.data[self.state_of(nodes)] + offset, -1)

    def greedy_graph(self, expand: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
        """Breadth-first layers of the nodes reachable from the root under the greedy rows
        (expanded non-terminal nodes only) and the unexpanded non-terminal nodes met (tips).
        With ``expand`` > 0 the tips met are expanded and backed up on the way, and the
        traversal goes on through their greedy rows for ``expand - 1`` more layers of tips:
        the tips returned are those expanded. Without ``expand``, an infinite horizon's first
        small layers come as one array (:meth:`_walk`): the same nodes in the same order."""
        st = self.stages
        frontier = np.array([self.root], dtype=np.int64)
        self.traversal += 1
        if self.finite:
            st.flags[st.slot(self.root)] |= MARK
        else:
            self._met.data[self.root] = self.traversal
        met = [frontier]
        layers: list[np.ndarray] = []
        tips: list[np.ndarray] = []
        if not self.finite and not expand:
            frontier = self._walk(layers, tips)
        while len(frontier):
            flags = st.flags[st.slots(frontier)]
            open_ = (flags & TERMINAL) == 0
            live = frontier[open_]
            fresh = live[(flags[open_] & EXPANDED) == 0]
            if len(fresh):
                tips.append(fresh)
                if expand:
                    expand -= 1
                    self.expand(fresh)
                    self.update(fresh[~self.is_terminal(fresh)])
                    live = live[~self.is_terminal(live)]
                else:
                    live = live[(flags[open_] & EXPANDED) != 0]
            if len(live):
                layers.append(live)
            frontier = self._unmet_successors(live)
            met.append(frontier)
        if self.finite:
            st.flags[st.slots(np.concatenate(met))] &= ~np.uint8(MARK)
        return layers, np.concatenate(tips) if tips else np.zeros(0, dtype=np.int64)

    def _walk(self, layers: list[np.ndarray], tips: list[np.ndarray]) -> np.ndarray:
        """:meth:`greedy_graph` of an infinite horizon (no expansion) in Python, layer by layer
        from the root while the layers are small (a greedy graph of a few nodes per layer is
        walked thousands of times, and numpy calls on a few nodes cost more than the work):
        appends the layers and tips walked; returns the frontier left for the array path (the
        successors of the first layer of more than :data:`_SMALL_LAYER` nodes, or none). The
        layers walked are appended as one array, in breadth-first order (the callers of an
        infinite horizon take the layers together; a greedy graph that is a long chain would
        otherwise make two arrays a node)."""
        flags = self.stages.flags
        frontier = [self.root]
        walked: list[int] = []
        fresh: list[int] = []
        rest = np.zeros(0, dtype=np.int64)
        while frontier:
            live: list[int] = []
            for n in frontier:
                f = flags.item(n)
                if not f & TERMINAL:
                    (live if f & EXPANDED else fresh).append(n)
            walked.extend(live)
            if len(live) > _SMALL_LAYER:
                rest = self._unmet_successors(np.array(live, dtype=np.int64))
                break
            frontier = self._unmet_of(live)
        if fresh:
            tips.append(np.array(fresh, dtype=np.int64))
        if walked:
            layers.append(np.array(walked, dtype=np.int64))
        return rest

    def _greedy_next(self, node: int) -> list[int]:
        """The successors of an infinite-horizon node's greedy row (none without one), kept
        as a list while the row stays its greedy row (at most :data:`GREEDY_KEPT` lists)."""
        row = self.stages.best.item(node)
        kept = self._greedy_kept
        got = kept.get(node)
        if got is None or got[0] != row:
            if row < 0:
                return []
            if len(kept) >= GREEDY_KEPT:
                self.memory.grow(-len(kept) * PY_BYTES_PER_GREEDY_KEPT)
                kept.clear()
            self.memory.grow(PY_BYTES_PER_GREEDY_KEPT)
            g = self.states
            r = g.row0.data.item(node) + row
            got = kept[node] = (row, g.next.data[g.e0.data.item(r):g.e0.data.item(r + 1)]
                                .tolist())
        return got[1]

    def _unmet_of(self, live: list[int]) -> list[int]:
        """:meth:`_unmet_successors` of a few infinite-horizon nodes, in Python over their kept
        successor lists (:meth:`_greedy_next`)."""
        met, traversal = self._met.data, self.traversal
        found: list[int] = []
        for n in live:
            for m in self._greedy_next(n):
                if met.item(m) != traversal:
                    met[m] = traversal
                    found.append(m)
        return found

    def _unmet_successors(self, live: np.ndarray) -> np.ndarray:
        """The successors of the nodes' greedy rows not yet met by this traversal, now met."""
        st = self.stages
        if not len(live):
            return live
        if not self.finite and len(live) <= _SMALL_LAYER:  # a walk over kept successor lists
            return np.array(self._unmet_of(live.tolist()), dtype=np.int64)
        rows = self.best_rows(live)  # one gather of the layer's greedy entries
        chosen = rows >= 0
        rows = rows[chosen]
        g = self.states
        entries = ranges(g.e0.data[rows], g.entry_counts(rows))
        successors = g.next.data[entries].astype(np.int64)
        if self.finite:
            below = np.repeat(live[chosen] % self.stride - 1, g.entry_counts(rows))
            successors = successors * self.stride + below
        successors = sorted_unique(successors)
        if not self.finite:
            unmet = self._met.data[successors] != self.traversal
            self._met.data[successors[unmet]] = self.traversal
            return successors[unmet]
        slots = st.slots(successors)
        unmet = (st.flags[slots] & MARK) == 0
        st.flags[slots[unmet]] |= MARK
        return successors[unmet]

    # ------------------------------------------------------------------ result
    def result(self, planner: str, iterations: int, residual: float, threshold: float,
               seconds: float) -> SearchResult:
        """The generated nodes as an ArrayMDP (the root first: by state, and by steps to go
        from the most), their values (0 at terminal nodes) and the greedy policy."""
        st, g = self.stages, self.states
        keys, slots = st.windows()
        generated = (st.flags[slots] & GENERATED) != 0
        keys, slots = keys[generated], slots[generated]
        if self.finite:
            states, togo = np.divmod(keys, self.stride)
            order = np.lexsort((-togo, states))
            keys, slots, states, togo = keys[order], slots[order], states[order], togo[order]
        else:
            states, togo = keys, np.full(len(keys), INFINITE, dtype=np.int64)
        n = len(keys)
        index = np.full(st.capacity, -1, dtype=np.int64)
        index[slots] = np.arange(n)
        flags = st.flags[slots]
        expanded = (flags & EXPANDED) != 0
        counts = np.where(expanded, g.nrows.data[states], 0).astype(np.int64)
        rows, ne, entries, nxt = self._entries_of(states, togo if self.finite else None,
                                                    counts)
        mdp = ArrayMDP(np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
                       g.action.data[rows].astype(np.int32),
                       np.concatenate(([0], np.cumsum(ne))).astype(np.int64),
                       index[nxt].astype(np.int32), g.prob.data[entries].copy(),
                       g.reward.data[entries].copy(), tuple(self.model.action_names), 0,
                       self.goal.data[states].copy())
        values = st.value[slots].copy()
        values[(flags & TERMINAL) != 0] = 0.0
        best = st.best[slots].astype(np.int64)
        policy = np.full(n, -1, dtype=np.int64)
        chosen = (best >= 0) & expanded & (counts > 0)
        policy[chosen] = (np.cumsum(counts) - counts)[chosen] + best[chosen]
        q = bellman_backup(mdp, values, self.gamma)
        horizon = float(self.horizon) if self.finite else math.inf
        solution = Solution(values, q, policy.astype(np.int32), iterations, residual,
                            self.gamma, horizon)
        stats = SearchStats(planner, self.heuristic_name, self.expanded_states, self.rows.n,
                            self.n_nodes, iterations, self.backups, residual, threshold,
                            seconds, held=self.memory.held)
        return SearchResult(mdp, solution, self.rows.data[states].copy(), togo.copy(), stats)


_SMALL_LAYER = 48
"""Greedy-graph layers up to this many nodes are walked in Python over kept lists of their
greedy successors, larger ones in numpy (a numpy call costs about as much as following 50
lists), for an infinite horizon; a finite one's nodes (s, t) rarely meet again at the same t,
so lists kept for them would be built for one use: numpy walks every layer."""


def check_epsilon(epsilon: float) -> None:
    if epsilon <= 0:
        raise PlanningError(f"epsilon must be positive, not {epsilon}")
