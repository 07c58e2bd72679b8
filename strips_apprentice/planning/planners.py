"""The one table of planners: every ``--planner`` with what it needs and the criteria it solves.

A criterion is what the planner optimises (the paper's section 2.1 with a horizon and a
discount): ``finite`` (a whole-number horizon, any gamma in [0, 1]), ``discounted`` (gamma < 1, an
infinite horizon), ``ssp`` (gamma = 1, an infinite horizon: the stochastic shortest path under a
dead-end rule, :mod:`strips_apprentice.planning.ssp`) and ``fond`` (no probabilities: the goal
guaranteed whatever the branches, :mod:`strips_apprentice.planning.fond`).

The heuristics of the searches and the SSP's dead-end rules are other choices, with their own
tables here (:data:`HEURISTICS`, :data:`DEAD_END_RULES`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from strips_apprentice.planning.backup import DEAD_END_RULE_NAMES
from strips_apprentice.planning.search import HEURISTICS as SEARCH_HEURISTICS
from strips_apprentice.planning.search import SearchResult, ilao, lrtdp

MDP_CRITERIA = frozenset({"finite", "discounted", "ssp"})


@dataclass(frozen=True)
class Planner:
    """``needs``: ``"reachable"`` (the whole reachable MDP, enumerated), ``"search"`` (states
    generated lazily from s0) or ``"either"`` (``auto``: enumerate, search beyond a size);
    ``search``: the search function of a ``"search"`` planner; ``seeded``: its trials draw
    outcomes from the seeded generator."""

    name: str
    summary: str
    needs: str
    criteria: frozenset[str]
    search: Callable[..., SearchResult] | None = None
    seeded: bool = False


PLANNERS: dict[str, Planner] = {p.name: p for p in (
    Planner("auto", "vi while the reachable space is small, else lao", "either", MDP_CRITERIA),
    Planner("vi", "backward induction or value iteration on the reachable MDP", "reachable",
            MDP_CRITERIA),
    Planner("lao", "ILAO* from s0 (Hansen and Zilberstein 2001)", "search", MDP_CRITERIA,
            ilao),
    Planner("lrtdp", "labeled RTDP from s0 (Bonet and Geffner 2003)", "search", MDP_CRITERIA,
            lrtdp, seeded=True),
    Planner("strong-cyclic", "strong and strong-cyclic FOND plans (Cimatti et al. 2003)",
            "reachable", frozenset({"fond"})),
)}
"""Every planner by name (the CLI's ``--planner`` choices, in this order)."""

SEARCH_PLANNERS = tuple(name for name, p in PLANNERS.items() if p.needs == "search")
FOND_PLANNERS = tuple(name for name, p in PLANNERS.items() if "fond" in p.criteria)

HEURISTICS = SEARCH_HEURISTICS
"""The admissible heuristics of the searches (``--heuristic``)."""

DEAD_END_RULES = DEAD_END_RULE_NAMES
"""The dead-end rules of an SSP (``--dead-ends``)."""
