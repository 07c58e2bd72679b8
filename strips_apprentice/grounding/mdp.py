"""The MDP in array form: CSR-like arrays from (state, action) rows to outcome entries.

Layout, for ``S`` states, ``K`` state-action rows and ``E`` outcome entries::

    state_ptr   (S+1,) int32|64 rows of state s are state_ptr[s] : state_ptr[s+1]
    row_action  (K,)   int32    action id of each row (an index into action_names)
    row_ptr     (K+1,) int32|64 entries of row k are row_ptr[k] : row_ptr[k+1]
    next_state  (E,)   int32    s' of each entry
    probability (E,)   float64  T(s, a, s'); each row sums to 1
    reward      (E,)   float64  R(s, a, s') of the entry

The pointers are int32 where their totals fit (the reachable MDP's), so that the planners' CSR
matrix is these very arrays, not a copy. Probabilities and rewards stay float64: the files' own
numbers (0.1, 1/3...) are not float32 numbers, and the planners' values must be those of the
MDP the file describes, to 1e-6 and beyond.

A state with no rows is terminal: goal states (absorbing, reward 0) and dead ends (no applicable
action) alike. Nothing here knows where the MDP came from: planners take any ArrayMDP, grounded,
learned or written by hand (:meth:`ArrayMDP.from_table`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from strips_apprentice.errors import PlanningError

if TYPE_CHECKING:
    import scipy.sparse as sp

MATVEC_WORK = 20_000_000
"""Entries (summed over the products) that :class:`MatVec` computes with numpy before it takes
scipy.sparse: numpy's sum costs some 5-10 ns an entry more than scipy's CSR mat-vec, so this
much numpy work costs about what scipy.sparse's import does (0.2-0.3 s of CPU)."""

MATVEC_ENTRIES = 1 << 16
"""The most entries :class:`MatVec` sums with numpy, which holds :data:`MATVEC_BYTES_PER_ENTRY`
more than scipy (at most 1.5 MiB); its :data:`MATVEC_WORK` is then some 300 products. Above
it, scipy is imported where the matrix is made, as before :class:`MatVec`: importing it in the
middle of the sweeps of a larger MDP (IPPC-2008 exploding blocksworld p01 as an SSP: 148,000
entries, 507 sweeps) left glibc's heap trimming and growing back at every sweep, 200,000 page
faults and half a second of system time more (a matter of the heap's layout, not of the
sums)."""

MATVEC_BYTES_PER_ENTRY = 24
"""Bytes per entry of numpy's product: the row of each entry (intp), the gathered values and
their products (float64)."""


def scipy_imported() -> bool:
    """Whether scipy.sparse is imported already (then :class:`MatVec` takes it at once)."""
    return sys.modules.get("scipy.sparse") is not None


def numpy_matvec(n_entries: int) -> bool:
    """Whether :class:`MatVec` starts with numpy on a matrix of ``n_entries``."""
    return n_entries <= MATVEC_ENTRIES


class MatVec:
    """``T @ x`` for a CSR matrix ``T`` given by its arrays, without importing scipy where the
    work is small (issue 19's start-up: scipy.sparse takes 0.2-0.3 s of CPU to import, more than
    solving a small problem).

    Each product is, at first, numpy's sum over every row of ``data * x[indices]`` in the stored
    order from 0.0 (``np.bincount`` with weights), which is bitwise scipy's CSR mat-vec (that
    very sum, in that order); once :data:`MATVEC_WORK` entries are summed, or where scipy.sparse
    is imported already, the products are scipy's, on the matrix ``matrix()`` builds (called
    once). Where the matrix has over :data:`MATVEC_ENTRIES`, ``matrix()`` is called at once.
    Where the work is large it loses at most about the import's time, and where it is small it
    saves that time."""

    def __init__(self, data: np.ndarray, indices: np.ndarray, indptr: np.ndarray,
                 matrix: Callable[[], Any]) -> None:
        self._data, self._indices, self._build = data, indices, matrix
        self.n_rows = len(indptr) - 1
        self._matrix: Any = None
        self._rows: np.ndarray | None = None
        self._left = MATVEC_WORK
        if not numpy_matvec(len(data)) or scipy_imported():
            self._matrix = matrix()  # here, where the caller makes its other arrays
        else:
            self._rows = np.repeat(np.arange(self.n_rows, dtype=np.intp), np.diff(indptr))

    @property
    def matrix(self) -> Any:
        """The scipy.sparse matrix (built, and scipy imported, on first use)."""
        if self._matrix is None:
            self._matrix, self._rows = self._build(), None
        return self._matrix

    def __call__(self, x: np.ndarray) -> np.ndarray:
        n = len(self._data)
        if self._rows is None or self._left < n or scipy_imported():  # scipy's from now on
            result: np.ndarray = self.matrix @ x
            return result
        self._left -= n
        sums = np.bincount(self._rows, weights=self._data * x[self._indices],
                           minlength=self.n_rows)
        # float64 (no copy) also where there is nothing to weigh: numpy then counts, in int64
        return sums.astype(np.float64, copy=False)


