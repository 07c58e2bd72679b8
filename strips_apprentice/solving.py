"""The planner as a library: load -> ground -> reachable MDP -> solve, with timings.

Horizon and discount come from the caller, then from the problem's ``(:horizon H)`` and
``(:discount g)``, then from the defaults: gamma = 1 and H = 100; a discount below 1 with no
horizon given anywhere means an infinite horizon. An infinite horizon with gamma = 1 is the
stochastic shortest path (:mod:`strips_apprentice.planning.ssp`), under a dead-end rule.

Planners (:data:`strips_apprentice.planning.planners.PLANNERS`, the one table): ``vi``
enumerates the reachable MDP and solves it exactly (backward induction or value iteration);
``lao`` and ``lrtdp`` search from s0 over lazily grounded states
(:mod:`strips_apprentice.planning.search`); ``auto`` chooses among them from an estimate
made before anything is enumerated
(:func:`~strips_apprentice.planning.planners.choose_planner` on :func:`estimate`: a breadth-first
probe of a few thousand states, the horizon, the discount and the rewards) and
says why (``SolveReport.planner_reason``); ``strong-cyclic``
enumerates the reachable MDP and plans for FOND (:mod:`strips_apprentice.planning.fond`: every
branch possible, rewards, gamma and horizon ignored).

This module stays at the top level rather than in :mod:`strips_apprentice.planning`: it loads
files (language) and grounds them (grounding), while planning knows nothing of PDDL or files. The
two names say which side of that line each is on: ``solving`` goes from a file to a plan,
``planning.solvers`` from an array MDP to a :class:`~strips_apprentice.planning.Solution`.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from strips_apprentice.errors import GroundingError, LanguageWarning, PlanningError
from strips_apprentice.grounding import (
    DEFAULT_MAX_STATES,
    GroundMDP,
    GroundTask,
    ground,
    reachable_mdp,
)
from strips_apprentice.grounding.budget import MemoryBudget, default_max_memory
from strips_apprentice.grounding.grounder import MAX_GROUND_ACTIONS
from strips_apprentice.grounding.reachability import StateIndex
from strips_apprentice.grounding.successors import Successors
from strips_apprentice.language import Loaded, load
from strips_apprentice.language.source import Source
from strips_apprentice.model import Domain, Problem
from strips_apprentice.planning import Rollouts, Solution, simulate, solve
from strips_apprentice.planning.backup import DeadEnds
from strips_apprentice.planning.fond import UNSOLVED, FondSolution, strong_cyclic_plan
from strips_apprentice.planning.planners import PLANNERS as PLANNER_TABLE
from strips_apprentice.planning.planners import PROBE_STATES, Choice, Estimate, choose_planner
from strips_apprentice.planning.search import SearchStats, TaskModel, maxprob_within

if TYPE_CHECKING:
    from strips_apprentice.progress import Phases

DEFAULT_GAMMA = 1.0
DEFAULT_HORIZON = 100
DEFAULT_EPSILON = 1e-6


def planning_settings(problem: Problem, gamma: float | None = None,
                      horizon: float | None = None) -> tuple[float, float]:
    """(gamma, horizon) after the defaults above; horizon is ``math.inf`` when infinite."""
    g = gamma if gamma is not None else (
        problem.discount if problem.discount is not None else DEFAULT_GAMMA)
    if not 0 <= g <= 1:
        raise PlanningError(f"gamma must be in [0, 1], not {g}")
    if horizon is not None:
        h = horizon
    elif problem.horizon is not None:
        h = problem.horizon
    else:
        h = math.inf if g < 1 else DEFAULT_HORIZON
    if not math.isinf(h) and (h < 0 or int(h) != h):
        raise PlanningError(f"the horizon must be a whole number >= 0 or inf, not {h}")
    return g, h


@dataclass(frozen=True, eq=False)
class SolveReport:
    """``ground_mdp`` is the reachable MDP (``vi``) or the search's explicit graph, whose states
    are its nodes (``search`` then holds the counts: states expanded, generated...)."""

    loaded: Loaded
    ground_mdp: GroundMDP
    solution: Solution
    gamma: float
    horizon: float
    seconds: dict[str, float]
    planner: str = "vi"
    search: SearchStats | None = None
    planner_reason: str = ""
    """Why ``auto`` chose ``planner`` (empty: the planner was named)."""
    fond: FondSolution | None = None
    """The FOND plan (``strong-cyclic``); rewards are then ignored and ``solution`` holds its
    policy with zero values (no expectation is computed)."""

    @property
    def ssp(self) -> bool:
        return self.gamma == 1 and math.isinf(self.horizon)

    @property
    def value(self) -> float:
        return self.solution.value(self.ground_mdp.mdp.initial_state)

    @property
    def goal_probability(self) -> float | None:
        p = self.solution.goal_probability
        return None if p is None else float(p[self.ground_mdp.mdp.initial_state])

    @property
    def first_action(self) -> str | None:
        mdp = self.ground_mdp.mdp
        row = int(self.solution.policy[mdp.initial_state])
        return None if row < 0 else mdp.action_names[mdp.row_action[row]]

    @property
    def fond_kind(self) -> str | None:
        """``"goal"``, ``"strong"``, ``"strong-cyclic"`` or ``"none"`` at s0 (FOND only)."""
        return None if self.fond is None else self.fond.kind(self.ground_mdp.mdp.initial_state)

    @property
    def worst_case_steps(self) -> int | None:
        """The steps a strong solution from s0 needs at most (FOND only; None: no bound)."""
        if self.fond is None:
            return None
        steps = self.fond.worst_case_steps[self.ground_mdp.mdp.initial_state]
        return None if steps == UNSOLVED else int(steps)

    def to_json(self, rollouts: Rollouts | None = None,
                warnings: Sequence[str] = ()) -> dict[str, Any]:
        """The report as ``solve --format json`` prints it: sizes, iterations, V*(s0), the first
        action and the timings, the planner's own fields, the ``warnings`` the caller gave,
        and the summary of ``rollouts`` (simulated episodes) when given. A FOND plan gives its
        kind and worst-case steps instead of values (and no warnings)."""
        if self.fond is not None:
            return self._fond_json(rollouts)
        g = self.ground_mdp
        out: dict[str, Any] = {
            "domain": self.loaded.domain.name,
            "problem": self.loaded.problem.name if self.loaded.problem else None,
            "gamma": self.gamma,
            "horizon": None if math.isinf(self.horizon) else int(self.horizon),
            "states": g.mdp.n_states,
            "ground_actions": len(g.task.actions),
            "state_action_pairs": g.mdp.n_rows,
            "transitions": g.mdp.n_entries,
            "iterations": self.solution.iterations,
            "residual": self.solution.residual,
            "value": self.value,
            "first_action": self.first_action,
            "seconds": self.seconds["total"],
            "timings": self.seconds,
            "planner": self.planner,
            "planner_reason": self.planner_reason or None,
            "warnings": list(warnings),
        }
        out.update(self._planner_json())
        if rollouts is not None:
            out.update(episodes=len(rollouts.returns), mean_return=rollouts.mean_return,
                       return_std=rollouts.return_std, goal_rate=rollouts.goal_rate)
        return out

    def _planner_json(self) -> dict[str, Any]:
        """The dead-end rule, the goal probability and the search's counts, where they apply."""
        out: dict[str, Any] = {}
        dead_ends = self.solution.dead_ends
        if dead_ends is not None:
            out["dead_ends"] = dead_ends.rule
            out["dead_end_penalty"] = dead_ends.penalty if dead_ends.rule == "penalty" else None
        if self.goal_probability is not None:
            out["goal_probability"] = self.goal_probability
        if self.search is not None:
            st = self.search
            out.update(heuristic=st.heuristic, states_expanded=st.states_expanded,
                       states_generated=st.states_generated, nodes=st.nodes,
                       threshold=st.threshold)
        return out

    def _fond_json(self, rollouts: Rollouts | None) -> dict[str, Any]:
        plan, g = self.fond, self.ground_mdp
        assert plan is not None
        mdp = g.mdp
        out: dict[str, Any] = {
            "domain": self.loaded.domain.name, "problem": self.loaded.require_problem().name,
            "planner": self.planner, "states": mdp.n_states, "ground_actions": len(g.task.actions),
            "state_action_pairs": mdp.n_rows, "transitions": mdp.n_entries,
            "solution": self.fond_kind, "worst_case_steps": self.worst_case_steps,
            **self.fond_counts, "iterations": plan.iterations,
            "first_action": self.first_action, "seconds": self.seconds["total"]}
        if rollouts is not None:
            out.update(episodes=len(rollouts.returns), goal_rate=rollouts.goal_rate,
                       mean_steps=float(np.mean(rollouts.steps)))
        return out

    @property
    def fond_counts(self) -> dict[str, int]:
        """The states with a strong-cyclic solution and, of them, with a strong one (FOND)."""
        if self.fond is None:
            return {}
        return {"strong_cyclic_states": int(self.fond.strong_cyclic.sum()),
                "strong_states": int((self.fond.worst_case_steps != UNSOLVED).sum())}

    def simulate(self, episodes: int, rng: np.random.Generator, record: bool = False) -> Rollouts:
        if self.fond is not None:  # the branches drawn with the loader's probabilities (1/n)
            return simulate(self.ground_mdp.mdp, self.fond.policy, rng, episodes=episodes,
                            record=record)
        return simulate(self.ground_mdp.mdp, self.solution, rng, episodes=episodes,
                        horizon=self.horizon, gamma=self.gamma, record=record)

    def __repr__(self) -> str:  # one line, not the arrays
        problem = self.loaded.problem
        name = problem.name if problem is not None else self.loaded.domain.name
        horizon = "inf" if math.isinf(self.horizon) else f"{self.horizon:g}"
        return (f"SolveReport({name}: value {self.value:g}, first action "
                f"{self.first_action or 'none'}, {self.ground_mdp.mdp.n_states:,} states, "
                f"planner {self.planner}, gamma {self.gamma:g}, horizon {horizon}, "
                f"{self.seconds.get('total', 0.0):.2f} s)")


