"""Strong and strong-cyclic planning (FOND) over an array MDP's outcome graph.

A FOND action's effect is ``(oneof e1 ... en)``: the environment picks the branch, with no
probability. The equal-probability reading (the default elsewhere) maximises an expectation that
the environment owes nobody; FOND planners answer another question instead (Cimatti, Pistore,
Roveri and Traverso, "Weak, strong, and strong cyclic planning via symbolic model checking",
AIJ 147, 2003):

- a **strong** solution reaches the goal in at most k steps whatever the branches: it exists from
  a state iff it is a goal, or some action's every outcome has a strong solution (a backward
  AND-OR fixpoint; k is the worst case, layer by layer);
- a **strong-cyclic** solution may loop, but never leaves the states from which the goal stays
  reachable: under fairness (no branch is starved forever), every run reaches the goal. Its
  states are the greatest set W such that, using only the actions whose every outcome stays in W,
  the goal is reachable from every state of W (the outer greatest fixpoint of Cimatti et al.).

Every outcome with positive probability is one the environment may pick: for a file of ``oneof``
effects, which the loader reads with equal probabilities, that is exactly the FOND model; a
``probabilistic`` branch is then read as possible too. Terminal states (no actions) that are not
goals are dead ends. Rewards are ignored: FOND asks whether the goal can be guaranteed, not at
what price.

The policy: at a state with a strong solution, an action of the least worst case; elsewhere in
W, an action that stays in W and has an outcome one step nearer the goal (a breadth-first layer
of the final backward search), so that every state of W keeps a path to the goal under the
policy itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from strips_apprentice.errors import PlanningError
from strips_apprentice.grounding.mdp import ArrayMDP

UNSOLVED = np.iinfo(np.int64).max
"""``worst_case_steps`` of a state without a strong solution."""


@dataclass(frozen=True)
class FondSolution:
    """``policy[s]``: the chosen row (as in :class:`~strips_apprentice.planning.Solution`),
    -1 at goals, dead ends and states outside the strong-cyclic set. ``strong_cyclic[s]``: s is in
    the greatest strong-cyclic set W; ``worst_case_steps[s]``: steps a strong solution needs at
    most, :data:`UNSOLVED` without one; ``iterations``: rounds of the outer fixpoint."""

    policy: np.ndarray
    strong_cyclic: np.ndarray
    worst_case_steps: np.ndarray
    goal: np.ndarray
    iterations: int
    distance: np.ndarray = field(repr=False)  # the layer of each state in W's backward search

    def kind(self, state: int) -> str:
        """``"goal"``, ``"strong"``, ``"strong-cyclic"`` or ``"none"``."""
        if self.goal[state]:
            return "goal"
        if self.worst_case_steps[state] != UNSOLVED:
            return "strong"
        return "strong-cyclic" if self.strong_cyclic[state] else "none"


def _rows_all(mdp: ArrayMDP, flags: np.ndarray) -> np.ndarray:
    """Per row: every outcome's next state has ``flags``."""
    if not mdp.n_rows:
        return np.zeros(0, dtype=bool)
    return np.logical_and.reduceat(flags[mdp.next_state], mdp.row_ptr[:-1])


def _rows_any(mdp: ArrayMDP, flags: np.ndarray) -> np.ndarray:
    if not mdp.n_rows:
        return np.zeros(0, dtype=bool)
    return np.logical_or.reduceat(flags[mdp.next_state], mdp.row_ptr[:-1])


def _backward_layers(mdp: ArrayMDP, seeds: np.ndarray, every: bool,
                     allowed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Layers back from the ``seeds`` (layer 0): a state without a layer gets layer d once one
    of its rows (among the ``allowed`` rows) has every outcome (``every``) or some outcome in a
    layer below d. Returns each state's layer (UNSOLVED where it never gets one) and the first
    row that gave it (-1 for the seeds and the unsolved)."""
    row_state = mdp.row_state
    reduce = _rows_all if every else _rows_any
    layer = np.full(mdp.n_states, UNSOLVED, dtype=np.int64)
    layer[seeds] = 0
    first_row = np.full(mdp.n_states, -1, dtype=np.int64)
    d = 0
    while True:
        d += 1
        solved = layer != UNSOLVED
        ready = reduce(mdp, solved) & ~solved[row_state]
        if allowed is not None:
            ready &= allowed
        if not ready.any():
            return layer, first_row
        rows = np.flatnonzero(ready)
        new_states, first = np.unique(row_state[rows], return_index=True)
        layer[new_states] = d
        first_row[new_states] = rows[first]


def _possible(mdp: ArrayMDP) -> ArrayMDP:
    """The MDP without its zero-probability entries (a branch that cannot happen is no choice
    of the environment's); rows keep at least one entry, since each row's mass is 1."""
    keep = mdp.probability > 0
    if keep.all():
        return mdp
    counts = np.add.reduceat(keep.astype(np.int64), mdp.row_ptr[:-1])
    return ArrayMDP(mdp.state_ptr, mdp.row_action,
                    np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
                    mdp.next_state[keep], mdp.probability[keep], mdp.reward[keep],
                    mdp.action_names, mdp.initial_state, mdp.goal)


def strong_cyclic_plan(mdp: ArrayMDP, goal: np.ndarray | None = None) -> FondSolution:
    """Strong and strong-cyclic solutions of every state (module docstring). ``goal`` (S,) bool
    defaults to ``mdp.goal``."""
    goal = mdp.goal if goal is None else goal
    if goal is None:
        raise PlanningError("strong-cyclic planning needs the goal states (ArrayMDP.goal)")
    goal = np.asarray(goal, dtype=bool)
    if goal.shape != (mdp.n_states,):
        raise PlanningError(f"the goal has {goal.shape} flags for {mdp.n_states} states")
    mdp = _possible(mdp)
    row_state = mdp.row_state
    n_states = mdp.n_states

    # strong: backward layers; a row qualifies once every outcome is solved
    steps, strong_row = _backward_layers(mdp, goal, every=True)

    # strong-cyclic: the greatest W from which the goal stays reachable on rows kept in W
    inside = np.ones(n_states, dtype=bool)  # W, shrinking
    inside[mdp.terminal & ~goal] = False  # dead ends
    iterations = 0
    while True:
        iterations += 1
        safe = _rows_all(mdp, inside) & inside[row_state]
        distance, progress_row = _backward_layers(mdp, goal & inside, every=False, allowed=safe)
        reached = distance != UNSOLVED
        if np.array_equal(reached, inside):
            break
        inside = reached

    policy = np.where(steps != UNSOLVED, strong_row, progress_row)
    policy[goal] = -1
    return FondSolution(policy=policy, strong_cyclic=inside, worst_case_steps=steps, goal=goal,
                        iterations=iterations, distance=distance)
