"""Heuristic search from s0: ILAO* and LRTDP over states grounded lazily.

Only the states the search reaches are ever generated, through a :class:`SearchModel` (a ground
task's :class:`~strips_apprentice.grounding.successors.Successors`, or any ArrayMDP). The search
runs over *nodes*: a state for an infinite horizon (discounted, or an SSP with gamma = 1), a pair
(state, steps to go) for a finite one, whose values are V_t(s) with V_0 = 0 (the graph is then
acyclic and its backups exact). Values start at an admissible heuristic (an upper bound on V*,
:mod:`strips_apprentice.planning.heuristics`), and backups keep them upper bounds.

Convergence (both planners). Let r be the Bellman residual ``max |BV - V|`` over the nodes
reachable from s0 under the greedy policy pi (all of them expanded). The search stops when
r <= threshold, the same threshold value iteration uses: ``epsilon (1 - gamma) / (2 gamma)``
for gamma < 1, ``epsilon`` for an SSP, 0 for a finite horizon (where backups in reverse
topological order are exact). Since V >= V* (admissible start, monotone backups),
``V*(s) - V_pi(s) <= V(s) - V_pi(s) <= r / (1 - gamma)`` for gamma < 1 (so pi is epsilon/2-
optimal at the discounted threshold), and for an SSP ``<= r N_pi(s)`` with N_pi(s) the expected
number of steps of pi from s to the goal (or to giving up, under the dead-end penalty), when pi is
proper. LRTDP measures the residual of a node when it labels it solved (Bonet and Geffner 2003).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from strips_apprentice.errors import GroundingError, PlanningError
from strips_apprentice.grounding.budget import MemoryBudget
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.reachability import STUCK
from strips_apprentice.grounding.successors import Expansion, Successors
from strips_apprentice.planning.backup import Solution, bellman_backup
from strips_apprentice.planning.heuristics import GoalCount, HMax, RewardBounds, value_bound

INFINITE = -1
"""Steps to go of a node of an infinite-horizon search."""


class SearchModel(Protocol):
    """What the search needs to know of a problem: states are rows of ``n_words`` words."""

    n_words: int
    initial_state: np.ndarray
    action_names: tuple[str, ...]
    bounds: RewardBounds
    goal_reward_only: bool
    """Whether the only reward is a constant ``goal_reward`` > 0 on entering the goal."""
    goal_reward: float

    def is_goal(self, rows: np.ndarray) -> np.ndarray: ...

    def expand(self, rows: np.ndarray) -> Expansion: ...

    def distance(self, name: str, rows: np.ndarray) -> np.ndarray:
        """Heuristic ``name``'s lower bound on the transitions to the goal (inf: unreachable);
        :data:`GUIDE`'s estimate of them (no bound)."""
        ...


def _blind(goal: np.ndarray) -> np.ndarray:
    return np.where(goal, 0.0, 1.0)


class TaskModel:
    """A ground task searched through :class:`Successors`; ``hmax`` and ``blind`` distances."""

    def __init__(self, successors: Successors) -> None:
        self.successors = successors
        task = successors.task
        self.n_words = task.n_words
        self.initial_state = task.initial_state
        self.action_names = successors.action_names
        best = -math.inf if not task.step_reward else 0.0  # the dead ends' self-loop pays 0
        for action in task.actions:
            best = max(best, action.max_reward())
        best = 0.0 if math.isinf(best) else best
        step = task.step_reward + best
        self.bounds = RewardBounds(step, step + task.goal_reward)
        self.goal_reward_only = (task.step_reward == 0 and task.goal_reward > 0 and all(
            change.reward == 0 for action in task.actions for change in action.changes()))
        self.goal_reward = task.goal_reward
        self._hmax: HMax | None = None
        self._guide: GoalCount | None = None

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.successors.is_goal(rows)

    def expand(self, rows: np.ndarray) -> Expansion:
        return self.successors.expand(rows)

    def distance(self, name: str, rows: np.ndarray) -> np.ndarray:
        if name == "blind":
            return _blind(self.is_goal(rows))
        if name == GUIDE:
            if self._guide is None:
                self._guide = GoalCount(self.successors.task)
            return GUIDE_WEIGHT * self._guide.steps(rows)
        if self._hmax is None:
            self._hmax = HMax(self.successors.task)
        return self._hmax.steps(rows)


