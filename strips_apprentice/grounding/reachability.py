"""The states reachable from the initial state, and the MDP over them (breadth first, in layers).

Every layer is expanded with array operations: for each ground action, the frontier rows where its
precondition holds, then each outcome applied to all of them at once. New states are found by
sorting their keys (a state row seen as one ``uint64`` or as raw bytes) against the known ones.
Goal states are absorbing and not expanded. A dead end (no applicable action) is terminal, or,
when the domain charges a step reward, keeps paying it through a self-loop of the pseudo-action
``(no applicable action)``. The state limit is checked after every layer, before
the next one is built, so a problem too large for memory stops with a :class:`GroundingError`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from strips_apprentice.errors import GroundingError
from strips_apprentice.grounding.mdp import ArrayMDP
from strips_apprentice.grounding.task import GroundTask

DEFAULT_MAX_STATES = 2_000_000


def state_keys(rows: np.ndarray) -> np.ndarray:
    """One sortable key per state row: the word itself, or the row's bytes."""
    rows = np.ascontiguousarray(rows, dtype=np.uint64)
    if rows.shape[1] == 1:
        return rows[:, 0].copy()
    return rows.view(np.dtype((np.void, rows.shape[1] * 8))).ravel()


class StateIndex:
    """State rows -> ids, kept as sorted keys for vectorised look-up."""

    def __init__(self, n_words: int) -> None:
        self.n_words = n_words
        self.rows: list[np.ndarray] = []
        self.count = 0
        self._keys = state_keys(np.zeros((0, n_words), dtype=np.uint64))
        self._ids = np.zeros(0, dtype=np.int64)

    @classmethod
    def of_rows(cls, rows: np.ndarray) -> StateIndex:
        """An index whose ids are the rows' positions (rows must be distinct)."""
        index = cls(rows.shape[1])
        keys = state_keys(rows)
        order = np.argsort(keys, kind="stable")
        index._keys, index._ids = keys[order], order.astype(np.int64)
        index.rows, index.count = [np.ascontiguousarray(rows)], len(rows)
        return index

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """Ids of the keys, -1 where unknown."""
        pos = np.searchsorted(self._keys, keys)
        pos_clipped = np.minimum(pos, max(len(self._keys) - 1, 0))
        found = (pos < len(self._keys))
        if len(self._keys):
            found &= self._keys[pos_clipped] == keys
        return np.where(found, self._ids[pos_clipped] if len(self._ids) else -1, -1)

    def add(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add the rows not yet known. Returns the ids of the added rows (in key order) and the
        id of every row given."""
        keys, first, inverse = np.unique(state_keys(rows), return_index=True,
                                         return_inverse=True)
        ids = self.lookup(keys)  # sorted probes: cheap
        new = ids < 0
        added = np.arange(self.count, self.count + int(new.sum()), dtype=np.int64)
        ids[new] = added
        pos = np.searchsorted(self._keys, keys[new])
        self._keys = np.insert(self._keys, pos, keys[new])
        self._ids = np.insert(self._ids, pos, added)
        self.rows.append(np.ascontiguousarray(rows[first[new]]))
        self.count += len(added)
        return added, ids[np.asarray(inverse).reshape(-1)]

    def all_rows(self) -> np.ndarray:
        if not self.rows:
            return np.zeros((0, self.n_words), dtype=np.uint64)
        return np.concatenate(self.rows)


@dataclass(frozen=True, eq=False)
class GroundMDP:
    """A task's reachable MDP: ``states[i]`` is the state row of MDP state ``i`` (0 is s0)."""

    task: GroundTask
    mdp: ArrayMDP
    states: np.ndarray
    depth: int

    def describe(self, state: int) -> str:
        atoms = self.task.true_atoms(self.states[state])
        return " ".join(map(str, atoms)) or "(no fluent true)"


def reachable_mdp(task: GroundTask, max_states: int = DEFAULT_MAX_STATES,
                  progress: Callable[[int], None] | None = None) -> GroundMDP:
    """Breadth-first expansion from ``task.initial_state`` into an :class:`ArrayMDP`;
    ``progress(n_states)`` is called after every layer with the number of states found so far."""
    index = StateIndex(task.n_words)
    index.add(task.initial_state[None, :])
    goal_flags = [task.is_goal(task.initial_state[None, :])]
    frontier = np.zeros(1, dtype=np.int64)
    frontier_rows = task.initial_state[None, :].copy()
    chunks: list[tuple[np.ndarray, ...]] = []
    depth = 0
    while len(frontier):
        expand = ~goal_flags[-1]  # the frontier is the last layer's new states, in order
        sources, rows = frontier[expand], frontier_rows[expand]
        layer = []  # (src ids, action id, next rows (n*K, W), probs (n, K), rewards (n, K))
        for action_id, action in enumerate(task.actions):
            applicable = np.flatnonzero(action.applicable(rows))
            if not len(applicable):
                continue
            nexts, probs, rewards = action.successors(rows[applicable])
            layer.append((sources[applicable], action_id, nexts, probs, rewards))
        if not layer:
            break
        all_next = np.concatenate([n.reshape(-1, task.n_words) for _, _, n, _, _ in layer])
        new_ids, next_ids = index.add(all_next)
        if progress is not None:
            progress(index.count)
        if index.count > max_states:
            raise GroundingError(
                f"more than {max_states:,} reachable states (found {index.count:,} within "
                f"{depth + 1} steps of the initial state); raise --max-states or solve a "
                "smaller problem")
        new_rows = index.rows[-1]
        goal_flags.append(task.is_goal(new_rows))
        offset = 0
        for src, action_id, _, probs, rewards in layer:
            n, k = probs.shape
            ids = next_ids[offset: offset + n * k].reshape(n, k)
            offset += n * k
            chunks.append(_merge_outcomes(src, action_id, ids, probs, rewards))
        frontier = new_ids
        frontier_rows = new_rows
        depth += 1
    states = index.all_rows()
    is_goal = np.concatenate(goal_flags)
    return GroundMDP(task, _assemble(task, chunks, len(states), is_goal), states, depth)


def _merge_outcomes(src: np.ndarray, action_id: int, ids: np.ndarray, probs: np.ndarray,
                    rewards: np.ndarray) -> tuple[np.ndarray, ...]:
    """One row per source state; outcomes with the same next state and reward are merged into
    the first of them (probabilities added in outcome order), the rest keeping their order.

    Sorting by (row, next state, reward) groups the equal ones: O(n K log(n K)) where comparing
    every pair of outcomes was O(n K^2) (SysAdmin's 512 outcomes per action)."""
    n, k = probs.shape
    flat_p = probs.ravel()
    position = np.flatnonzero(flat_p > 0)  # flat index: row * k + outcome
    row, nxt, rew, p = position // k, ids.ravel()[position], rewards.ravel()[position], \
        flat_p[position]
    order = np.lexsort((rew, nxt, row))  # stable: within a group, outcome order is kept
    row, nxt, rew, p, position = row[order], nxt[order], rew[order], p[order], position[order]
    first = np.ones(len(row), dtype=bool)
    first[1:] = (row[1:] != row[:-1]) | (nxt[1:] != nxt[:-1]) | (rew[1:] != rew[:-1])
    starts = np.flatnonzero(first)
    # bincount adds in array order, as the pairwise loop did (reduceat may sum pairwise)
    merged = np.bincount(np.cumsum(first) - 1, weights=p, minlength=len(starts))
    back = np.lexsort((position[starts], row[starts]))  # groups in their first outcome's order
    starts, merged = starts[back], merged[back]
    return (src, np.full(len(src), action_id, dtype=np.int32),
            np.bincount(row[starts], minlength=n), nxt[starts].astype(np.int32), merged,
            rew[starts])


def _dead_end_chunk(task: GroundTask, chunks: list[tuple[np.ndarray, ...]], n_states: int,
                    is_goal: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """With a step reward, a state where no action applies still costs it at every step left
    (every attempt is charged and changes nothing): one self-loop row of the pseudo-action
    :data:`STUCK` per such dead end. Without a step reward dead ends stay terminal (value 0)."""
    if not task.step_reward:
        return None
    has_rows = np.zeros(n_states, dtype=bool)
    for chunk in chunks:
        has_rows[chunk[0]] = True
    dead = np.flatnonzero(~has_rows & ~is_goal)
    if not len(dead):
        return None
    n = len(dead)
    return (dead, np.full(n, len(task.actions), dtype=np.int32), np.ones(n, dtype=np.int64),
            dead.astype(np.int32), np.ones(n), np.zeros(n))


STUCK = "(no applicable action)"


def _assemble(task: GroundTask, chunks: list[tuple[np.ndarray, ...]], n_states: int,
              is_goal: np.ndarray) -> ArrayMDP:
    """The ArrayMDP of the chunks, rows sorted by (state, action). Consumes ``chunks``: their
    per-row arrays are dropped once gathered, and each entry field (reward, next state,
    probability) is scattered chunk by chunk into its final array while the chunk's own copy is
    dropped, so the peak stays near the size of the chunks instead of three copies of them."""
    names = tuple(a.name for a in task.actions)
    stuck = _dead_end_chunk(task, chunks, n_states, is_goal)
    if stuck is not None:
        chunks.append(stuck)
        names = (*names, STUCK)
    if not chunks:
        return ArrayMDP(np.zeros(n_states + 1, dtype=np.int64), np.zeros(0, dtype=np.int32),
                        np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int32), np.zeros(0),
                        np.zeros(0), names, 0, is_goal)
    # per-row arrays in 32 bits where the sizes allow (they are 5 or 6 per state)
    small = np.int32 if n_states < 2**31 else np.int64
    row_src = np.concatenate([c[0] for c in chunks], dtype=small)
    row_act = np.concatenate([c[1] for c in chunks])
    counts: np.ndarray = np.concatenate([c[2] for c in chunks], dtype=small)
    fields: list[list[np.ndarray | None]] = [[c[5] for c in chunks], [c[3] for c in chunks],
                                             [c[4] for c in chunks]]
    sizes = [len(c[0]) for c in chunks]
    chunks.clear()  # the per-row arrays go; the entry fields live on in ``fields``
    order = np.lexsort((row_act, row_src)).astype(small)
    row_ptr = np.zeros(len(order) + 1, dtype=np.int64)
    np.cumsum(counts[order], out=row_ptr[1:])
    total = int(row_ptr[-1])
    start_of = np.empty(len(order), dtype=np.int32 if total < 2**31 else np.int64)
    start_of[order] = row_ptr[:-1]  # the new first entry of each chunk row
    local: np.ndarray = np.cumsum(counts, dtype=small) - counts  # each row's first entry...
    bounds: np.ndarray = np.cumsum([0, *sizes])
    local -= np.repeat(local[bounds[:-1]], sizes)  # ...counted from the chunk's start

    def place(values: list[np.ndarray | None], dtype: type,
              transform: Callable[[int, np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        out: np.ndarray = np.empty(total, dtype=dtype)
        for k, chunk in enumerate(values):
            assert chunk is not None
            values[k] = None  # dropped once placed
            rows = slice(bounds[k], bounds[k + 1])
            dest = np.repeat(start_of[rows] - local[rows], counts[rows]) + np.arange(len(chunk))
            out[dest] = chunk if transform is None else transform(k, chunk)
        return out

    ids = fields[1]
    rew = place(fields[0], np.float64, lambda k, r: (r + task.step_reward
                                                       + task.goal_reward * is_goal[ids[k]]))
    nxt = place(ids, np.int32)
    prob = place(fields[2], np.float64)
    state_ptr = np.concatenate(([0], np.cumsum(np.bincount(row_src, minlength=n_states))))
    return ArrayMDP(
        state_ptr=state_ptr.astype(np.int64),
        row_action=row_act[order],
        row_ptr=row_ptr,
        next_state=nxt,
        probability=prob,
        reward=rew,
        action_names=names,
        initial_state=0,
        goal=is_goal,
    )
