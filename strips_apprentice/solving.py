"""The planner as a library: load -> ground -> reachable MDP -> solve, with timings.

Horizon and discount come from the caller, then from the problem's ``(:horizon H)`` and
``(:discount g)``, then from the defaults: gamma = 1 and H = 100; a discount below 1 with no
horizon given anywhere means an infinite horizon.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding import DEFAULT_MAX_STATES, GroundMDP, ground, reachable_mdp
from strips_apprentice.language import Loaded, load
from strips_apprentice.model import Problem
from strips_apprentice.planning import Rollouts, Solution, simulate, solve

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
    if math.isinf(h) and g >= 1:
        raise PlanningError("an infinite horizon needs gamma < 1 (pass --gamma or --horizon)")
    return g, h


@dataclass(frozen=True, eq=False)
class SolveReport:
    loaded: Loaded
    ground_mdp: GroundMDP
    solution: Solution
    gamma: float
    horizon: float
    seconds: dict[str, float]

    @property
    def value(self) -> float:
        return self.solution.value(self.ground_mdp.mdp.initial_state)

    @property
    def first_action(self) -> str | None:
        mdp = self.ground_mdp.mdp
        row = int(self.solution.policy[mdp.initial_state])
        return None if row < 0 else mdp.action_names[mdp.row_action[row]]

    def simulate(self, episodes: int, rng: np.random.Generator, record: bool = False) -> Rollouts:
        return simulate(self.ground_mdp.mdp, self.solution, rng, episodes=episodes,
                        horizon=self.horizon, gamma=self.gamma, record=record)


def solve_problem(domain: str | Path, problem: str | Path | None = None, *,
                  gamma: float | None = None, horizon: float | None = None,
                  epsilon: float = DEFAULT_EPSILON,
                  max_states: int = DEFAULT_MAX_STATES) -> SolveReport:
    """Load (paths or shipped names), ground, build the reachable MDP and solve it exactly."""
    start = time.perf_counter()
    loaded = load(domain, problem)
    chosen = loaded.require_problem()
    g, h = planning_settings(chosen, gamma, horizon)
    parsed = time.perf_counter()
    task = ground(loaded.domain, chosen)
    grounded = time.perf_counter()
    mdp = reachable_mdp(task, max_states=max_states)
    reached = time.perf_counter()
    solution = solve(mdp.mdp, g, h, epsilon)
    solved = time.perf_counter()
    seconds = {"parse": parsed - start, "ground": grounded - parsed,
               "reachability": reached - grounded, "planning": solved - reached,
               "total": solved - start}
    return SolveReport(loaded, mdp, solution, g, h, seconds)