class ArrayModel:
    """Any :class:`ArrayMDP` as a search model: a state row is the state's id. Its terminal
    states are the "goal" of the heuristics (nothing is paid after them), and ``hmax`` is the
    exact distance in the all-outcomes determinization (a backward breadth-first search)."""

    def __init__(self, mdp: ArrayMDP) -> None:
        self.mdp = mdp
        self.n_words = 1
        self.initial_state = np.array([mdp.initial_state], dtype=np.uint64)
        self.action_names = mdp.action_names
        entering = mdp.terminal[mdp.next_state]
        step = mdp.reward[~entering].max(initial=-math.inf)
        goal = mdp.reward[entering].max(initial=-math.inf)
        self.bounds = RewardBounds(0.0 if math.isinf(step) else float(step),
                                   0.0 if math.isinf(goal) else float(goal))
        entry_rewards = np.unique(mdp.reward[entering])
        self.goal_reward = float(entry_rewards[0]) if len(entry_rewards) == 1 else 0.0
        self.goal_reward_only = self.goal_reward > 0 and not mdp.reward[~entering].any()
        self._distance: np.ndarray | None = None

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.mdp.terminal[rows[:, 0].astype(np.int64)]

    def expand(self, rows: np.ndarray) -> Expansion:
        mdp = self.mdp
        states = rows[:, 0].astype(np.int64)
        counts = mdp.state_ptr[states + 1] - mdp.state_ptr[states]
        r = _ranges(mdp.state_ptr[states], counts)
        e = _ranges(mdp.row_ptr[r], mdp.row_ptr[r + 1] - mdp.row_ptr[r])
        ne = mdp.row_ptr[r + 1] - mdp.row_ptr[r]
        return Expansion(np.repeat(np.arange(len(states)), counts), mdp.row_action[r],
                         np.concatenate(([0], np.cumsum(ne))).astype(np.int64),
                         mdp.next_state[e].astype(np.uint64)[:, None], mdp.probability[e],
                         mdp.reward[e])

    def distance(self, name: str, rows: np.ndarray) -> np.ndarray:
        if name == "blind":
            return _blind(self.is_goal(rows))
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
            sources = np.unique(entry_state[frontier[mdp.next_state]])
            sources = sources[np.isinf(dist[sources])]
            dist[sources] = level
            frontier = np.zeros(mdp.n_states, dtype=bool)
            frontier[sources] = True
        return dist


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The concatenation of ``arange(starts[i], starts[i] + counts[i])`` (int64 arrays)."""
    ends = counts.cumsum()
    total = int(ends[-1]) if len(ends) else 0
    return (starts - ends + counts).repeat(counts) + np.arange(total)


def _first_best(q: np.ndarray, counts: np.ndarray, rows: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Per segment of ``counts`` rows of ``q``: the maximum and the first row attaining it."""
    starts = np.cumsum(counts) - counts
    best_q = np.maximum.reduceat(q, starts)
    hit = np.flatnonzero(q >= np.repeat(best_q, counts))
    owner = np.repeat(np.arange(len(counts)), counts)[hit]
    first = np.ones(len(hit), dtype=bool)
    first[1:] = owner[1:] != owner[:-1]
    return best_q, rows[hit[first]]


class _Memory:
    """The bytes a search holds, checked against a :class:`MemoryBudget` before it grows: the
    capacity of its arrays, and an estimate of its Python objects (the state and node keys'
    dict entries and the greedy successor lists, :data:`_PY_BYTES_PER_STATE` and
    :data:`_PY_BYTES_PER_NODE`)."""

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


_PY_BYTES_PER_STATE = 150
"""A generated state's entry in a dict of keys, with its key and value (measured with
tracemalloc: 116 B for one-word state rows, 141 B for two-word ones); a finite horizon's node
keys are counted the same."""
_PY_BYTES_PER_NODE = 220
"""A node's greedy successor list (measured: 224 B for a list of 4 successor ids)."""
_ENTRIES_KEPT = 1 << 16
"""Entries of the rows that :meth:`_Search.rows_of` keeps as Python lists (100 to 250 B each
with their rows' lists: some 15 MiB at most)."""


