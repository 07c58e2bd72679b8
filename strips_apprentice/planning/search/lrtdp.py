"""Labeled RTDP (Bonet and Geffner 2003) on the explicit graph."""

from __future__ import annotations

import math
import time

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
    would otherwise never end it); the labels alone decide convergence."""
    check_epsilon(epsilon)
    distance = heuristic_of(model, heuristic)
    if is_maxprob(model, gamma, horizon):
        return maxprob_search(lrtdp, model, epsilon, dead_end_penalty, max_states, rng,
                              max_memory)
    start = time.perf_counter()
    rng = rng if rng is not None else np.random.default_rng(0)
    s = Search(model, gamma, horizon, distance, dead_end_penalty, max_states, max_memory,
               heuristic_name=heuristic_name(heuristic))
    threshold = stopping_threshold(gamma, horizon, epsilon)
    labels = _Labels(s, threshold)
    trials = 0
    while s.root not in labels.solved:
        trials += 1
        if trials > max_iterations:
            raise PlanningError(f"LRTDP did not converge in {max_iterations} trials")
        visited = labels.trial(rng)
        while visited:
            if not labels.check_solved(visited.pop()):
                break
    residual = 0.0
    layers, _ = s.greedy_graph()
    if layers:
        nodes = np.concatenate(layers)
        new, _ = s.backup(nodes)
        residual = float(np.max(np.abs(new - s.values_of(nodes))))
    return s.result("lrtdp", trials, residual, threshold, time.perf_counter() - start)


class _Labels:
    """The trials and the solved labels of LRTDP over the explicit graph ``s``."""

    def __init__(self, s: Search, threshold: float) -> None:
        self.s = s
        self.threshold = threshold
        self.solved: set[int] = set()

    def prepare(self, node: int) -> bool:
        """Expand if needed; True if the node is terminal."""
        s = self.s
        flags = s.flags_one(node)
        if flags & TERMINAL:
            return True
        if not flags & EXPANDED:
            s.expand(np.array([node]))
            flags = s.flags_one(node)
        return bool(flags & TERMINAL)

    def residual_of(self, node: int) -> float:
        """The node's residual; its greedy row is refreshed (CheckSolved follows it)."""
        s = self.s
        value, row = s.backup_one(node)
        s.set_best_one(node, row)
        return abs(value - s.value_one(node))

    def trial(self, rng: np.random.Generator) -> list[int]:
        """One greedy trial from the root, each node backed up on the way; the nodes visited."""
        s, solved = self.s, self.solved
        visited: list[int] = []
        on_trial: set[int] = set()
        node = s.root
        while node not in solved and node not in on_trial:  # a cycle ends the trial too
            visited.append(node)
            on_trial.add(node)
            if self.prepare(node):
                break
            s.update_one(node)
            probs, _, nexts = s.rows_of(node)[s.best_one(node)]
            # the first outcome whose cumulative probability passes the draw
            u, total = rng.random() * sum(probs), 0.0
            pick = len(probs) - 1
            for i, p in enumerate(probs):
                total += p
                if total > u:
                    pick = i
                    break
            node = nexts[pick]
        return visited

    def check_solved(self, node: int) -> bool:
        """CheckSolved (Bonet and Geffner 2003): label the node's greedy graph solved if every
        node of it has residual within the threshold, else back its nodes up in reverse."""
        s, solved = self.s, self.solved
        ok = True
        open_, closed, seen = [node], [], {node}
        while open_:
            n = open_.pop()
            closed.append(n)
            if self.prepare(n):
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
