"""The problems a search runs on: what it needs to know of one (:class:`SearchModel`), and the
two adapters, a ground task's lazily generated states (:class:`TaskModel`) and any explicit
:class:`~strips_apprentice.grounding.mdp.ArrayMDP` (:class:`ArrayModel`).

Each adapter names the distances it offers (``heuristics``: name -> a builder of a
:class:`~strips_apprentice.planning.heuristics.Heuristic`); the search is handed the built
object (:func:`heuristic_of`), never a name to look up inside the adapter.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from typing import Protocol

import numpy as np

from strips_apprentice.errors import GroundingError, PlanningError
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.successors import Expansion, Successors
from strips_apprentice.planning.backup import ranges, row_entries, sorted_unique
from strips_apprentice.planning.heuristics import (
    Blind,
    ExactDistance,
    GoalCount,
    Heuristic,
    HMax,
    RewardBounds,
    Weighted,
)

HEURISTICS = ("hmax", "blind")
"""The admissible heuristics (the CLI's ``--heuristic``): h_max (on an explicit MDP, the exact
distance) and blind."""
GUIDE = "goalcount"
"""The distance guiding the policy search of
:func:`~strips_apprentice.planning.search.maxprob.maxprob_search` (goal atoms missing)."""
GUIDE_WEIGHT = 8.0
"""Steps per missing goal atom in that guide: a tuning constant, not a bound (IPPC-2008
blocksworld p05 to epsilon 1e-3: weight 3 took 13.4 s, 5 took 1.1 s, 8 took 0.65 s and 118
states expanded; 1 and 2 did not finish in 2 minutes)."""


class SearchModel(Protocol):
    """What the search needs to know of a problem: states are rows of ``n_words`` words."""

    n_words: int
    initial_state: np.ndarray
    action_names: tuple[str, ...]
    bounds: RewardBounds
    goal_reward_only: bool
    """Whether the only reward is a constant ``goal_reward`` > 0 on entering the goal."""
    goal_reward: float
    heuristics: Mapping[str, Callable[[], Heuristic]]
    """The distances of :data:`HEURISTICS` and :data:`GUIDE`, each built on first use."""

    def is_goal(self, rows: np.ndarray) -> np.ndarray: ...

    def expand(self, rows: np.ndarray) -> Expansion: ...


def heuristic_of(model: SearchModel, heuristic: Heuristic | str) -> Heuristic:
    """``heuristic`` itself, or the model's distance of that name."""
    if not isinstance(heuristic, str):
        return heuristic
    if heuristic not in model.heuristics:
        raise PlanningError(f"unknown heuristic '{heuristic}'; choose one of "
                            f"{', '.join(HEURISTICS)}")
    return model.heuristics[heuristic]()


def heuristic_name(heuristic: Heuristic | str) -> str:
    """The name a search reports for its heuristic."""
    return heuristic if isinstance(heuristic, str) else type(heuristic).__name__


class TaskModel:
    """A ground task searched through :class:`Successors`; ``hmax``, ``blind`` and the
    goal-count guide; ``progress`` follows the states expanded; past ``max_rounds`` calls of
    :meth:`expand` (rounds of expansion: one per ILAO* iteration that meets tips, one per batch
    LRTDP expands, when it meets an unexpanded node) the next one is refused, with the count."""

    def __init__(self, successors: Successors,
                 progress: Callable[[int], None] | None = None,
                 max_rounds: int | None = None) -> None:
        self.successors = successors
        self.progress = progress
        """Called with the states expanded so far after every expansion (a progress line)."""
        self.expanded = 0
        self.rounds = 0
        self.max_rounds = max_rounds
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
        self.heuristics: Mapping[str, Callable[[], Heuristic]] = {
            "hmax": functools.cache(lambda: HMax(task)),
            "blind": functools.cache(lambda: Blind(self.is_goal)),
            GUIDE: functools.cache(lambda: Weighted(GoalCount(task), GUIDE_WEIGHT)),
        }

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.successors.is_goal(rows)

    def expand(self, rows: np.ndarray) -> Expansion:
        if self.max_rounds is not None and self.rounds >= self.max_rounds:
            raise GroundingError(f"the search expanded {self.expanded:,} states in "
                                 f"{self.rounds:,} rounds of expansion, its cap")
        expansion = self.successors.expand(rows)
        self.rounds += 1
        self.expanded += len(rows)
        if self.progress is not None:
            self.progress(self.expanded)
        return expansion


class ArrayModel:
    """Any :class:`ArrayMDP` as a search model: a state row is the state's id. Its terminal
    states are the "goal" of the heuristics (nothing is paid after them), and ``hmax`` (and the
    guide) is the exact distance in the all-outcomes determinization."""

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
        entry_rewards = sorted_unique(mdp.reward[entering])
        self.goal_reward = float(entry_rewards[0]) if len(entry_rewards) == 1 else 0.0
        self.goal_reward_only = self.goal_reward > 0 and not mdp.reward[~entering].any()
        exact = functools.cache(lambda: ExactDistance(mdp))
        self.heuristics: Mapping[str, Callable[[], Heuristic]] = {
            "hmax": exact, "blind": functools.cache(lambda: Blind(self.is_goal)), GUIDE: exact}

    def is_goal(self, rows: np.ndarray) -> np.ndarray:
        return self.mdp.terminal[rows[:, 0].astype(np.int64)]

    def expand(self, rows: np.ndarray) -> Expansion:
        mdp = self.mdp
        states = rows[:, 0].astype(np.int64)
        counts = mdp.state_ptr[states + 1] - mdp.state_ptr[states]
        r = ranges(mdp.state_ptr[states], counts)
        e, ne = row_entries(mdp.row_ptr, r)
        return Expansion(np.repeat(np.arange(len(states)), counts), mdp.row_action[r],
                         np.concatenate(([0], np.cumsum(ne))).astype(np.int64),
                         mdp.next_state[e].astype(np.uint64)[:, None], mdp.probability[e],
                         mdp.reward[e])

