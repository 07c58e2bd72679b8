"""The memory a learning task takes, estimated before it is allocated, so that ``learn``
refuses a problem over its memory budget (``--max-memory``) instead of being killed.

The learning environment, its layout and the agent's mixed model hold arrays per layout row (a
dense layout's every reachable (state, ground action) pair, a sparse one's applicable pairs and
two aggregate rows per state, :class:`~strips_apprentice.agent.environment.SlotLayout`): per
row, the outcome slots' successors, probabilities and rewards, the layout's row, and the
agent's row with the transient arrays of building and compacting its model
(:func:`bytes_per_pair`). That is the whole of it but for a few arrays per
state; it is checked against the same :class:`~strips_apprentice.grounding.budget.MemoryBudget`
the reachable MDP was built under.
"""

from __future__ import annotations

from collections.abc import Callable

from strips_apprentice.grounding.budget import MemoryBudget


def bytes_per_pair(outcomes: int, parts: int, reward_terms: int, reward_features: int,
                   factored: bool) -> int:
    """Bytes per (state, action) pair with ``outcomes`` slots (K) and ``parts`` active parts
    at most (J); ``reward_features`` where rewards are learned (0 otherwise)."""
    k, j = outcomes, parts
    slots = k + 2
    environment = (36 * k + 2 * k * reward_terms + 4 * j + 2 + 2 * k * j * factored
                   + 16 * k * reward_features)
    layout = 20 * slots + 12  # next state, reward and true probability per slot; row arrays
    agent = (24 + 4 * j + k  # row state, action, keys, flags
             + 8 * slots + 8 * slots + 16 * k  # the mixed model and its transient arrays
             + 20 * slots  # the compact model planned on (at most as many rows)
             + 8 * k * reward_features)
    return environment + layout + agent


def check_learning_memory(budget: MemoryBudget, held: int, n_rows: int, per_row: int, *,
                          n_states: int, n_actions: int, dense: bool,
                          so_far: bool = False) -> None:
    """Refuse (a :class:`~strips_apprentice.errors.GroundingError` naming the budget) when the
    learning arrays of ``n_rows`` layout rows would not fit beside ``held`` bytes; ``so_far``:
    the states are those found so far (more may follow)."""
    needed = n_rows * per_row
    if held + needed <= budget.limit:
        return
    least = "at least " if so_far else ""
    what = (f"{least}{n_states:,} reachable states times {n_actions:,} ground actions are "
            f"{least}{n_rows:,} (state, action) pairs" if dense else
            f"{least}{n_states:,} reachable states have {least}{n_rows:,} rows (a row per "
            "(state, action) pair that applies, two for the rest of a state's pairs)")
    budget.refuse(held, needed, f"{what}, each with its outcome slots in the learning "
                  "environment and the agent's model",
                  "learn on a smaller problem of the domain and carry the learners over "
                  "(--save-learners, --load-learners)")


def reachability_watch(budget: MemoryBudget, rows_per_state: int, per_row: int,
                       per_state: int = 0, dense: bool = False) -> Callable[[int], None]:
    """A ``progress`` callback of the reachable MDP's breadth-first expansion that refuses as
    soon as the states found so far are too many for the learning arrays (``rows_per_state``
    and ``per_row`` lower bounds; ``per_state`` the bytes held per state, its row, index entry
    and features): a problem far over the budget is refused early, not after its whole
    expansion."""

    def watch(n_states: int) -> None:
        check_learning_memory(budget, n_states * per_state, n_states * rows_per_state, per_row,
                              n_states=n_states, n_actions=rows_per_state, dense=dense,
                              so_far=True)

    return watch