def _as_loaded(domain: object, problem: object) -> Loaded:
    """What :func:`solve_problem` was given, as one :class:`Loaded`: names or paths are loaded;
    a :class:`Loaded`, or a domain and problem as loaded (``loaded.domain, loaded.problem``),
    are taken as they are."""
    if isinstance(domain, Loaded):
        if problem is not None:
            raise TypeError("solve_problem(): problem must be None when domain is a Loaded "
                            f"(it holds its problem), not {type(problem).__name__}")
        return domain
    if isinstance(domain, Domain):
        if not isinstance(problem, Problem):
            raise TypeError("solve_problem(): with a Domain, problem must be a Problem (as "
                            f"load() gives: loaded.domain, loaded.problem), not "
                            f"{type(problem).__name__}")
        # no text to show under a message: locations name the definitions
        return Loaded(domain, problem, Source(f"<domain {domain.name}>", ""),
                      Source(f"<problem {problem.name}>", ""))
    if not isinstance(domain, str | Path):
        raise TypeError("solve_problem(): domain must be a shipped name, a path, a Loaded or a "
                        f"Domain, not {type(domain).__name__}")
    if problem is not None and not isinstance(problem, str | Path):
        raise TypeError("solve_problem(): with a name or path as domain, problem must be a "
                        f"name, a path or None, not {type(problem).__name__}")
    return load(domain, problem)


