"""The slot-layout models without their duplicate rows: what the planners solve.

A model on the :class:`~strips_apprentice.agent.layout.SlotLayout` has one row per (state,
ground action) (or per applicable pair, with aggregate rows for the rest: a sparse layout), and
most of them say the same thing. Every action the model holds inapplicable
in a state (or predicts to change nothing) is one certain self-loop (the layout's stay slot)
paying the step reward; every "don't know" is one certain step into the trap (the trap slot)
paying the trap's entry reward. On a competition file with hundreds of ground actions that is
nearly every row. Such rows of one state with the same reward have the same Q-value at every
stage, so only one of them is kept, the one of the lowest action (in a dense layout the first);
entries of probability 0 are dropped.

No value a planner computes changes: each kept row holds the same entries in the same order
(less exact zeros, which add nothing), so values are bitwise equal. Rows stay in action order,
but for one: a free wait (certain to stay for reward 0: a failed attempt or "nothing happens"
where steps cost nothing) comes last in its state. Planners break ties to the first best row, so
where waiting is worth exactly as much as acting (a goal reachable in time either way, a
don't-know worth as much now as later) the agent and the teacher act rather than sit still until
the last steps; every choice is still optimal. Where steps cost something, waiting ties with
acting only where nothing is reachable any more, and the order is the layout's. The compact
model's ``row_action`` names each kept row's action, and ``rows`` maps its rows back to the
layout's.

:func:`best_outcome_rows` turns the rows of a model whose outcome distribution is unknown into
one certain row per possible outcome (the optimistic reading of an unknown distribution over
known outcomes, :mod:`strips_apprentice.agent.agents`); :meth:`StagePolicy.values` values such
rows the same way.

Ordering by action, the compact model of a sparse layout is the dense layout's: the same rows,
named by the same actions, in the same order (tests/agent/test_sparse_layout.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from strips_apprentice.grounding import ArrayMDP

if TYPE_CHECKING:
    from strips_apprentice.agent.layout import SlotLayout


@dataclass(frozen=True, eq=False)
class CompactModel:
    mdp: ArrayMDP
    rows: np.ndarray
    """The layout row of each row of ``mdp``."""

    def layout_rows(self, rows: np.ndarray) -> np.ndarray:
        """Rows of ``mdp`` (a policy; -1 where terminal) as layout rows."""
        rows = np.asarray(rows)
        return np.where(rows >= 0, self.rows[np.maximum(rows, 0)], -1)


def compact_layout(layout: SlotLayout, probability: np.ndarray,
                   reward: np.ndarray | None = None, keys: np.ndarray | None = None
                   ) -> CompactModel:
    """The model of these (rows, slots) probabilities on ``layout`` (its rewards unless
    ``reward`` is given), with the duplicate certain stays and certain trap steps merged.

    ``keys`` (rows,) names the action each row stands for (the layout's ``row_action`` where
    None), -1 for a row that is not there (a sparse layout's aggregate with no member in its
    class). Of a state's rows that are the same certain step, one is kept and named by the
    lowest key among them, the one kept; kept rows are ordered by key within their state (free
    waits last), which for a dense layout is its own order."""
    reward = layout.reward if reward is None else reward
    keys = layout.row_action if keys is None else keys
    n_rows, k = len(probability), layout.max_outcomes
    row_state = layout.row_state
    keep = keys >= 0
    keep[-1] = True  # the trap's own row
    free_wait = np.zeros(n_rows, dtype=bool)
    body = n_rows - 1  # the rows of the (state, action) pairs; the last is the trap's own
    for slot in (k, k + 1) if body else ():
        certain = keep[:body] & (probability[:body, slot] == 1.0)
        amounts = reward[:body, slot]
        values = amounts[certain]
        if not len(values):
            continue
        for amount in values[:1] if np.all(values == values[0]) else np.unique(values):
            same = np.flatnonzero(certain & (amounts == amount))  # by state, then position
            first = np.ones(len(same), dtype=bool)
            first[1:] = row_state[same[1:]] != row_state[same[:-1]]
            starts = np.flatnonzero(first)
            if layout.dense:  # positions are keys: the first of each state has the lowest
                chosen = same[starts]
            else:
                segment = np.cumsum(first) - 1
                lowest = np.minimum.reduceat(keys[same], starts)
                at_lowest = np.flatnonzero(keys[same] == lowest[segment])
                chosen = same[at_lowest[np.unique(segment[at_lowest], return_index=True)[1]]]
            keep[same] = False
            keep[chosen] = True  # the one of each state with the lowest key stays
            if slot == k and amount == 0:
                free_wait[same] = True
    rows = np.flatnonzero(keep)
    state = row_state[rows]
    order = (state * 2 + free_wait[rows]) * (layout.n_actions + 1) + keys[rows]
    if len(order) > 1 and not np.all(order[1:] > order[:-1]):
        rows = rows[np.argsort(order, kind="stable")]  # free waits last in their state
        state = row_state[rows]
    p = probability[rows]
    present = p > 0
    row_ptr = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum(present.sum(axis=1), out=row_ptr[1:])
    state_ptr = np.zeros(layout.n_states + 2, dtype=np.int64)
    np.cumsum(np.bincount(state, minlength=layout.n_states + 1), out=state_ptr[1:])
    mdp = ArrayMDP(state_ptr, keys[rows].astype(np.int32), row_ptr,
                   layout.next_state[rows][present], p[present], reward[rows][present],
                   layout.action_names, 0)
    return CompactModel(mdp, rows)


def best_outcome_rows(compact: CompactModel, optimistic: np.ndarray) -> CompactModel:
    """The model with each row whose layout row is flagged ``optimistic`` split into one certain
    row per entry (its possible outcomes), in place and in entry order, all naming the row's
    action: a planner's best row of the state is then the best outcome of that action, so the
    value of the flagged (state, action) is max over its outcomes of r + gamma V(s'), an upper
    bound on its value under any distribution over them. Entries keep their successors and
    rewards; only their probabilities become 1."""
    mdp = compact.mdp
    flagged = optimistic[compact.rows]
    if not flagged.any():
        return compact
    entries = np.diff(mdp.row_ptr)
    old = np.repeat(np.arange(mdp.n_rows), np.where(flagged, entries, 1))  # old row per new
    split = flagged[old]
    per_row = np.where(split, 1, entries[old])
    row_ptr = np.zeros(len(old) + 1, dtype=np.int64)
    np.cumsum(per_row, out=row_ptr[1:])
    entry_flag = np.repeat(flagged, entries)
    probability = np.where(entry_flag, 1.0, mdp.probability)
    state_ptr = np.zeros_like(mdp.state_ptr)
    np.cumsum(np.bincount(mdp.row_state[old], minlength=mdp.n_states), out=state_ptr[1:])
    return CompactModel(ArrayMDP(state_ptr, mdp.row_action[old], row_ptr, mdp.next_state,
                                 probability, mdp.reward, mdp.action_names, mdp.initial_state,
                                 mdp.goal), compact.rows[old])


@dataclass(frozen=True, eq=False)
class StagePolicy:
    """A non-stationary stochastic policy on a layout, indexed once for exact evaluation in any
    model of the layout. Each state has at most ``width`` weighted rows per stage (the
    teacher's: its row and its noisy twin): ``first`` holds them with 1 step to go, as
    (states, width) positions into ``used`` (``len(used)``: none, a 0 the backups append) and
    weights, and ``changes[t - 1]`` the
    states whose rows differ with t + 1 steps to go (the last stage used beyond), with their
    new positions and weights. Backups run over the rows the policy uses (a few per state), not
    the whole model; a stage costs the bytes of the states it changes."""

    used: np.ndarray
    first: tuple[np.ndarray, np.ndarray]
    changes: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]
    n_states: int

    @classmethod
    def of(cls, layout: SlotLayout, first: tuple[np.ndarray, np.ndarray],
           changes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]] = ()) -> StagePolicy:
        """From layout rows: ``first`` ((states, width) rows, -1 where none, and weights) and
        per later stage (changed states, their (n, width) rows and weights)."""
        pieces = [first[0][first[0] >= 0]] + [rows[rows >= 0] for _, rows, _ in changes]
        used = np.unique(np.concatenate(pieces)) if pieces else np.zeros(0, dtype=np.int64)

        def position(rows: np.ndarray) -> np.ndarray:
            return np.where(rows >= 0, np.searchsorted(used, rows), len(used))

        n_states = len(layout.state_ptr) - 1
        return cls(used, (position(first[0]), first[1]),
                   tuple((states, position(rows), w) for states, rows, w in changes), n_states)

    def values(self, layout: SlotLayout, probability: np.ndarray, gamma: float,
               horizon: int, reward: np.ndarray | None = None,
               optimistic: np.ndarray | None = None) -> np.ndarray:
        """Its values with ``horizon`` steps to go in the model of these (rows, slots) layout
        probabilities (and rewards; the layout's where None). A layout row flagged in
        ``optimistic`` is worth its best possible outcome (the slots of positive probability),
        as :func:`best_outcome_rows` plans it."""
        used, n_states = self.used, self.n_states
        p = probability[used]
        import scipy.sparse as sp  # imported when first needed: a fast start

        transition = sp.csr_matrix((p.ravel(), layout.next_state[used].ravel(),
                                    np.arange(len(used) + 1) * p.shape[1]),
                                   shape=(len(used), n_states))
        rewards = (layout.reward if reward is None else reward)[used]
        expected = (p * rewards).sum(axis=1)
        best = (np.flatnonzero(optimistic[used]) if optimistic is not None
                else np.zeros(0, dtype=np.int64))
        # per slot, a column: a max over a few columns beats a reduction along the rows' axis
        best_next = list(layout.next_state[used[best]].T)
        best_reward = list(np.where(p[best] > 0, rewards[best], -np.inf).T)
        # position len(used) (no row) reads the 0 appended to q: one gather per stage
        none = len(used)
        position, weight = self.first[0].copy(), self.first[1].copy()
        q = np.zeros(none + 1)
        values: np.ndarray = np.zeros(n_states)
        for steps_to_go in range(1, horizon + 1):
            q[:none] = expected + gamma * (transition @ values)
            if len(best):
                top = best_reward[0] + gamma * values[best_next[0]]
                for r, nxt in zip(best_reward[1:], best_next[1:], strict=True):
                    np.maximum(top, r + gamma * values[nxt], out=top)
                q[best] = top
            if 2 <= steps_to_go <= len(self.changes) + 1:
                states, pos, w = self.changes[steps_to_go - 2]
                position[states], weight[states] = pos, w
            weighted = weight * q[position]
            values = weighted[:, 0].copy()  # the columns added in order: the sums' own order
            for column in range(1, weighted.shape[1]):
                values += weighted[:, column]
        return values