@dataclass(frozen=True, eq=False)
class ArrayMDP:
    """An MDP as the arrays of the module's layout; ``goal`` marks the goal states where the
    MDP's maker knows them (a terminal state need not be a goal)."""

    state_ptr: np.ndarray
    row_action: np.ndarray
    row_ptr: np.ndarray
    next_state: np.ndarray
    probability: np.ndarray
    reward: np.ndarray
    action_names: tuple[str, ...]
    initial_state: int = 0
    goal: np.ndarray | None = None  # (S,) bool, where known

    def __post_init__(self) -> None:
        s, k, e = self.n_states, self.n_rows, len(self.next_state)
        if len(self.state_ptr) != s + 1 or self.state_ptr[0] != 0 or self.state_ptr[-1] != k:
            raise PlanningError("state_ptr must run from 0 to the number of rows")
        if len(self.row_ptr) != k + 1 or self.row_ptr[0] != 0 or self.row_ptr[-1] != e:
            raise PlanningError("row_ptr must run from 0 to the number of entries")
        if len(self.probability) != e or len(self.reward) != e or len(self.row_action) != k:
            raise PlanningError("entry arrays must all have one value per entry")
        if e and (self.next_state.min() < 0 or self.next_state.max() >= s):
            raise PlanningError("next_state holds an index outside the states")
        if k and np.any(np.diff(self.row_ptr) == 0):
            raise PlanningError("every state-action row needs at least one outcome entry")
        if not 0 <= self.initial_state < max(s, 1):
            raise PlanningError(f"initial state {self.initial_state} is not a state")

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        return len(self.state_ptr) - 1

    @property
    def n_rows(self) -> int:
        return len(self.row_ptr) - 1

    @property
    def n_entries(self) -> int:
        return len(self.next_state)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.state_ptr, self.row_action, self.row_ptr,
                                      self.next_state, self.probability, self.reward))

    # ------------------------------------------------------------------ derived arrays
    @cached_property
    def row_state(self) -> np.ndarray:
        """The state of each row."""
        return np.repeat(np.arange(self.n_states, dtype=np.int64), np.diff(self.state_ptr))

    @cached_property
    def terminal(self) -> np.ndarray:
        """States with no rows."""
        return self.state_ptr[1:] == self.state_ptr[:-1]

    @cached_property
    def expected_reward(self) -> np.ndarray:
        """r(s, a) = sum over s' of T(s, a, s') R(s, a, s'), per row."""
        if not self.n_rows:
            return np.zeros(0)
        return row_expected_reward(self)

    @cached_property
    def transition_matrix(self) -> sp.csr_matrix:
        """T as a (rows x states) CSR matrix: ``T @ V`` is the expected next value per row."""
        import scipy.sparse as sp  # imported when first needed: a fast start for the CLI

        # copies: scipy may canonicalise (sort, merge duplicate s' of a row) its arrays in place
        return sp.csr_matrix(
            (self.probability.copy(), self.next_state.copy(), self.row_ptr.copy()),
            shape=(self.n_rows, self.n_states))

    @cached_property
    def matvec(self) -> MatVec:
        """``T @ V`` as a function of V (:class:`MatVec`: numpy where the MDP is small, else
        :attr:`transition_matrix`), bitwise ``transition_matrix @ V``."""
        return MatVec(self.probability, self.next_state, self.row_ptr,
                      lambda: self.transition_matrix)

    @cached_property
    def row_starts(self) -> np.ndarray:
        """The first row of every non-terminal state (for segment max / argmax)."""
        return self.state_ptr[:-1][~self.terminal]

    def rows_of(self, state: int) -> range:
        return range(int(self.state_ptr[state]), int(self.state_ptr[state + 1]))

    def entries_of(self, row: int) -> range:
        return range(int(self.row_ptr[row]), int(self.row_ptr[row + 1]))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_table(
        cls,
        table: Mapping[int, Any] | Sequence[Any],
        n_states: int | None = None,
        action_names: Sequence[str] | None = None,
        initial_state: int = 0,
        tolerance: float = 1e-6,
    ) -> ArrayMDP:
        """Build from a Gymnasium-style table, ``P[s][a] = [(prob, next_state, reward, done),
        ...]`` as FrozenLake's ``env.unwrapped.P`` holds it, or without ``done``
        (``(prob, next_state, reward)``).

        ``P`` and each ``P[s]`` may be mappings or lists (a list's index is the state or the
        action). States missing from the table, or with no actions, are terminal (worth 0).
        Actions are ints (indices into ``action_names``, which grow as needed) or names.

        ``done`` is Gymnasium's ``terminated``: the episode ends on that transition, after its
        reward. The transition then leads to an absorbing terminal: ``next_state`` itself where
        it is terminal in the table, else a terminal copy of it, appended after the table's
        states (``n_states`` or the table's size), one per such state in the order first met.
        So a FrozenLake hole keeps its self-loops, and the values of the table's states are those
        of ``Q(s, a) = sum p (r + gamma (1 - done) V(s'))``.

        Checked, each error naming the entry (``P[s][a][i]``): every probability finite and in
        [0, 1], each action's summing to 1 within ``tolerance`` (then scaled to sum
        to 1), rewards finite, states whole numbers in range, ``done`` a bool.
        """
        names: list[str] = list(action_names or [])
        index = {n: i for i, n in enumerate(names)}
        states = _table_items(table, "P")
        size = n_states if n_states is not None else 1 + max(
            [s for s, _ in states] + [_int(o[1], f"P[{s}][{a!r}][{i}]: the next state")
                                       for s, acts in states for a, outs in _actions(acts, s)
                                       for i, o in enumerate(outs) if _is_outcome(o)],
            default=-1)
        by_state = dict(states)
        outside = [s for s in by_state if not 0 <= s < size]
        if outside:
            raise PlanningError(f"state {outside[0]} of the table is outside the {size} states")
        rows = {s: list(_actions(by_state[s], s)) if s in by_state else [] for s in range(size)}
        terminal = {s for s, acts in rows.items() if not acts}
        copies: dict[int, int] = {}  # a state a done transition enters -> its terminal copy
        state_ptr, row_action, row_ptr = [0], [], [0]
        next_state: list[int] = []
        prob: list[float] = []
        reward: list[float] = []
        for s in range(size):
            for a, outcomes in rows[s]:
                where = f"P[{s}][{a!r}]"
                if isinstance(a, str):
                    if a not in index:
                        index[a] = len(names)
                        names.append(a)
                    a = index[a]
                elif a >= len(names):
                    names.extend(str(i) for i in range(len(names), a + 1))
                entries = [_outcome(o, f"{where}[{i}]", size) for i, o in enumerate(outcomes)]
                if not entries:
                    raise PlanningError(f"{where}: no outcomes")
                total = math.fsum(p for p, _, _, _ in entries)
                if abs(total - 1) > tolerance:
                    raise PlanningError(f"{where}: the probabilities sum to {total:.9g}, not 1 "
                                        f"(within {tolerance:g})")
                for p, t, r, done in entries:
                    if done and t not in terminal:
                        t = copies.setdefault(t, size + len(copies))
                    next_state.append(t)
                    prob.append(p / total)
                    reward.append(r)
                row_action.append(a)
                row_ptr.append(len(next_state))
            state_ptr.append(len(row_action))
        state_ptr.extend([len(row_action)] * len(copies))  # the copies have no rows
        return cls(
            state_ptr=np.asarray(state_ptr, dtype=np.int64),
            row_action=np.asarray(row_action, dtype=np.int32),
            row_ptr=np.asarray(row_ptr, dtype=np.int64),
            next_state=np.asarray(next_state, dtype=np.int32),
            probability=np.asarray(prob, dtype=np.float64),
            reward=np.asarray(reward, dtype=np.float64),
            action_names=tuple(names),
            initial_state=initial_state,
        )