@contextmanager
def located(loaded: Loaded) -> Iterator[None]:
    """A limit of this problem (a GroundingError without a place) located as its file."""
    try:
        yield
    except GroundingError as error:
        if error.location is not None:
            raise
        source = loaded.problem_source or loaded.domain_source
        raise GroundingError(error.message, source.location(None, 1, 1)) from None


VI_BYTES_PER_ENTRY = 24
"""Bytes of the exact planner per transition (next state, probability, reward, and the
solver's per-entry temporaries)."""
VI_BYTES_PER_ROW = 24
VI_BYTES_PER_STATE = 96
"""Bytes per reachable state besides its rows and transitions (index, goal flag, values)."""


def estimate(task: GroundTask, model: TaskModel, gamma: float, horizon: float,
             max_states: int, max_memory: int | None) -> Estimate:
    """The :class:`~strips_apprentice.planning.planners.Estimate` of ``auto``: a breadth-first
    probe from s0, whole layers, until :data:`PROBE_STATES` states are seen or none are left."""
    successors = model.successors
    index = StateIndex.of_rows(task.initial_state[None, :])
    frontier = task.initial_state[None, :]
    layers = [1]
    expanded = entries = rows = 0
    while len(frontier) and index.count < PROBE_STATES:
        live = frontier[~successors.is_goal(frontier)]
        exp = successors.expand(live)
        expanded += len(live)
        entries += len(exp.probability)
        rows += exp.n_rows
        added, _ = index.add(exp.next_rows)
        frontier = index.rows[added]
        layers.append(len(added))
    exhausted = not len(frontier)
    per = 1 / max(expanded, 1)
    bytes_per_state = (VI_BYTES_PER_ENTRY * entries * per + VI_BYTES_PER_ROW * rows * per
                       + VI_BYTES_PER_STATE + 16 * task.n_words)
    return Estimate(len(task.actions), index.count, exhausted, len(layers) - 1,
                    tuple(layers[-3:]), bytes_per_state, gamma, horizon,
                    model.bounds.step < 0, model.goal_reward_only,
                    max_memory if max_memory is not None else default_max_memory(), max_states)


