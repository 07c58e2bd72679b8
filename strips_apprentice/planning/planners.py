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

import math
from collections.abc import Callable
from dataclasses import dataclass

from strips_apprentice.planning.backup import DEAD_END_RULE_NAMES
from strips_apprentice.planning.search import HEURISTICS as SEARCH_HEURISTICS
from strips_apprentice.planning.search import SearchResult, ilao, lrtdp

MDP_CRITERIA = frozenset({"finite", "discounted", "ssp"})


@dataclass(frozen=True)
class Planner:
    """``needs``: ``"reachable"`` (the whole reachable MDP, enumerated), ``"search"`` (states
    generated lazily from s0) or ``"either"`` (``auto``: chosen from an estimate,
    :func:`choose_planner`); ``search``: the search function of a ``"search"`` planner;
    ``seeded``: its trials draw outcomes from the seeded generator."""

    name: str
    summary: str
    needs: str
    criteria: frozenset[str]
    search: Callable[..., SearchResult] | None = None
    seeded: bool = False


PLANNERS: dict[str, Planner] = {p.name: p for p in (
    Planner("auto", "vi, lao or a refusal, chosen from an estimate (choose_planner)", "either",
            MDP_CRITERIA),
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

FOND_PLANNERS = tuple(name for name, p in PLANNERS.items() if "fond" in p.criteria)

HEURISTICS = SEARCH_HEURISTICS
"""The admissible heuristics of the searches (``--heuristic``)."""

DEAD_END_RULES = DEAD_END_RULE_NAMES
"""The dead-end rules of an SSP (``--dead-ends``)."""


# ---------------------------------------------------------------------- auto's choice
PROBE_STATES = 4096
"""States ``auto``'s breadth-first probe reaches at most before it chooses (a few tenths of a
second on the blocks world; :class:`Estimate`)."""
LOOKAHEAD_LAYERS = 4
"""Layers past the probe over which :attr:`Estimate.states` projects its growth. A projection
this short is an underestimate wherever the search space is tens of layers deep, as planning
problems' are: a finite horizon is refused at once only where even it is past the budget.
Projected over as many layers again as the probe took, the estimate was useless: 2,400x over the
true count on the generated 7-block problem and 12x under it at 10 blocks."""


@dataclass(frozen=True)
class Estimate:
    """What is cheap to know before enumerating anything, for :func:`choose_planner`.

    ``states_seen``, ``layers`` and ``last_layers`` come from a breadth-first probe from s0 of at
    most :data:`PROBE_STATES` states (``exhausted``: it reached every reachable state);
    ``bytes_per_state`` is the exact planner's cost per reachable state, from the probe's
    rows and transitions; ``step_costs``: every step costs (a negative step reward, so that a
    search for a stochastic shortest path is sound); ``goal_only``: the only reward is a constant
    on entering the goal; ``max_memory`` the budget in bytes.
    """

    ground_actions: int
    states_seen: int
    exhausted: bool
    layers: int
    last_layers: tuple[int, ...]
    bytes_per_state: float
    gamma: float
    horizon: float
    step_costs: bool
    goal_only: bool
    max_memory: int
    max_states: int

    @property
    def growth(self) -> float:
        """States per layer over the last two layers (a geometric mean: the blocks world's
        layers alternate picking up and putting down)."""
        sizes = [n for n in self.last_layers if n > 0]
        if len(sizes) < 3:
            return 1.0 if len(sizes) < 2 else sizes[-1] / sizes[-2]
        return float((sizes[-1] / sizes[-3]) ** 0.5)

    @property
    def states(self) -> float:
        """The reachable states: the count if the probe saw them all; else the states seen
        with the next :data:`LOOKAHEAD_LAYERS` layers grown at :attr:`growth` (a shrinking
        frontier: its geometric tail)."""
        if self.exhausted:
            return float(self.states_seen)
        g, last = self.growth, (self.last_layers[-1] if self.last_layers else 1)
        if g < 1:
            return self.states_seen + last * g / (1 - g)
        return self.states_seen + last * sum(g ** k for k in range(1, LOOKAHEAD_LAYERS + 1))

    @property
    def vi_bytes(self) -> float:
        return self.states * self.bytes_per_state


@dataclass(frozen=True)
class Choice:
    """``planner``: a name of :data:`PLANNERS` (the first one tried); ``route``: ``"vi"``,
    ``"search"``, ``"goal-bounds"`` (a finite horizon with the goal the only reward: the
    goal-probability search's policy, valued by its probability of the goal within the
    horizon, a lower bound) or ``"refuse"``; ``vi_states``: where ``route`` is ``"vi"``, the
    enumeration's cap past which ``fallback`` is taken at once (None: the caller's
    ``--max-states``, no fallback); ``search_rounds``: where ``route`` is ``"search"``, the
    rounds of expansion past which (or past the budget) ``fallback`` is taken at once (None: no
    cap but the budget); ``reason``: one sentence for the header and the JSON."""

    planner: str
    route: str
    reason: str
    vi_states: int | None = None
    fallback: str | None = None
    search_rounds: int | None = None


AUTO_VI_STATES = 250_000
"""Reachable states ``auto`` enumerates, where a finite horizon has the goal as its only reward,
before it switches to the goal-probability search's bounds: backward induction on that many
states takes seconds."""

AUTO_SEARCH_ROUNDS = 2_000
"""Rounds of expansion (calls that grow the explicit graph: one per ILAO* iteration with tips)
that ``auto``'s search may take before it gives up on the search and enumerates for value
iteration. The probe cannot tell a search that pays from one that does not: IPPC-2006
blocksworld p01-p03 with a step cost and the shipped blocksworld p7 as an SSP both grow about x2
per layer, yet ILAO* solves the first in 654-1,117 rounds (5,501 states expanded of 103,120
reachable: about 4x faster than ``vi``), while on the second it expands one state per round,
38,550 of 65,990 in 43,244 rounds (30 s; ``vi`` 0.55 s). The triangle tireworld p03 and p04 take
125 and 358 rounds. At about 1.2 ms a round on the blocks world, the cap costs a search that does
not pay some 2.5 s before ``vi`` (bench/NOTES-issue19.md, section 7)."""


def _size(e: Estimate) -> str:
    if e.exhausted:
        return f"all {e.states_seen:,} reachable states seen by the probe"
    if e.growth < 1:
        return (f"more than {e.states_seen:,} reachable states after {e.layers} layers, "
                f"shrinking x{e.growth:.2g} per layer (about {e.states:.2g} in all at that rate)")
    return (f"more than {e.states_seen:,} reachable states after {e.layers} layers, growing "
            f"x{e.growth:.2g} per layer (at least {e.states:.2g} within "
            f"{LOOKAHEAD_LAYERS} more at that rate)")


def choose_planner(e: Estimate) -> Choice:
    """``auto``'s choice, from the estimate alone (nothing enumerated yet):

    1. the probe saw every reachable state, or its layers shrink (the space closes) within
       what ``vi`` may hold: ``vi`` (exact and cheap);
    2. an SSP whose only reward is the goal's (a goal probability): the goal-probability search
       from s0 (:func:`~strips_apprentice.planning.search.maxprob_search`, through ``lao``),
       ``vi`` where its bounds do not meet; an SSP with free
       steps: ``vi`` (a search is unsound there: zero-reward cycles);
    3. a discount or an SSP whose every step costs (the infinite horizon from s0 is a search
       problem): ``lao`` (ILAO* from s0 expands only what its greedy policy reaches) for at
       most :data:`AUTO_SEARCH_ROUNDS` rounds of expansion and within the budget, then at once
       ``vi`` on the reachable MDP (its enumeration checking the budget and ``--max-states``);
    4. a finite horizon with the goal the only reward and gamma = 1 (a probability of the goal
       within H steps): ``vi`` up to :data:`AUTO_VI_STATES`, then the goal-probability search's
       policy valued within the horizon, with the bound on any policy's value (``goal-bounds``:
       certified where they meet within epsilon);
    5. another finite horizon: ``vi`` (backward induction, its enumeration checking the budget)
       unless even the short projection of :attr:`Estimate.states` is past the budget; then a
       refusal, at once (the search's (state, steps to go) nodes hold each state up to H times,
       so it is no way out of a space vi cannot hold).
    """
    size = _size(e)
    budget = min(float(e.max_memory), e.max_states * e.bytes_per_state)
    cap = int(min(AUTO_VI_STATES, e.max_states, budget / e.bytes_per_state))
    finite = not math.isinf(e.horizon)
    kind = "backward induction" if finite else "value iteration"
    if e.exhausted:
        return Choice("vi", "vi", f"{size}: exact {kind}")
    if e.growth < 1 and e.vi_bytes <= budget:
        return Choice("vi", "vi", f"{size}, so the reachable space closes: exact {kind}")
    if not finite:
        if e.gamma == 1 and e.goal_only:
            return Choice("lao", "search", f"{size}; the goal the only reward (a goal "
                                           "probability): the step-cost search from s0 and its "
                                           "policy's goal probability", fallback="vi")
        if e.gamma == 1 and not e.step_costs:
            return Choice("vi", "vi", f"{size}; an SSP with free steps (a search is unsound "
                                      "there): value iteration on the reachable MDP")
        what = "a discounted infinite horizon" if e.gamma < 1 else "an SSP whose every step costs"
        return Choice("lao", "search",
                      f"{size}; {what}: ILAO* from s0 (it expands only what its greedy policy "
                      f"reaches) for at most {AUTO_SEARCH_ROUNDS:,} rounds of expansion within "
                      "the budget, past them value iteration on the reachable MDP",
                      fallback="vi", search_rounds=AUTO_SEARCH_ROUNDS)
    if e.goal_only and e.gamma == 1:
        return Choice("vi", "vi",
                      f"{size}; the goal the only reward and gamma 1: backward induction up to "
                      f"{cap:,} reachable states, past them the goal-probability search's "
                      f"policy, valued by its probability of the goal within {int(e.horizon)} "
                      "steps (a lower bound on V*)", cap, "goal-bounds")
    if e.vi_bytes <= budget:
        return Choice("vi", "vi", f"{size}: backward induction on the reachable MDP, its "
                                  f"enumeration checking the budget {budget / 2**30:.2g} GiB as it "
                                  "goes (a search over (state, steps to go) nodes holds each "
                                  f"state up to {int(e.horizon)} times)")
    limit = (f"the budget {budget / 2**30:.2g} GiB" if budget >= e.max_memory else
             f"what --max-states {e.max_states:,} allows ({budget / 2**30:.2g} GiB)")
    return Choice("auto", "refuse",
                  f"{size}, so about {e.vi_bytes / 2**30:.2g} GiB for backward induction, over "
                  f"{limit}, and a search over (state, steps to go) "
                  f"nodes holds each state up to {int(e.horizon)} times: use --horizon inf or a "
                  "discount (then auto searches from s0), a smaller problem, or name "
                  "--planner vi or lao to try anyway")