_REWARD_BLOCK = 1 << 16
"""Rows per block of :func:`row_expected_reward` (its temporaries take about a MiB, not 16 B
per entry)."""


def row_expected_reward(mdp: ArrayMDP, compact: bool = False) -> np.ndarray:
    """r(s, a) = sum over s' of T(s, a, s') R(s, a, s') per row, in blocks of rows: each row's
    sum is the same ``np.add.reduceat`` over its own entries as over the whole array.

    With ``compact`` the answer is float32 where every value is a float32 number (step and goal
    rewards usually are: adding it then adds the very same float64 numbers, in half the memory),
    built without a float64 copy first; float64 otherwise."""
    out = np.empty(mdp.n_rows, dtype=np.float32 if compact else np.float64)
    ptr = mdp.row_ptr
    for r0 in range(0, mdp.n_rows, _REWARD_BLOCK):
        r1 = min(r0 + _REWARD_BLOCK, mdp.n_rows)
        e0, e1 = int(ptr[r0]), int(ptr[r1])
        block = np.add.reduceat(mdp.probability[e0:e1] * mdp.reward[e0:e1], ptr[r0:r1] - e0)
        if out.dtype == np.float32 and not np.array_equal(block.astype(np.float32), block):
            wide = np.empty(mdp.n_rows, dtype=np.float64)
            wide[:r0] = out[:r0]  # the rows so far were exact: widened exactly (the rest
            out = wide            # is not yet written: casting it could meet NaN bit patterns)
        out[r0:r1] = block
    return out


