"""Monte-Carlo runs of a policy on an :class:`~strips_apprentice.grounding.mdp.ArrayMDP`.

All randomness comes from the ``numpy.random.Generator`` passed in: the same seed gives the same
runs. Episodes run side by side as arrays; an episode ends at a terminal state or the horizon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.planning.backup import Solution


@dataclass(frozen=True, eq=False)
class Step:
    """One step of a recorded run: in ``state``, ``action`` (its name) paid ``reward`` and led to
    ``next_state``."""

    state: int
    action: str
    reward: float
    next_state: int


@dataclass(frozen=True, eq=False)
class Rollouts:
    """``returns[i]`` is sum_t gamma^t r_t of episode i; ``steps[i]`` its length."""

    returns: np.ndarray
    steps: np.ndarray
    reached_goal: np.ndarray
    trajectory: list[Step] = field(default_factory=list)  # episode 0, when recorded

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))

    @property
    def return_std(self) -> float:
        return float(np.std(self.returns, ddof=1)) if len(self.returns) > 1 else 0.0

    @property
    def goal_rate(self) -> float:
        return float(np.mean(self.reached_goal))


def _draw(start: np.ndarray, end: np.ndarray, weights: np.ndarray,
          rng: np.random.Generator) -> np.ndarray:
    """One index in each segment ``start[i] : end[i]`` of ``weights``, by inverse CDF (walking
    the few entries of each segment, which stays exact where a global cumsum would not)."""
    u = rng.random(len(start))
    idx = start.copy()
    acc = weights[idx].copy()
    while True:
        move = (u >= acc) & (idx + 1 < end)
        if not move.any():
            return idx
        idx[move] += 1
        acc[move] += weights[idx[move]]


def sample_entries(mdp: ArrayMDP, rows: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One outcome entry per row, drawn with the rows' probabilities."""
    return _draw(mdp.row_ptr[rows], mdp.row_ptr[rows + 1], mdp.probability, rng)


def _choose_rows(mdp: ArrayMDP, policy: np.ndarray, states: np.ndarray, steps_to_go: int,
                 rng: np.random.Generator) -> np.ndarray:
    if policy.ndim == 2:
        return policy[min(steps_to_go, len(policy)) - 1][states].astype(np.int64)
    if np.issubdtype(policy.dtype, np.integer):
        return policy[states].astype(np.int64)
    # stochastic: weights per row; pick a row of each state
    return _draw(mdp.state_ptr[states], mdp.state_ptr[states + 1], policy, rng)


def simulate(mdp: ArrayMDP, policy: np.ndarray | Solution, rng: np.random.Generator,
             episodes: int = 1, horizon: float = math.inf, gamma: float = 1.0,
             start: int | None = None, record: bool = False,
             max_steps: int = 100_000) -> Rollouts:
    """Run ``episodes`` episodes of ``policy`` from ``start`` (the MDP's initial state).

    ``policy`` is a :class:`Solution` (its non-stationary stages are used when it has them) or a
    policy array as in :mod:`strips_apprentice.planning.solvers`. An infinite horizon is cut at
    ``max_steps``.
    """
    if isinstance(policy, Solution):
        policy = policy.stages if policy.stages is not None else policy.policy
    policy = np.asarray(policy)
    if episodes < 1:
        raise PlanningError(f"episodes must be at least 1, not {episodes}")
    limit = max_steps if math.isinf(horizon) else int(horizon)
    states = np.full(episodes, mdp.initial_state if start is None else start, dtype=np.int64)
    returns = np.zeros(episodes)
    steps = np.zeros(episodes, dtype=np.int64)
    discount = 1.0
    trajectory: list[Step] = []
    for t in range(limit):
        alive = np.flatnonzero(~mdp.terminal[states])
        if not len(alive):
            break
        rows = _choose_rows(mdp, policy, states[alive], limit - t, rng)
        if np.any(rows < 0):
            raise PlanningError("the policy has no action for a non-terminal state")
        entries = sample_entries(mdp, rows, rng)
        rewards = mdp.reward[entries]
        returns[alive] += discount * rewards
        steps[alive] += 1
        if record and len(alive) and alive[0] == 0:
            trajectory.append(Step(int(states[0]), mdp.action_names[mdp.row_action[rows[0]]],
                                   float(rewards[0]), int(mdp.next_state[entries[0]])))
        states[alive] = mdp.next_state[entries]
        discount *= gamma
    goal = mdp.goal[states] if mdp.goal is not None else np.zeros(episodes, dtype=bool)
    return Rollouts(returns, steps, goal, trajectory)
