"""Heuristic search from s0: ILAO* and LRTDP over states grounded lazily.

Only the states the search reaches are ever generated, through a :class:`SearchModel` (a ground
task's :class:`~strips_apprentice.grounding.successors.Successors`, or any ArrayMDP). The search
runs over *nodes*: a state for an infinite horizon (discounted, or an SSP with gamma = 1), a pair
(state, steps to go) for a finite one, whose values are V_t(s) with V_0 = 0 (the graph is then
acyclic and its backups exact). Values start at an admissible heuristic (an upper bound on V*,
:mod:`strips_apprentice.planning.heuristics`), and backups keep them upper bounds.

Convergence (both planners). Let r be the Bellman residual ``max |BV - V|`` over the nodes
reachable from s0 under the greedy policy pi (all of them expanded). The search stops when
r <= threshold, the same threshold value iteration uses
(:func:`~strips_apprentice.planning.backup.stopping_threshold`): ``epsilon (1 - gamma) /
(2 gamma)`` for gamma < 1, ``epsilon`` for an SSP, 0 for a finite horizon (where backups in
reverse topological order are exact). Since V >= V* (admissible start, monotone backups),
``V*(s) - V_pi(s) <= V(s) - V_pi(s) <= r / (1 - gamma)`` for gamma < 1 (so pi is epsilon/2-
optimal at the discounted threshold), and for an SSP ``<= r N_pi(s)`` with N_pi(s) the expected
number of steps of pi from s to the goal (or to giving up, under the dead-end penalty), when pi is
proper. LRTDP measures the residual of a node when it labels it solved (Bonet and Geffner 2003).

One concept per module: the problem adapters (:mod:`.models`), the growable arrays (:mod:`.arrays`),
the explicit graph (:mod:`.graph`), ILAO* (:mod:`.lao`), LRTDP (:mod:`.lrtdp`) and the
goal-probability route (:mod:`.maxprob`).
"""

from strips_apprentice.planning.search.graph import INFINITE, SearchResult, SearchStats
from strips_apprentice.planning.search.lao import ilao
from strips_apprentice.planning.search.lrtdp import lrtdp
from strips_apprentice.planning.search.maxprob import (
    goal_probability,
    maxprob_search,
    maxprob_within,
)
from strips_apprentice.planning.search.models import (
    GUIDE,
    HEURISTICS,
    ArrayModel,
    SearchModel,
    TaskModel,
    heuristic_of,
)

__all__ = ["GUIDE", "HEURISTICS", "INFINITE", "ArrayModel", "SearchModel", "SearchResult",
           "SearchStats", "TaskModel", "goal_probability", "heuristic_of", "ilao", "lrtdp",
           "maxprob_search", "maxprob_within"]
