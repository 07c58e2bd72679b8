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
from strips_apprentice.planning.backup import Solution, bellman_backup, ranges
from strips_apprentice.planning.heuristics import Heuristic, value_bound
from strips_apprentice.planning.search.arrays import (
    ENTRIES_KEPT,
    PY_BYTES_PER_NODE,
    PY_BYTES_PER_STATE,
    Grow,
    Memory,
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
    """The explicit graph shared by the planners: states, nodes, values and greedy rows."""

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
        self.keys: dict[object, int] = {}
        self.rows = Grow(np.uint64, model.n_words, memory=memory)
        memory.generated = lambda: self.rows.n
        self.goal = Grow(np.bool_, memory=memory)
        self.dist = Grow(np.float64, memory=memory)
        self.states = Store(memory)
        # nodes: in the infinite case node i is state i and ``self.nodes`` is ``self.states``
        self.node_keys: dict[int, int] = {}
        self.node_state = Grow(np.int64, memory=memory)
        self.node_togo = Grow(np.int64, memory=memory)
        self.value = Grow(np.float64, memory=memory)
        self.best = Grow(np.int64, fill=-1, memory=memory)
        self.greedy_next: list[list[int]] = []  # per node: the successors of its greedy row
        self._rows: dict[int, tuple[int, list[tuple[list[float], list[float], list[int]]]]] = {}
        self._rows_entries = 0
        self.mark = Grow(np.int64, fill=-1, memory=memory)  # per node: the last traversal
        self.epoch = 0
        self.terminal = Grow(np.bool_, memory=memory)
        self.nodes = self.states if not self.finite else Store(memory)
        self.horizon = int(horizon) if self.finite else INFINITE
        self.expanded_states = 0
        self.backups = 0
        self.root = int(self.node_ids(self.state_ids(model.initial_state[None, :]),
                                      np.array([self.horizon]))[0])

    # ------------------------------------------------------------------ states and nodes
    def _key_list(self, rows: np.ndarray) -> list[Any]:
        if self.model.n_words == 1:
            return rows[:, 0].tolist()
        return np.ascontiguousarray(rows).view(
            np.dtype((np.void, 8 * self.model.n_words))).ravel().tolist()

    def state_ids(self, rows: np.ndarray) -> np.ndarray:
        """Ids of the state rows, registering new ones (goal flag and heuristic distance)."""
        keys = self._key_list(rows)
        get = self.keys.get
        ids = np.fromiter((get(k, -1) for k in keys), dtype=np.int64, count=len(keys))
        missing = np.flatnonzero(ids < 0)
        if len(missing):
            fresh: dict[object, int] = {}
            first = []
            for i in missing.tolist():
                k = keys[i]
                if k not in fresh:
                    fresh[k] = self.rows.n + len(fresh)
                    first.append(i)
                ids[i] = fresh[k]
            if self.rows.n + len(fresh) > self.max_states:
                raise GroundingError(
                    f"the search generated more than {self.max_states:,} states; raise "
                    "--max-states or use a better heuristic")
            self.memory.grow(len(fresh) * PY_BYTES_PER_STATE)
            self.keys.update(fresh)
            new_rows = rows[first]
            self.rows.extend(new_rows)
            self.goal.extend(self.model.is_goal(new_rows))
            self.dist.extend(self.heuristic.steps(new_rows))
            self.states.grow_owners(self.rows.n)
        return ids

    def node_ids(self, states: np.ndarray, togo: np.ndarray) -> np.ndarray:
        """Ids of the nodes (state, steps to go), creating new ones valued by the heuristic."""
        if not self.finite:
            added = np.arange(self.value.n, self.rows.n)
            if len(added):
                self._new_nodes(added, np.full(len(added), INFINITE))
            return states
        stride = self.horizon + 1
        keys = (states * stride + togo).tolist()
        get = self.node_keys.get
        ids = np.fromiter((get(k, -1) for k in keys), dtype=np.int64, count=len(keys))
        missing = np.flatnonzero(ids < 0)
        if len(missing):
            fresh: dict[int, int] = {}
            first = []
            for i in missing.tolist():
                k = keys[i]
                if k not in fresh:
                    fresh[k] = self.value.n + len(fresh)
                    first.append(i)
                ids[i] = fresh[k]
            self.memory.grow(len(fresh) * PY_BYTES_PER_STATE)
            self.node_keys.update(fresh)
            self._new_nodes(states[first], togo[first])
            self.nodes.grow_owners(self.value.n)
        return ids

    def _new_nodes(self, states: np.ndarray, togo: np.ndarray) -> None:
        self.memory.grow(len(states) * PY_BYTES_PER_NODE)
        self.node_state.extend(states)
        self.node_togo.extend(togo)
        steps_left = np.where(togo == INFINITE, math.inf, togo).astype(np.float64)
        h = value_bound(self.dist.data[states], steps_left, self.gamma, self.model.bounds,
                        self.penalty)
        self.value.extend(h)
        self.terminal.extend(self.goal.data[states] | (togo == 0))
        self.best.extend(np.full(len(states), -1))
        self.greedy_next.extend([] for _ in range(len(states)))
        self.mark.extend(np.full(len(states), -1))

    def is_terminal(self, nodes: np.ndarray) -> np.ndarray:
        """Goal nodes, nodes with no steps to go, and expanded nodes without rows."""
        return self.terminal.data[nodes]

    # ------------------------------------------------------------------ expansion
    def _expand_states(self, states: np.ndarray) -> None:
        states = np.unique(states)
        states = states[self.states.row0.data[states] < 0]
        if not len(states):
            return
        exp = self.model.expand(self.rows.data[states])
        nxt = self.state_ids(exp.next_rows)
        self.states.add(states, exp.row_state, exp.row_action, exp.row_ptr, nxt,
                        exp.probability, exp.reward)
        self.expanded_states += len(states)

    def expand(self, nodes: np.ndarray) -> None:
        """Generate the successors of the (unexpanded, non-terminal) nodes."""
        self._expand_states(self.node_state.data[nodes])
        if self.finite:
            st = self.states
            states = self.node_state.data[nodes]
            counts = st.nrows.data[states]
            rows = ranges(st.row0.data[states], counts)
            entries = ranges(st.e0.data[rows], st.ne.data[rows])
            row_ptr = np.concatenate(([0], np.cumsum(st.ne.data[rows])))
            owner_of_entry = np.repeat(np.repeat(np.arange(len(nodes)), counts),
                                       st.ne.data[rows])
            togo = self.node_togo.data[nodes][owner_of_entry] - 1
            nxt = self.node_ids(st.next.data[entries], togo)
            self.nodes.add(nodes, np.repeat(np.arange(len(nodes)), counts),
                           st.action.data[rows], row_ptr, nxt, st.prob.data[entries],
                           st.reward.data[entries])
        else:
            self.node_ids(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        # a dead end without rows is terminal: it earns nothing more, whatever h said
        dead = nodes[self.nodes.nrows.data[nodes] == 0]
        self.value.data[dead] = 0.0
        self.terminal.data[dead] = True

    # ------------------------------------------------------------------ backups
    def backup(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """max_a Q(n, a) and the first best row of each expanded node with rows."""
        g = self.nodes
        counts = g.nrows.data[nodes]
        rows = ranges(g.row0.data[nodes], counts)
        ne = g.ne.data[rows]
        entries = ranges(g.e0.data[rows], ne)
        contrib = g.prob.data[entries] * (g.reward.data[entries]
                                          + self.gamma * self.value.data[g.next.data[entries]])
        q = np.add.reduceat(contrib, np.cumsum(ne) - ne)
        best_q, best_row = first_best(q, counts, rows)
        if self.penalty is not None:
            best_q = np.maximum(best_q, -self.penalty)
        self.backups += len(nodes)
        return best_q, best_row

    def backup_one(self, node: int) -> tuple[float, int]:
        """:meth:`backup` of one expanded node with rows, in Python over the node's rows kept as
        lists (:meth:`rows_of`): LRTDP backs nodes up one at a time, and a dozen numpy calls on
        a few entries cost more than the sums themselves. The same sums in the same order as
        the array backup (rows of up to 8 entries, where numpy's pairwise sum is sequential)."""
        r0, rows = self.rows_of(node)
        value = self.value.data.item
        gamma = self.gamma
        best, best_row = -math.inf, -1
        for i, (probs, rewards, nexts) in enumerate(rows):
            q = 0.0
            for p, r, n in zip(probs, rewards, nexts):  # noqa: B905 - the same length
                q += p * (r + gamma * value(n))
            if q > best:  # the first best row, as argmax
                best, best_row = q, i
        if self.penalty is not None:
            best = max(best, -self.penalty)
        self.backups += 1
        return best, r0 + best_row

    def rows_of(self, node: int) -> tuple[int, list[tuple[list[float], list[float], list[int]]]]:
        """An expanded node's first row and its rows as (probabilities, rewards, next nodes)
        lists, built on first use and kept for at most :data:`ENTRIES_KEPT` entries in all
        (then all dropped and rebuilt as they are met again: the trials keep returning to a
        few nodes)."""
        cached = self._rows.get(node)
        if cached is None:
            if self._rows_entries >= ENTRIES_KEPT:
                self._rows.clear()
                self._rows_entries = 0
            g = self.nodes
            r0 = int(g.row0.data[node])
            r1 = r0 + int(g.nrows.data[node])
            lo = int(g.e0.data[r0])
            hi = int(g.e0.data[r1 - 1] + g.ne.data[r1 - 1])
            probs, rewards = g.prob.data[lo:hi].tolist(), g.reward.data[lo:hi].tolist()
            nexts = g.next.data[lo:hi].tolist()
            cuts = (g.e0.data[r0:r1] - lo).tolist() + [hi - lo]
            self._rows_entries += hi - lo
            cached = self._rows[node] = (r0, [
                (probs[a:b], rewards[a:b], nexts[a:b]) for a, b in itertools.pairwise(cuts)])
        return cached

    def update_one(self, node: int) -> float:
        """:meth:`update` of one node; the change."""
        value, row = self.backup_one(node)
        change = abs(value - float(self.value.data[node]))
        self.value.data[node] = value
        self.set_best_one(node, row)
        return change

    def set_best_one(self, node: int, row: int) -> None:
        """:meth:`set_best` of one node backed up by :meth:`backup_one` (its rows' lists)."""
        if int(self.best.data[node]) != row:
            self.best.data[node] = row
            r0, rows = self.rows_of(node)
            self.greedy_next[node] = list(rows[row - r0][2])

    def update(self, nodes: np.ndarray) -> float:
        """Back the nodes up in place; the largest change."""
        if not len(nodes):
            return 0.0
        new, best = self.backup(nodes)
        change = float(np.max(np.abs(new - self.value.data[nodes])))
        self.value.data[nodes] = new
        self.set_best(nodes, best)
        return change

    def set_best(self, nodes: np.ndarray, rows: np.ndarray) -> None:
        """Make ``rows`` the greedy rows of ``nodes``, refreshing their greedy successor lists
        (the traversals below walk those lists in Python: the greedy graph is small, and numpy
        calls on a few dozen nodes cost more than the work)."""
        changed = np.flatnonzero(self.best.data[nodes] != rows)
        if not len(changed):
            return
        nodes, rows = nodes[changed], rows[changed]
        self.best.data[nodes] = rows
        g = self.nodes
        lo = g.e0.data[rows]
        hi = lo + g.ne.data[rows]
        nxt = g.next.data
        greedy_next = self.greedy_next
        for node, row, a, b in zip(nodes.tolist(), rows.tolist(), lo.tolist(), hi.tolist(),
                                   strict=True):
            greedy_next[node] = nxt[a:b].tolist() if row >= 0 else []

    def greedy_graph(self, expand: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
        """Breadth-first layers of the nodes reachable from the root under the greedy rows
        (expanded non-terminal nodes only) and the unexpanded non-terminal nodes met (tips).
        With ``expand`` > 0 the tips met are expanded and backed up on the way, and the
        traversal goes on through their greedy rows for ``expand - 1`` more layers of tips:
        the tips returned are those expanded."""
        g = self.nodes
        greedy_next = self.greedy_next
        self.epoch += 1
        epoch, mark = self.epoch, self.mark.data
        mark[self.root] = epoch
        frontier = np.array([self.root], dtype=np.int64)
        layers: list[np.ndarray] = []
        tips: list[np.ndarray] = []
        while len(frontier):
            terminal, row0 = self.terminal.data, g.row0.data
            live = frontier[~terminal[frontier]]
            fresh = live[row0[live] < 0]
            if len(fresh):
                tips.append(fresh)
                if expand:
                    expand -= 1
                    self.expand(fresh)
                    self.update(fresh[~self.terminal.data[fresh]])
                    live = live[~self.terminal.data[live]]
                    mark = self.mark.data  # the expansion may have grown it
                else:
                    live = live[g.row0.data[live] >= 0]
            if len(live):
                layers.append(live)
            if len(live) <= _SMALL_LAYER:  # a Python walk over the cached lists
                nxt = []
                for n in live.tolist():
                    for m in greedy_next[n]:
                        if mark[m] != epoch:
                            mark[m] = epoch
                            nxt.append(m)
                frontier = np.array(nxt, dtype=np.int64)
            else:  # one gather of the layer's greedy entries
                rows = self.best.data[live]
                nxt_arr = np.unique(g.next.data[ranges(g.e0.data[rows], g.ne.data[rows])])
                frontier = nxt_arr[mark[nxt_arr] != epoch]
                mark[frontier] = epoch
        return layers, np.concatenate(tips) if tips else np.zeros(0, dtype=np.int64)

    # ------------------------------------------------------------------ result
    def result(self, planner: str, iterations: int, residual: float, threshold: float,
               seconds: float) -> SearchResult:
        g = self.nodes
        n = self.value.n
        g.grow_owners(n)
        expanded = g.row0.data[:n] >= 0
        counts = np.where(expanded, g.nrows.data[:n], 0)
        rows = ranges(np.where(expanded, g.row0.data[:n], 0), counts)
        ne = g.ne.data[rows]
        entries = ranges(g.e0.data[rows], ne)
        new_row = np.full(g.action.n, -1, dtype=np.int64)
        new_row[rows] = np.arange(len(rows))
        states = self.node_state.data[:n]
        mdp = ArrayMDP(np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
                       g.action.data[rows].astype(np.int32),
                       np.concatenate(([0], np.cumsum(ne))).astype(np.int64),
                       g.next.data[entries].astype(np.int32), g.prob.data[entries].copy(),
                       g.reward.data[entries].copy(), tuple(self.model.action_names), 0,
                       self.goal.data[states].copy())
        values = self.value.data[:n].copy()
        values[self.is_terminal(np.arange(n))] = 0.0
        best = self.best.data[:n]
        policy = np.full(n, -1, dtype=np.int64)
        chosen = (best >= 0) & expanded & (counts > 0)
        policy[chosen] = new_row[best[chosen]]
        q = bellman_backup(mdp, values, self.gamma)
        horizon = float(self.horizon) if self.finite else math.inf
        solution = Solution(values, q, policy.astype(np.int32), iterations, residual,
                            self.gamma, horizon)
        stats = SearchStats(planner, self.heuristic_name, self.expanded_states, self.rows.n, n,
                            iterations, self.backups, residual, threshold,
                            seconds)
        return SearchResult(mdp, solution, self.rows.data[states].copy(),
                            self.node_togo.data[:n].copy(), stats)


_SMALL_LAYER = 48
"""Greedy-graph layers up to this many nodes are walked in Python, larger ones in numpy (a
numpy call costs about as much as following 50 cached successor lists)."""


def check_epsilon(epsilon: float) -> None:
    if epsilon <= 0:
        raise PlanningError(f"epsilon must be positive, not {epsilon}")
