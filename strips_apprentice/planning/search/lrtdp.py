"""Labeled RTDP (Bonet and Geffner 2003) on the explicit graph."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.planning.backup import stopping_threshold
from strips_apprentice.planning.heuristics import Heuristic
from strips_apprentice.planning.search.arrays import EXPANDED, TERMINAL
from strips_apprentice.planning.search.graph import Search, SearchResult, check_epsilon
from strips_apprentice.planning.search.maxprob import is_maxprob, maxprob_search
from strips_apprentice.planning.search.models import SearchModel, heuristic_name, heuristic_of


def lrtdp(model: SearchModel, gamma: float, horizon: float = math.inf, epsilon: float = 1e-6,
          heuristic: Heuristic | str = "hmax", dead_end_penalty: float | None = None,
          max_states: int = 2_000_000, max_iterations: int = 10_000_000,
          rng: np.random.Generator | None = None, max_memory: int | None = None
          ) -> SearchResult:
    """Labeled RTDP (Bonet and Geffner 2003): greedy trials from the root, outcomes drawn from
    ``rng``, each followed by CheckSolved on its nodes in reverse; a node is labeled solved when
    every node of its greedy graph has residual below the threshold. Stops when the root is
    solved. A trial also ends where it meets a node it already visited (a dead end's self-loop
    would otherwise never end it); the labels alone decide convergence. ``rng`` is read in
    blocks (:class:`_Draws`): the trials are those of one draw at a time, and the generator
    ends advanced past the draws used, to the end of the last block."""
    check_epsilon(epsilon)
    distance = heuristic_of(model, heuristic)
    if is_maxprob(model, gamma, horizon):
        return maxprob_search(lrtdp, model, epsilon, dead_end_penalty, max_states, rng,
                              max_memory)
    start = time.perf_counter()
    draws = _Draws(rng if rng is not None else np.random.default_rng(0))
    s = Search(model, gamma, horizon, distance, dead_end_penalty, max_states, max_memory,
               heuristic_name=heuristic_name(heuristic))
    threshold = stopping_threshold(gamma, horizon, epsilon)
    labels = _Labels(s, threshold)
    trials = 0
    while s.root not in labels.solved:
        trials += 1
        if trials > max_iterations:
            raise PlanningError(f"LRTDP did not converge in {max_iterations} trials")
        visited = labels.trial(draws)
        while visited:
            if not labels.check_solved(visited.pop()):
                break
    for node in labels.pending:  # marked as a single expansion would have: value 0, terminal
        s.mark_dead_one(node)
    residual = 0.0
    layers, _ = s.greedy_graph()
    if layers:
        nodes = np.concatenate(layers)
        new, _ = s.backup(nodes)
        residual = float(np.max(np.abs(new - s.values_of(nodes))))
    return s.result("lrtdp", trials, residual, threshold, time.perf_counter() - start)


BATCH = 64
"""States expanded in one call at most (:meth:`_Labels.expand_with`): a call for one state
costs about 500 us (IPPC-2006 blocksworld p01), and each state more in it some 60 us."""
FRINGE_LOOK = 128
"""Nodes of the fringe looked at per expansion, newest first (:meth:`_Labels.expand_with`)."""
FRINGE_KEPT = 1 << 14
"""Nodes the fringe keeps (the oldest dropped first)."""
SMALL_BATCH = 8
"""Batches up to this many nodes get their greedy rows (for the fringe) from single-node
backups in Python, larger ones from the array backup."""


DRAW_BLOCK = 4096
"""Uniform draws LRTDP takes from its generator at a time (:class:`_Draws`)."""


class _Draws:
    """``rng.random()`` draws taken :data:`DRAW_BLOCK` at a time: the same numbers in the same
    order (the bit generator's stream is the same whether read one or many at a time), a tenth
    of the cost. The generator ends advanced to the end of the last block taken."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.block: list[float] = []
        self.at = 0

    def next(self) -> float:
        if self.at == len(self.block):
            self.block, self.at = self.rng.random(DRAW_BLOCK).tolist(), 0
        self.at += 1
        return self.block[self.at - 1]


class _Labels:
    """The trials and the solved labels of LRTDP over the explicit graph ``s``."""

    def __init__(self, s: Search, threshold: float) -> None:
        self.s = s
        self.threshold = threshold
        self.solved: set[int] = set()
        self.pending: set[int] = set()
        """Dead ends expanded in a batch and not yet marked terminal (:meth:`prepare`)."""
        self.fringe: list[int] = []
        """Greedy successors of the nodes expanded so far, in the order found (some expanded
        since): the candidates to fill a batch, newest first."""

    def prepare(self, node: int, company: Callable[[], list[int]] = list) -> bool:
        """Expand if needed, with the unexpanded nodes among ``company()`` in the same call
        (:meth:`expand_with`); True if the node is terminal."""
        s = self.s
        flags = s.flags_one(node)
        if flags & TERMINAL:
            return True
        if not flags & EXPANDED:
            self.expand_with(node, company())
        if node in self.pending:
            self.pending.discard(node)
            s.mark_dead_one(node)
            return True
        return False

    def expand_with(self, node: int, company: list[int]) -> None:
        """Expand the node and, in the same call, up to :data:`BATCH` - 1 other unexpanded
        non-terminal nodes: first those of ``company`` (nodes LRTDP is about to meet), then
        the newest of ``fringe`` (nodes later trials may meet). One call for many states
        costs little more than one for a single state (the per-call numpy overhead of the
        successors, h_max and the graph's bookkeeping), and a trial meets its new nodes one
        after another: batches cut the calls, not the states met.

        Expanding changes no value, so the trials are those of one expansion per node met,
        seed for seed, provided a dead end found in a batch keeps its heuristic value and stays
        non-terminal (``pending``) until a trial or a CheckSolved meets it, as it would have
        been until then unexpanded. The greedy rows given to the batch (to find the fringe)
        are set again by LRTDP's own backup of a node before anything reads them."""
        s = self.s
        fringe = self.fringe
        take = fringe[-FRINGE_LOOK:]
        del fringe[-FRINGE_LOOK:]
        met = dict.fromkeys(company)
        met.update(dict.fromkeys(reversed(take)))
        met.pop(node, None)
        others = np.fromiter(met, dtype=np.int64, count=len(met))
        others = others[(s.flags_of(others) & (EXPANDED | TERMINAL)) == 0]
        if len(others) >= BATCH:  # those left out back on the fringe, the first newest
            fringe.extend(others[BATCH - 1:][::-1].tolist())
        batch = np.concatenate(([node], others[:BATCH - 1]))
        s.expand(batch, mark_dead=False)
        dead = s.without_rows(batch)
        if dead.any():
            self.pending.update(batch[dead].tolist())
        live = batch[~dead]
        if len(live) <= SMALL_BATCH:  # one by one in Python: a dozen numpy calls saved
            for n in live.tolist():
                s.set_best_one(n, s.backup_one(n)[1])
                fringe.extend(s.greedy_successors(n))
        else:
            _, rows = s.backup(live)
            s.set_best(live, rows)
            fringe.extend(s.row_successors(live, rows).tolist())
        if len(fringe) > FRINGE_KEPT:
            del fringe[:len(fringe) - FRINGE_KEPT]

    def residual_of(self, node: int) -> float:
        """The node's residual; its greedy row is refreshed (CheckSolved follows it)."""
        s = self.s
        value, row = s.backup_one(node)
        s.set_best_one(node, row)
        return abs(value - s.value_one(node))

    def trial(self, draws: _Draws) -> list[int]:
        """One greedy trial from the root, each node backed up on the way; the nodes visited."""
        s, solved = self.s, self.solved
        visited: list[int] = []
        on_trial: set[int] = set()
        node = s.root
        while node not in solved and node not in on_trial:  # a cycle ends the trial too
            visited.append(node)
            on_trial.add(node)
            if self.prepare(node, lambda: self.path_successors(visited)):
                break
            s.update_one(node)
            probs, _, nexts = s.rows_of(node)[s.best_one(node)]
            # the first outcome whose cumulative probability passes the draw
            u, total = draws.next() * sum(probs), 0.0
            pick = len(probs) - 1
            for i, p in enumerate(probs):
                total += p
                if total > u:
                    pick = i
                    break
            node = nexts[pick]
        return visited

    def path_successors(self, path: list[int]) -> list[int]:
        """The greedy successors of the nodes of a trial's path (the last one just met),
        deepest first: the outcomes later trials through the same nodes draw."""
        successors = self.s.greedy_successors
        return [m for n in reversed(path[:-1]) for m in successors(n)]

    def check_solved(self, node: int) -> bool:
        """CheckSolved (Bonet and Geffner 2003): label the node's greedy graph solved if every
        node of it has residual within the threshold, else back its nodes up in reverse."""
        s, solved = self.s, self.solved
        ok = True
        open_, closed, seen = [node], [], {node}
        while open_:
            n = open_.pop()
            closed.append(n)
            before = s.value_one(n)
            if self.prepare(n, lambda: open_):  # every node still open is prepared below
                # a dead end met just now drops from h to 0: the residuals computed from h
                # (its predecessors' here) are stale, so it fails like a residual would
                if abs(s.value_one(n) - before) > self.threshold:
                    ok = False
                continue
            if self.residual_of(n) > self.threshold:
                ok = False
                continue
            for m in s.greedy_successors(n):
                if m not in solved and m not in seen:
                    seen.add(m)
                    open_.append(m)
        if ok:
            solved.update(closed)
        else:
            for n in reversed(closed):
                if not s.flags_one(n) & TERMINAL:
                    s.update_one(n)
        return ok
