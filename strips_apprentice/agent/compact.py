"""The slot-layout models without their duplicate rows: what the planners solve.

A model on the :class:`~strips_apprentice.agent.environment.SlotLayout` has one row per (state,
ground action), and most of them say the same thing. Every action the model holds inapplicable
in a state (or predicts to change nothing) is one certain self-loop paying the step reward; every
"don't know" is one certain step into the trap paying the trap's entry reward. On a competition
file with hundreds of ground actions that is nearly every row. Rows of one state that are
certain to go to the same next state for the same reward have the same Q-value at every stage,
so only the first of them is kept; entries of probability 0 are dropped.

No value a planner computes changes: each kept row holds the same entries in the same order
(less exact zeros, which add nothing), so values are bitwise equal. Rows stay in layout order,
but for one: a free wait (the row certain to stay where it is for reward 0: a failed attempt or
"nothing happens" where steps cost nothing) comes last in its state. Planners break ties to the
first best row, so where waiting is worth exactly as much as acting (a goal reachable in time
either way, a don't-know worth as much now as later) the agent and the teacher act rather than
sit still until the last steps; every choice is still optimal. Where steps cost something,
waiting ties with acting only where nothing is reachable any more, and the order is the layout's. The compact model's ``row_action`` names each kept row's action,
and ``rows`` maps its rows back to the layout's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from strips_apprentice.grounding import ArrayMDP

if TYPE_CHECKING:
    from strips_apprentice.agent.environment import SlotLayout


@dataclass(frozen=True, eq=False)
class CompactModel:
    mdp: ArrayMDP
    rows: np.ndarray
    """The layout row of each row of ``mdp``."""

    def layout_rows(self, rows: np.ndarray) -> np.ndarray:
        """Rows of ``mdp`` (a policy; -1 where terminal) as layout rows."""
        rows = np.asarray(rows)
        return np.where(rows >= 0, self.rows[np.maximum(rows, 0)], -1)


def compact_model(state_ptr: np.ndarray, row_action: np.ndarray, next_state: np.ndarray,
                  probability: np.ndarray, reward: np.ndarray,
                  action_names: tuple[str, ...]) -> CompactModel:
    """The model of (rows, slots) arrays ``next_state``, ``probability``, ``reward`` on rows
    grouped by ``state_ptr``, with rows certain to reach the same state for the same reward as
    an earlier row of their state dropped, and zero-probability entries dropped."""
    n_rows, _ = probability.shape
    n_states = len(state_ptr) - 1
    row_state = np.repeat(np.arange(n_states, dtype=np.int64), np.diff(state_ptr))
    certain_slot = probability.argmax(axis=1)
    picked = np.arange(n_rows)
    certain = probability[picked, certain_slot] == 1.0
    keep = ~certain
    stays = np.zeros(n_rows, dtype=bool)
    candidates = np.flatnonzero(certain)
    if len(candidates):
        target = next_state[candidates, certain_slot[candidates]].astype(np.int64)
        amount = reward[candidates, certain_slot[candidates]]
        _, amount_code = np.unique(amount, return_inverse=True)
        key = (row_state[candidates] * n_states + target) * (int(amount_code.max()) + 1) \
            + amount_code
        _, first = np.unique(key, return_index=True)  # the first row of every key
        keep[candidates[first]] = True
        stays[candidates] = (target == row_state[candidates]) & (amount == 0)
    rows = np.flatnonzero(keep)
    rows = rows[np.lexsort((rows, stays[rows], row_state[rows]))]  # free waits last
    p = probability[rows]
    present = p > 0
    per_row = present.sum(axis=1)
    row_ptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum(per_row, out=row_ptr[1:])
    new_state_ptr = np.zeros(n_states + 1, dtype=np.int64)
    np.cumsum(np.bincount(row_state[rows], minlength=n_states), out=new_state_ptr[1:])
    mdp = ArrayMDP(new_state_ptr, row_action[rows], row_ptr, next_state[rows][present],
                   p[present], reward[rows][present], action_names, 0)
    return CompactModel(mdp, rows)


def compact_layout(layout: SlotLayout, probability: np.ndarray,
                   reward: np.ndarray | None = None) -> CompactModel:
    """:func:`compact_model` of a model on ``layout`` (its rewards unless ``reward`` is given)."""
    return compact_model(layout.state_ptr, layout.row_action, layout.next_state, probability,
                         layout.reward if reward is None else reward, layout.action_names)


def stage_values(layout: SlotLayout, probability: np.ndarray,
                 stages: list[tuple[np.ndarray, np.ndarray]], gamma: float,
                 horizon: int) -> np.ndarray:
    """Exact values, with ``horizon`` steps to go, of a non-stationary stochastic policy on the
    model of these (rows, slots) layout probabilities: ``stages[t]`` holds (layout rows,
    weights) with t + 1 steps to go, the last stage used beyond. Backups run over the rows the
    policy uses (a few per state), not the whole model."""
    used = np.unique(np.concatenate([rows for rows, _ in stages]))
    n_states = len(layout.state_ptr) - 1
    row_state = np.repeat(np.arange(n_states), np.diff(layout.state_ptr))
    p = probability[used]
    transition = sp.csr_matrix((p.ravel(), layout.next_state[used].ravel(),
                                np.arange(len(used) + 1) * p.shape[1]),
                               shape=(len(used), n_states))
    reward = (p * layout.reward[used]).sum(axis=1)
    indexed = [(np.searchsorted(used, rows), row_state[rows], w) for rows, w in stages]
    values: np.ndarray = np.zeros(n_states)
    for steps_to_go in range(1, horizon + 1):
        q = reward + gamma * (transition @ values)
        position, state, w = indexed[min(steps_to_go, len(indexed)) - 1]
        values = np.bincount(state, weights=w * q[position], minlength=n_states)
    return values