class _Grow:
    """An appendable numpy array (capacity doubling), its growth counted in ``memory``."""

    def __init__(self, dtype: type | np.dtype, width: int | None = None, fill: float = 0,
                 memory: _Memory | None = None) -> None:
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


class _Store:
    """Rows and entries of expanded owners (states or nodes), each owner's rows contiguous."""

    def __init__(self, memory: _Memory | None = None) -> None:
        self.row0 = _Grow(np.int64, fill=-1, memory=memory)   # per owner; -1: not expanded
        self.nrows = _Grow(np.int64, memory=memory)
        self.action = _Grow(np.int32, memory=memory)          # per row
        self.e0 = _Grow(np.int64, memory=memory)
        self.ne = _Grow(np.int64, memory=memory)
        self.next = _Grow(np.int64, memory=memory)            # per entry
        self.prob = _Grow(np.float64, memory=memory)
        self.reward = _Grow(np.float64, memory=memory)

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


@dataclass(frozen=True)
class SearchStats:
    """``states_expanded``: states whose successors were generated; ``states_generated``:
    states seen at all; ``nodes``: search nodes (= states for infinite horizons)."""

    planner: str
    heuristic: str
    states_expanded: int
    states_generated: int
    nodes: int
    nodes_expanded: int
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


class _Search:
    """The explicit graph shared by the planners: states, nodes, values and greedy rows."""

    def __init__(self, model: SearchModel, gamma: float, horizon: float, heuristic: str,
                 penalty: float | None, max_states: int, max_memory: int | None = None) -> None:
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
        self.max_states = max_states
        self.memory = memory = _Memory(MemoryBudget(max_memory))
        self.keys: dict[object, int] = {}
        self.rows = _Grow(np.uint64, model.n_words, memory=memory)
        memory.generated = lambda: self.rows.n
        self.goal = _Grow(np.bool_, memory=memory)
        self.dist = _Grow(np.float64, memory=memory)
        self.states = _Store(memory)
        # nodes: in the infinite case node i is state i and ``self.nodes`` is ``self.states``
        self.node_keys: dict[int, int] = {}
        self.node_state = _Grow(np.int64, memory=memory)
        self.node_togo = _Grow(np.int64, memory=memory)
        self.value = _Grow(np.float64, memory=memory)
        self.best = _Grow(np.int64, fill=-1, memory=memory)
        self.greedy_next: list[list[int]] = []  # per node: the successors of its greedy row
        self._rows: dict[int, tuple[int, list[tuple[list[float], list[float], list[int]]]]] = {}
        self._rows_entries = 0
        self.mark = _Grow(np.int64, fill=-1, memory=memory)  # per node: the last traversal
        self.epoch = 0
        self.terminal = _Grow(np.bool_, memory=memory)
        self.nodes = self.states if not self.finite else _Store(memory)
        self.horizon = int(horizon) if self.finite else INFINITE
        self.expanded_states = 0
        self.expanded_nodes = 0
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
            self.memory.grow(len(fresh) * _PY_BYTES_PER_STATE)
            self.keys.update(fresh)
            new_rows = rows[first]
            self.rows.extend(new_rows)
            self.goal.extend(self.model.is_goal(new_rows))
            self.dist.extend(self.model.distance(self.heuristic, new_rows))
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
            self.memory.grow(len(fresh) * _PY_BYTES_PER_STATE)
            self.node_keys.update(fresh)
            self._new_nodes(states[first], togo[first])
            self.nodes.grow_owners(self.value.n)
        return ids

    def _new_nodes(self, states: np.ndarray, togo: np.ndarray) -> None:
        self.memory.grow(len(states) * _PY_BYTES_PER_NODE)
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

    def is_expanded(self, nodes: np.ndarray) -> np.ndarray:
        return self.nodes.row0.data[nodes] >= 0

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
            rows = _ranges(st.row0.data[states], counts)
            entries = _ranges(st.e0.data[rows], st.ne.data[rows])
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
        self.expanded_nodes += len(nodes)
        # a dead end without rows is terminal: it earns nothing more, whatever h said
        dead = nodes[self.nodes.nrows.data[nodes] == 0]
        self.value.data[dead] = 0.0
        self.terminal.data[dead] = True

    # ------------------------------------------------------------------ backups
    def backup(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """max_a Q(n, a) and the first best row of each expanded node with rows."""
        g = self.nodes
        counts = g.nrows.data[nodes]
        rows = _ranges(g.row0.data[nodes], counts)
        ne = g.ne.data[rows]
        entries = _ranges(g.e0.data[rows], ne)
        contrib = g.prob.data[entries] * (g.reward.data[entries]
                                          + self.gamma * self.value.data[g.next.data[entries]])
        q = np.add.reduceat(contrib, np.cumsum(ne) - ne)
        best_q, best_row = _first_best(q, counts, rows)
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
        lists, built on first use and kept for at most :data:`_ENTRIES_KEPT` entries in all
        (then all dropped and rebuilt as they are met again: the trials keep returning to a
        few nodes)."""
        cached = self._rows.get(node)
        if cached is None:
            if self._rows_entries >= _ENTRIES_KEPT:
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
                nxt_arr = np.unique(g.next.data[_ranges(g.e0.data[rows], g.ne.data[rows])])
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
        rows = _ranges(np.where(expanded, g.row0.data[:n], 0), counts)
        ne = g.ne.data[rows]
        entries = _ranges(g.e0.data[rows], ne)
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
        stats = SearchStats(planner, self.heuristic, self.expanded_states, self.rows.n, n,
                            self.expanded_nodes, iterations, self.backups, residual, threshold,
                            seconds)
        return SearchResult(mdp, solution, self.rows.data[states].copy(),
                            self.node_togo.data[:n].copy(), stats)


def search_threshold(gamma: float, horizon: float, epsilon: float) -> float:
    """The residual at which the search stops: value iteration's (see the module docstring)."""
    if not math.isinf(horizon):
        return 0.0
    if gamma == 1:
        return epsilon
    return epsilon * (1 - gamma) / (2 * gamma) if gamma > 0 else 0.0


def _check(epsilon: float, heuristic: str) -> None:
    if epsilon <= 0:
        raise PlanningError(f"epsilon must be positive, not {epsilon}")
    if heuristic not in HEURISTICS and heuristic != GUIDE:
        raise PlanningError(f"unknown heuristic '{heuristic}'; choose one of "
                            f"{', '.join(HEURISTICS)}")


def ilao(model: SearchModel, gamma: float, horizon: float = math.inf, epsilon: float = 1e-6,
         heuristic: str = "hmax", dead_end_penalty: float | None = None,
         max_states: int = 2_000_000, max_iterations: int = 1_000_000,
         rng: np.random.Generator | None = None, max_memory: int | None = None
         ) -> SearchResult:
    """ILAO* (Hansen and Zilberstein 2001), batched: every iteration expands all the tips of the
    greedy graph at once, then backs its nodes up: layer by layer from the deepest for a finite
    horizon (the depth-first post-order of ILAO*, by breadth-first layers), all at once and
    :data:`LAO_SWEEPS` times for an infinite one (cheaper per iteration than the layers' many
    small calls, which pays even though it takes more iterations). When the greedy graph has
    no tips left, value iteration runs on it (one sub-matrix) until its residual is below the
    threshold; the search stops when a residual check finds the greedy graph unchanged and the
    residual below the threshold (module docstring). An SSP whose only reward is on entering
    the goal goes to :func:`maxprob_search`. Deterministic: ``rng`` is accepted for a signature
    shared with :func:`lrtdp` and not used."""
    _check(epsilon, heuristic)
    if _is_maxprob(model, gamma, horizon):
        return maxprob_search(ilao, model, epsilon, dead_end_penalty, max_states, rng,
                              max_memory)
    start = time.perf_counter()
    s = _Search(model, gamma, horizon, heuristic, dead_end_penalty, max_states, max_memory)
    threshold = search_threshold(gamma, horizon, epsilon)
    residual = math.inf
    iterations = 0
    # finite: through fresh tips to the horizon (acyclic: 18 iterations, not 824, on the
    # shipped p4 with H = 100); infinite: the tips of the greedy graph, not through them (more
    # expands nearly all of IPPC-2006 blocksworld p01)
    lookahead = s.horizon + 1
    if s.is_terminal(np.array([s.root]))[0]:
        return s.result("lao", 0, 0.0, threshold, time.perf_counter() - start)
    while iterations < max_iterations:
        iterations += 1
        if s.finite:
            layers, tips = s.greedy_graph(expand=lookahead)
            if len(tips):  # deepest layer first: exact in one pass on the acyclic graph
                for layer in reversed(layers):
                    s.update(layer)
                continue
        else:  # every tip of the greedy graph in one batch, then sweeps over the whole graph
            layers, tips = s.greedy_graph()
            if len(tips):
                s.expand(tips)
                nodes = np.concatenate([*layers, tips[~s.is_terminal(tips)]])
                for _ in range(LAO_SWEEPS):
                    s.update(nodes)
                continue
        nodes = np.concatenate(layers)
        residual = _solve_within(s, nodes, threshold)
        if residual <= threshold and _within(s, nodes):
            break
    else:
        raise PlanningError(f"LAO* did not converge in {max_iterations} iterations")
    return s.result("lao", iterations, residual, threshold, time.perf_counter() - start)


_SMALL_LAYER = 48
"""Greedy-graph layers up to this many nodes are walked in Python, larger ones in numpy (a
numpy call costs about as much as following 50 cached successor lists)."""

LAO_SWEEPS = 2
"""Backups of the whole greedy graph per infinite-horizon iteration (each iteration expands
every tip of the greedy graph in one batch; IPPC-2006 blocksworld p01: 1,062 iterations,
5,501 states expanded, about 0.6 s CPU; expanding only the shallowest layer of tips took
1,868 iterations and 0.9 s, expanding through new tips 2 or 3 layers deep no better)."""


def _within(s: _Search, nodes: np.ndarray) -> bool:
    """Whether the current greedy graph is closed (no tips) and lies inside ``nodes``."""
    layers, tips = s.greedy_graph()
    if len(tips):
        return False
    inside = np.zeros(s.value.n, dtype=bool)
    inside[nodes] = True
    return all(inside[layer].all() for layer in layers)


def _solve_within(s: _Search, nodes: np.ndarray, threshold: float,
                  max_sweeps: int = 100_000) -> float:
    """Value iteration restricted to ``nodes`` (values elsewhere fixed) until the residual is
    below the threshold or the greedy rows leave ``nodes``; the last sweep's residual."""
    g = s.nodes
    counts = g.nrows.data[nodes]
    rows = _ranges(g.row0.data[nodes], counts)
    ne = g.ne.data[rows]
    entries = _ranges(g.e0.data[rows], ne)
    local = np.full(s.value.n, -1, dtype=np.int64)
    local[nodes] = np.arange(len(nodes))
    nxt = g.next.data[entries]
    inside = local[nxt] >= 0
    entry_row = np.repeat(np.arange(len(rows)), ne)
    prob = g.prob.data[entries]
    outside_value = np.where(inside, 0.0, s.value.data[nxt])
    fixed = np.bincount(entry_row, weights=prob * (g.reward.data[entries]
                                                   + s.gamma * outside_value),
                        minlength=len(rows))
    import scipy.sparse as sp  # imported when first needed: a fast start

    matrix = sp.csr_matrix((np.where(inside, prob, 0.0), (entry_row, np.maximum(local[nxt], 0))),
                           shape=(len(rows), len(nodes)))
    starts = np.cumsum(counts) - counts
    values = s.value.data[nodes].copy()
    residual = math.inf
    for sweep in range(max_sweeps):
        q = fixed + s.gamma * (matrix @ values)
        new = np.maximum.reduceat(q, starts)
        if s.penalty is not None:
            new = np.maximum(new, -s.penalty)
        residual = float(np.max(np.abs(new - values)))
        values = new
        if residual <= threshold or (sweep % 64 == 63 and not _greedy_inside(s, nodes, q,
                                                                             rows, counts)):
            break
    s.backups += len(nodes) * (sweep + 1)
    # store V and the greedy rows of the last sweep (greedy with respect to the V before it)
    s.value.data[nodes] = values
    s.set_best(nodes, _first_best(q, counts, rows)[1])
    return residual


def _greedy_inside(s: _Search, nodes: np.ndarray, q: np.ndarray, rows: np.ndarray,
                   counts: np.ndarray) -> bool:
    """Whether the greedy rows for ``q`` keep the root's greedy graph inside ``nodes``."""
    saved = s.best.data[nodes].copy()
    s.set_best(nodes, _first_best(q, counts, rows)[1])
    inside = _within(s, nodes)
    s.set_best(nodes, saved)
    return inside


def lrtdp(model: SearchModel, gamma: float, horizon: float = math.inf, epsilon: float = 1e-6,
          heuristic: str = "hmax", dead_end_penalty: float | None = None,
          max_states: int = 2_000_000, max_iterations: int = 10_000_000,
          rng: np.random.Generator | None = None, max_memory: int | None = None
          ) -> SearchResult:
    """Labeled RTDP (Bonet and Geffner 2003): greedy trials from the root, outcomes drawn from
    ``rng``, each followed by CheckSolved on its nodes in reverse; a node is labeled solved when
    every node of its greedy graph has residual below the threshold. Stops when the root is
    solved. A trial also ends where it meets a node it already visited (a dead end's self-loop
    would otherwise never end it); the labels alone decide convergence."""
    _check(epsilon, heuristic)
    if _is_maxprob(model, gamma, horizon):
        return maxprob_search(lrtdp, model, epsilon, dead_end_penalty, max_states, rng,
                              max_memory)
    start = time.perf_counter()
    rng = rng if rng is not None else np.random.default_rng(0)
    s = _Search(model, gamma, horizon, heuristic, dead_end_penalty, max_states, max_memory)
    threshold = search_threshold(gamma, horizon, epsilon)
    solved: set[int] = set()
    trials = 0

    def terminal(node: int) -> bool:
        return bool(s.terminal.data[node])

    def prepare(node: int) -> bool:
        """Expand if needed; True if the node is terminal."""
        if s.terminal.data[node]:
            return True
        if s.nodes.row0.data[node] < 0:
            s.expand(np.array([node]))
        return terminal(node)

    def residual_of(node: int) -> float:
        """The node's residual; its greedy row is refreshed (CheckSolved follows it)."""
        value, row = s.backup_one(node)
        s.set_best_one(node, row)
        return abs(value - float(s.value.data[node]))

    def check_solved(node: int) -> bool:
        ok = True
        open_, closed, seen = [node], [], {node}
        while open_:
            n = open_.pop()
            closed.append(n)
            if prepare(n):
                continue
            if residual_of(n) > threshold:
                ok = False
                continue
            for m in s.greedy_next[n]:
                if m not in solved and m not in seen:
                    seen.add(m)
                    open_.append(m)
        if ok:
            solved.update(closed)
        else:
            for n in reversed(closed):
                if not terminal(n):
                    s.update_one(n)
        return ok

    while s.root not in solved:
        trials += 1
        if trials > max_iterations:
            raise PlanningError(f"LRTDP did not converge in {max_iterations} trials")
        visited: list[int] = []
        on_trial: set[int] = set()
        node = s.root
        while node not in solved and node not in on_trial:  # a cycle ends the trial too
            visited.append(node)
            on_trial.add(node)
            if prepare(node):
                break
            s.update_one(node)
            r0, rows = s.rows_of(node)
            probs, _, nexts = rows[int(s.best.data[node]) - r0]
            # the first outcome whose cumulative probability passes the draw
            u, total = rng.random() * sum(probs), 0.0
            pick = len(probs) - 1
            for i, p in enumerate(probs):
                total += p
                if total > u:
                    pick = i
                    break
            node = nexts[pick]
        while visited:
            if not check_solved(visited.pop()):
                break
    residual = 0.0
    layers, _ = s.greedy_graph()
    if layers:
        nodes = np.concatenate(layers)
        new, _ = s.backup(nodes)
        residual = float(np.max(np.abs(new - s.value.data[nodes])))
    return s.result("lrtdp", trials, residual, threshold, time.perf_counter() - start)


# ---------------------------------------------------------------------- goal probability
GUIDE = "goalcount"
"""The distance guiding the policy search of :func:`maxprob_search` (goal atoms missing)."""
GUIDE_WEIGHT = 8.0
"""Steps per missing goal atom in that guide: a tuning constant, not a bound (IPPC-2008
blocksworld p05 to epsilon 1e-3: weight 3 took 13.4 s, 5 took 1.1 s, 8 took 0.65 s and 118
states expanded; 1 and 2 did not finish in 2 minutes)."""
GOAL_ENTRY_STEPS = 1_000_000
"""Sweeps of the goal-probability evaluation at most (each one more step of the policy)."""


def _is_maxprob(model: SearchModel, gamma: float, horizon: float) -> bool:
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

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.model.is_goal(rows)

    def distance(self, name: str, rows: np.ndarray) -> np.ndarray:
        return self.model.distance(name, rows)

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
        gather = _ranges(old_ptr[:-1][order], counts[order])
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
    import scipy.sparse as sp  # imported when first needed: a fast start

    goal = mdp.goal if mdp.goal is not None else mdp.terminal
    acting = np.flatnonzero((policy >= 0) & ~goal)
    rows = policy[acting].astype(np.int64)
    counts = mdp.row_ptr[rows + 1] - mdp.row_ptr[rows]
    entries = _ranges(mdp.row_ptr[rows], counts)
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
    start = time.perf_counter()
    aux = planner(_StepCostModel(model), 1.0, math.inf, epsilon, GUIDE,
                  dead_end_penalty=dead_end_penalty, max_states=max_states, rng=rng,
                  max_memory=max_memory)
    goal_reward = model.goal_reward
    mdp = aux.mdp
    goal = mdp.goal if mdp.goal is not None else mdp.terminal
    probability, _, sweeps = goal_probability(mdp, aux.solution.policy,
                                              epsilon / goal_reward)
    values = np.where(goal, 0.0, goal_reward * probability)  # G is paid on entering
    distance = float(model.distance("hmax", model.initial_state[None, :])[0])
    upper = goal_reward if 0 < distance < math.inf else 0.0
    lower = float(values[mdp.initial_state])
    if upper - lower > epsilon:
        raise PlanningError(
            f"goal-probability search: the policy found reaches the goal with probability "
            f"{lower / goal_reward:.6g} (after {sweeps:,} steps), the bound is "
            f"{upper / goal_reward:.6g}; dead ends or a policy that gives up keep them apart: "
            "use --planner vi --dead-ends maxprob")
    explicit = ArrayMDP(mdp.state_ptr, mdp.row_action, mdp.row_ptr, mdp.next_state,
                        mdp.probability, np.where(goal[mdp.next_state], goal_reward, 0.0),
                        mdp.action_names, mdp.initial_state, mdp.goal)
    solution = Solution(values, bellman_backup(explicit, values, 1.0), aux.solution.policy,
                        aux.solution.iterations + sweeps, upper - lower, 1.0, math.inf,
                        goal_probability=probability)
    stats = dataclasses.replace(aux.stats, heuristic=f"{GUIDE} (then P_pi)",
                                residual=upper - lower, threshold=epsilon,
                                seconds=time.perf_counter() - start, bounds=(lower, upper))
    return SearchResult(explicit, solution, aux.states, aux.node_togo, stats)


SearchPlanner = Callable[..., SearchResult]
PLANNERS: dict[str, SearchPlanner] = {"lao": ilao, "lrtdp": lrtdp}
"""Heuristic-search planners by name (the CLI's ``--planner`` choices besides vi and auto)."""

HEURISTICS = ("hmax", "blind")
