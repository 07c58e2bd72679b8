"""ILAO* (Hansen and Zilberstein 2001) on the explicit graph, batched."""

from __future__ import annotations

import math
import time

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.mdp import MatVec
from strips_apprentice.planning.backup import stopping_threshold
from strips_apprentice.planning.heuristics import Heuristic
from strips_apprentice.planning.search.graph import Search, SearchResult, check_epsilon, first_best
from strips_apprentice.planning.search.maxprob import is_maxprob, maxprob_search
from strips_apprentice.planning.search.models import SearchModel, heuristic_name, heuristic_of


def ilao(model: SearchModel, gamma: float, horizon: float = math.inf, epsilon: float = 1e-6,
         heuristic: Heuristic | str = "hmax", dead_end_penalty: float | None = None,
         max_states: int = 2_000_000, max_iterations: int = 1_000_000,
         max_memory: int | None = None) -> SearchResult:
    """ILAO* (Hansen and Zilberstein 2001), batched: every iteration expands all the tips of the
    greedy graph at once, then backs its nodes up: layer by layer from the deepest for a finite
    horizon (the depth-first post-order of ILAO*, by breadth-first layers), all at once and
    :data:`LAO_SWEEPS` times for an infinite one (cheaper per iteration than the layers' many
    small calls, which pays even though it takes more iterations). When the greedy graph has
    no tips left, value iteration runs on it (one sub-matrix) until its residual is below the
    threshold; the search stops when a residual check finds the greedy graph unchanged and the
    residual below the threshold (module docstring). An SSP whose only reward is on entering
    the goal goes to :func:`maxprob_search`. ``heuristic``: a distance, or the name of one of
    the model's (:func:`heuristic_of`). Deterministic: no generator."""
    check_epsilon(epsilon)
    distance = heuristic_of(model, heuristic)
    if is_maxprob(model, gamma, horizon):
        return maxprob_search(ilao, model, epsilon, dead_end_penalty, max_states, None,
                              max_memory)
    start = time.perf_counter()
    s = Search(model, gamma, horizon, distance, dead_end_penalty, max_states, max_memory,
               heuristic_name=heuristic_name(heuristic))
    threshold = stopping_threshold(gamma, horizon, epsilon)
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


LAO_SWEEPS = 2
"""Backups of the whole greedy graph per infinite-horizon iteration (each iteration expands
every tip of the greedy graph in one batch; IPPC-2006 blocksworld p01: 1,062 iterations,
5,501 states expanded, about 0.6 s CPU; expanding only the shallowest layer of tips took
1,868 iterations and 0.9 s, expanding through new tips 2 or 3 layers deep no better)."""


def _within(s: Search, nodes: np.ndarray) -> bool:
    """Whether the current greedy graph is closed (no tips) and lies inside ``nodes``."""
    layers, tips = s.greedy_graph()
    if len(tips):
        return False
    st = s.stages
    inside = np.zeros(st.capacity, dtype=bool)
    inside[st.slots(nodes)] = True
    return all(inside[st.slots(layer)].all() for layer in layers)


def _solve_within(s: Search, nodes: np.ndarray, threshold: float,
                  max_sweeps: int = 100_000) -> float:
    """Value iteration restricted to ``nodes`` (values elsewhere fixed) until the residual is
    below the threshold or the greedy rows leave ``nodes``; the last sweep's residual."""
    g, st = s.states, s.stages
    slots, _, counts, rows, ne, entries, nxt = s.entries(nodes)
    local = np.full(st.capacity, -1, dtype=np.int64)
    local[slots] = np.arange(len(nodes))
    inside = local[nxt] >= 0
    entry_row = np.repeat(np.arange(len(rows)), ne)
    prob = g.prob.data[entries]
    outside_value = np.where(inside, 0.0, st.value[nxt])
    fixed = np.bincount(entry_row, weights=prob * (g.reward.data[entries]
                                                   + s.gamma * outside_value),
                        minlength=len(rows))
    data, columns = np.where(inside, prob, 0.0), np.maximum(local[nxt], 0)
    pointers = np.concatenate(([0], np.cumsum(ne)))

    def csr() -> object:
        import scipy.sparse as sp  # imported where the work pays it (MatVec)

        return sp.csr_matrix((data, columns, pointers), shape=(len(rows), len(nodes)))

    product = MatVec(data, columns, pointers, csr)
    starts = np.cumsum(counts) - counts
    values = st.value[slots].copy()
    residual = math.inf
    for sweep in range(max_sweeps):
        q = fixed + s.gamma * product(values)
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
    st.value[slots] = values
    s.set_best(nodes, first_best(q, counts, rows)[1])
    return residual


def _greedy_inside(s: Search, nodes: np.ndarray, q: np.ndarray, rows: np.ndarray,
                   counts: np.ndarray) -> bool:
    """Whether the greedy rows for ``q`` keep the root's greedy graph inside ``nodes``."""
    saved = s.best_rows(nodes)
    s.set_best(nodes, first_best(q, counts, rows)[1])
    inside = _within(s, nodes)
    s.set_best(nodes, saved)
    return inside