# ---------------------------------------------------------------------- reading a table
def _table_items(table: Any, where: str) -> list[tuple[Any, Any]]:
    """``(key, value)`` of a mapping, or ``(index, value)`` of a list."""
    if isinstance(table, Mapping):
        return list(table.items())
    if isinstance(table, Sequence) and not isinstance(table, str | bytes):
        return list(enumerate(table))
    raise PlanningError(f"{where}: expected a mapping or a list, not {type(table).__name__}")


def _actions(actions: Any, state: int) -> list[tuple[int | str, Any]]:
    """The ``(action, outcomes)`` of ``P[state]``, actions checked."""
    if not isinstance(state, int | np.integer) or isinstance(state, bool):
        raise PlanningError(f"P[{state!r}]: a state is a whole number, not "
                            f"{type(state).__name__}")
    items = _table_items(actions, f"P[{state}]")
    for a, outcomes in items:
        if isinstance(a, bool) or not isinstance(a, int | np.integer | str):
            raise PlanningError(f"P[{state}][{a!r}]: an action is a whole number or a name")
        if not isinstance(a, str) and a < 0:
            raise PlanningError(f"P[{state}][{a}]: action index {a} is negative")
        if not isinstance(outcomes, Sequence) or isinstance(outcomes, str | bytes):
            raise PlanningError(f"P[{state}][{a}]: expected a list of (prob, next_state, reward"
                                f"[, done]) outcomes, not {type(outcomes).__name__}")
    return [(a if isinstance(a, str) else int(a), outcomes) for a, outcomes in items]


def _is_outcome(outcome: Any) -> bool:
    return isinstance(outcome, Sequence) and len(outcome) in (3, 4)


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise PlanningError(f"{what} must be a whole number, not {value!r}")
    return int(value)


def _real(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise PlanningError(f"{what} must be a number, not {value!r}")
    if not math.isfinite(value):
        raise PlanningError(f"{what} is {value}: it must be finite")
    return float(value)


def _outcome(outcome: Any, where: str, size: int) -> tuple[float, int, float, bool]:
    """``(prob, next_state, reward, done)`` of one entry, checked."""
    if not _is_outcome(outcome):
        raise PlanningError(f"{where}: expected (prob, next_state, reward) or (prob, "
                            f"next_state, reward, done), not {outcome!r}")
    p = _real(outcome[0], f"{where}: the probability")
    if not 0 <= p <= 1:
        raise PlanningError(f"{where}: the probability {p:g} is outside [0, 1]")
    t = _int(outcome[1], f"{where}: the next state")
    if not 0 <= t < size:
        raise PlanningError(f"{where}: next state {t} is outside the states (0 to {size - 1})")
    r = _real(outcome[2], f"{where}: the reward")
    done = outcome[3] if len(outcome) == 4 else False
    if not isinstance(done, bool | np.bool_) and done not in (0, 1):
        raise PlanningError(f"{where}: done must be a bool, not {done!r}")
    return p, t, r, bool(done)