def _vi(task: GroundTask, g: float, h: float, epsilon: float, max_states: int,
        dead_ends: DeadEnds | None, loaded: Loaded, max_memory: int | None,
        progress: Phases | None = None) -> tuple[GroundMDP, Solution, float]:
    start = time.perf_counter()
    if progress is not None:
        progress.phase("reachable states", "{n:,} found")
    budget = MemoryBudget(max_memory)  # one budget: the default's share taken before either
    with located(loaded):
        mdp = reachable_mdp(task, max_states=max_states, max_memory=budget,
                            progress=progress.count if progress is not None else None)
    reached = time.perf_counter()
    if progress is not None:
        progress.phase("planning", "sweep {n:,}" if math.isinf(h) else "backup {n:,}",
                       None if math.isinf(h) else int(h))
    held = mdp.mdp.nbytes + mdp.states.nbytes + (
        mdp.mdp.goal.nbytes if mdp.mdp.goal is not None else 0)
    with located(loaded):
        solution = solve(mdp.mdp, g, h, epsilon, dead_ends=dead_ends,
                         progress=progress.sweep if progress is not None else None,
                         budget=budget, held=held)
    return mdp, solution, reached - start


def solve_problem(domain: str | Path | Loaded | Domain,
                  problem: str | Path | Problem | None = None, *,
                  gamma: float | None = None, horizon: float | None = None,
                  epsilon: float = DEFAULT_EPSILON,
                  max_states: int = DEFAULT_MAX_STATES,
                  max_actions: int = MAX_GROUND_ACTIONS, planner: str = "auto",
                  heuristic: str = "hmax", dead_ends: DeadEnds | None = None,
                  seed: int = 0, max_memory: int | None = None,
                  progress: Phases | None = None) -> SolveReport:
    """Load (paths or shipped names; or take what was loaded: a :class:`Loaded`, or its domain
    and problem), ground, and solve with ``planner`` (module docstring). Another type is a
    ``TypeError`` naming the parameter.

    ``dead_ends`` applies to SSPs only (default: the penalty rule); ``seed`` seeds LRTDP's trials;
    ``max_memory`` is the memory budget in bytes of the reachable MDP, or of the search's graph
    (None: the default share of the available memory,
    :func:`~strips_apprentice.grounding.budget.default_max_memory`);
    ``progress`` follows the phases (grounding, reachable states, planning).
    """
    if planner not in PLANNER_TABLE:
        raise PlanningError(f"unknown planner '{planner}'; choose one of "
                            f"{', '.join(PLANNER_TABLE)}")
    start = time.perf_counter()
    with warnings.catch_warnings():
        if "fond" in PLANNER_TABLE[planner].criteria:  # not told to use the planner it uses
            warnings.filterwarnings("ignore", ".*oneof is non-deterministic", LanguageWarning)
        loaded = _as_loaded(domain, problem)
    the_problem = loaded.require_problem()
    g, h = planning_settings(the_problem, gamma, horizon)
    ssp = g == 1 and math.isinf(h)
    dead_ends = (dead_ends or DeadEnds()) if ssp else None
    parsed = time.perf_counter()
    if progress is not None:
        progress.phase("grounding")
    with located(loaded):  # the --max-actions refusal, at the problem it refuses
        task = ground(loaded.domain, the_problem, max_actions=max_actions)
    grounded = time.perf_counter()
    seconds = {"parse": parsed - start, "ground": grounded - parsed}
    if "fond" in PLANNER_TABLE[planner].criteria:
        return _fond(loaded, task, g, h, max_states, max_memory, planner, start, seconds)
    chosen, reason = planner, ""
    route = "search" if PLANNER_TABLE[planner].needs == "search" else "vi"
    choice: Choice | None = None
    mdp = solution = None
    successors: Successors | None = None
    if planner == "auto":
        successors = Successors(task)
        choice = _choose(task, TaskModel(successors), g, h, max_states, max_memory, dead_ends,
                         progress)
        chosen, reason, route = choice.planner, choice.reason, choice.route
        seconds["choice"] = time.perf_counter() - grounded
        if route == "refuse":
            source = loaded.problem_source or loaded.domain_source
            raise PlanningError(f"auto: {reason}", source.location(None, 1, 1))
    if route == "vi":
        cap = choice.vi_states if choice is not None and choice.vi_states else max_states
        try:
            mdp, solution, seconds["reachability"] = _vi(task, g, h, epsilon, cap, dead_ends,
                                                         loaded, max_memory, progress)
            chosen = "vi"
        except GroundingError:
            if choice is None or choice.fallback is None:
                raise
            route, chosen = choice.fallback, "lao"  # at once: past vi's cap or the budget
            reason += f"; past {cap:,} states (or the budget): switched"
    stats = None
    if mdp is None or solution is None:
        if dead_ends is not None and dead_ends.rule == "maxprob":
            raise PlanningError("the maxprob dead-end rule needs the whole reachable MDP: use "
                                "--planner vi, or --dead-ends penalty")
        searched = time.perf_counter()
        if progress is not None:
            progress.phase(f"searching ({chosen})", "{n:,} states expanded")
        with located(loaded):
            search = PLANNER_TABLE[chosen]
            if search.search is None:
                raise PlanningError(f"planner '{chosen}' is not a search")
            seeded = {"rng": np.random.default_rng(seed)} if search.seeded else {}
            model = TaskModel(successors if successors is not None else Successors(task),
                              progress.count if progress is not None else None,
                              choice.search_rounds if choice is not None else None)
            switch = choice is not None and choice.fallback == "vi"
            try:
                if route == "goal-bounds":
                    result = maxprob_within(search.search, model, int(h), epsilon, None,
                                            max_states, seeded.get("rng"), max_memory)
                else:
                    result = search.search(
                        model, g, h, epsilon, heuristic,
                        dead_end_penalty=dead_ends.penalty if dead_ends is not None else None,
                        max_states=max_states, max_memory=max_memory, **seeded)
            except (PlanningError, GroundingError) as error:
                stopped = error.message.split(";")[0]
                if not switch:
                    if isinstance(error, PlanningError):
                        raise
                    raise GroundingError(f"{error.message}; {_exact_may_fit(chosen, h)}",
                                         error.location) from None
                # the goal-probability bounds did not meet, or the search passed its cap or
                # the budget: the exact planner decides, its enumeration bounded as ever
                seconds["search"] = time.perf_counter() - searched
                chosen, reason = "vi", f"{reason}; {stopped}: switched to vi"
                try:
                    mdp, solution, seconds["reachability"] = _vi(
                        task, g, h, epsilon, max_states, dead_ends, loaded, max_memory,
                        progress)
                except GroundingError as vi_error:
                    raise GroundingError(f"auto: {stopped}; then value iteration: "
                                         f"{vi_error.message}", vi_error.location) from None
        if mdp is None or solution is None:
            solution, stats = result.solution, result.stats
            if dead_ends is not None:
                solution = replace(solution, dead_ends=dead_ends)
            mdp = GroundMDP(task, result.mdp, result.states, 0)
            seconds["search"] = time.perf_counter() - searched
    if "reachability" in seconds and stats is None:
        seconds["planning"] = (time.perf_counter() - grounded - seconds["reachability"]
                               - seconds.get("choice", 0.0) - seconds.get("search", 0.0))
    seconds["total"] = time.perf_counter() - start
    return SolveReport(loaded, mdp, solution, g, h, seconds, chosen, stats,
                       planner_reason=reason)


def _exact_may_fit(planner: str, horizon: float) -> str:
    """Where a named search stopped at a limit: the exact planner may still fit."""
    exact = "value iteration" if math.isinf(horizon) else "backward induction"
    return (f"{planner} stopped there; {exact} (--planner vi) takes fewer bytes a state than "
            "the search's graph (each reachable state once, in flat arrays) and may fit")


def _choose(task: GroundTask, model: TaskModel, g: float, h: float, max_states: int,
            max_memory: int | None, dead_ends: DeadEnds | None,
            progress: Phases | None) -> Choice:
    """``auto``'s choice (:func:`~strips_apprentice.planning.planners.choose_planner`) on the
    :func:`estimate`; the maxprob dead-end rule has only vi."""
    if progress is not None:
        progress.phase("choosing a planner")
    choice = choose_planner(estimate(task, model, g, h, max_states, max_memory))
    if dead_ends is not None and dead_ends.rule == "maxprob" and (
            choice.route != "vi" or choice.fallback is not None):
        return Choice("vi", "vi", f"{choice.reason.split(';')[0]}; the maxprob dead-end rule "
                                  "needs the whole reachable MDP: value iteration")
    return choice


def _fond(loaded: Loaded, task: GroundTask, g: float, h: float, max_states: int,
          max_memory: int | None, planner: str, start: float,
          seconds: dict[str, float]) -> SolveReport:
    """The FOND route: the reachable MDP's outcome graph planned strong-cyclically."""
    with located(loaded):
        reached = reachable_mdp(task, max_states=max_states, max_memory=max_memory)
    mdp = reached.mdp
    done = time.perf_counter()
    plan = strong_cyclic_plan(mdp)
    seconds["reachability"] = done - start - seconds["parse"] - seconds["ground"]
    seconds["planning"] = time.perf_counter() - done
    seconds["total"] = time.perf_counter() - start
    solution = Solution(np.zeros(mdp.n_states), np.zeros(mdp.n_rows), plan.policy.astype(np.int32),
                        plan.iterations, 0.0, g, h)
    return SolveReport(loaded, reached, solution, g, h, seconds, planner, fond=plan)


PLANNERS = tuple(name for name in PLANNER_TABLE if "fond" not in PLANNER_TABLE[name].criteria)
"""The expected-reward choices of :func:`solve_problem` (kept for the library's callers; every
planner, FOND included, is in :data:`strips_apprentice.planning.planners.PLANNERS`)."""
