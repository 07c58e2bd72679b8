"""The ground task: what :func:`~strips_apprentice.grounding.grounder.ground` builds from a
lifted domain and problem, as values over bit rows (a state is a row of 64-bit words, bit ``i``
telling whether fluent atom ``i`` holds).

- :class:`GroundTask`: the objects, the fluent atoms, the ground actions, the initial state, the
  compiled goal and the reward semantics (:func:`reward_semantics`);
- :class:`GroundAction`: a compiled precondition and its outcome distribution, as joint
  :class:`Outcome` s and as independent :class:`EffectPart` s (the factored learners' view);
- :class:`Outcome` and :class:`Change`: a probability and the adds, deletes and rewards it makes;
- :class:`Axioms`: recursive derived predicates, recomputed in every next state.

The grounder builds a :class:`GroundAction`, an :class:`Outcome`, a :class:`Change` and a
:class:`~.conditions.GroundCondition` per ground action: these are slotted dataclasses, frozen
only by convention (a frozen dataclass's ``__init__`` costs five times as much), compared by
identity, and never changed once built. The rest are frozen.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from strips_apprentice.errors import GroundingError
from strips_apprentice.grounding.conditions import (
    WORD,
    Compiled,
    GroundCondition,
    mask,
)
from strips_apprentice.model import (
    Atom,
    Domain,
    Problem,
    RewardEffect,
)
from strips_apprentice.model.effects import walk_effect

MAX_OUTCOMES = 4096
"""Outcomes one ground action may have in one state after expanding nested probabilistic
effects."""

MAX_JOINT_OUTCOMES = 64
"""Past this many joint outcomes (the product of an action's parts, the same in every state), an
action keeps only its parts and builds its distribution per state from the parts active there:
guarded parts (a DBN's conditional probability tables) make the joint product exponential where
few parts are active in any one state."""


@dataclass(slots=True, eq=False)
class Change:
    """Part of an outcome: adds, deletes and a reward, applied when ``condition`` holds."""

    condition: GroundCondition | None
    add: np.ndarray
    delete: np.ndarray
    reward: float
    add_bits: frozenset[int] = frozenset()
    delete_bits: frozenset[int] = frozenset()
    terms: tuple[int, ...] = ()
    """The reward terms (indices into ``GroundTask.reward_terms``) whose amounts sum to
    ``reward``, one entry per firing."""


@dataclass(slots=True, eq=False)
class Outcome:
    """One outcome of a ground action: its probability and the changes it makes.

    ``changes[0]`` is unconditional; the others come from ``when`` effects.
    """

    probability: float
    changes: tuple[Change, ...]
    axioms: Axioms | None = None
    """The recursive derived predicates, re-evaluated in every next state (None: none)."""

    @property
    def unconditional(self) -> Change:
        return self.changes[0]

    @property
    def is_conditional(self) -> bool:
        return len(self.changes) > 1

    def apply(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Next states and rewards for every row of ``states``: delete first, then add."""
        base = self.changes[0]
        if not self.is_conditional:
            nexts = (states & ~base.delete) | base.add
            return (nexts if self.axioms is None else self.axioms.close(nexts),
                    np.full(len(states), base.reward))
        delete = np.broadcast_to(base.delete, states.shape).copy()
        add = np.broadcast_to(base.add, states.shape).copy()
        reward = np.full(len(states), base.reward)
        for change in self.changes[1:]:
            assert change.condition is not None
            holds = change.condition.holds(states)
            delete[holds] |= change.delete
            add[holds] |= change.add
            reward[holds] += change.reward
        nexts = (states & ~delete) | add
        return nexts if self.axioms is None else self.axioms.close(nexts), reward

    def term_counts(self, states: np.ndarray, n_terms: int) -> np.ndarray:
        """(N, n_terms): how often each reward term fires in this outcome, per state row."""
        counts = np.zeros((len(states), n_terms), dtype=np.int16)
        for change in self.changes:
            if not change.terms:
                continue
            holds = (np.ones(len(states), dtype=bool) if change.condition is None
                     else change.condition.holds(states))
            for term in change.terms:
                counts[holds, term] += 1
        return counts


@dataclass(frozen=True, eq=False)
class Axioms:
    """Recursive derived predicates (PDDL 2.2 axioms) grounded: their atoms have bits of the
    state like the fluents (``mask``), and :meth:`close` recomputes them from the rest of the
    state. ``strata`` holds, stratum by stratum (each after those it uses), the ground rules
    ``(head bit, body)``: a derived atom holds iff the body of one of its rules does, in the
    least fixpoint of its stratum; a body reads lower strata (already closed) and, positively
    only, its own."""

    strata: tuple[tuple[tuple[int, GroundCondition | bool], ...], ...]
    mask: np.ndarray
    bits: frozenset[int] = frozenset()
    """The derived atoms' bits (those of ``mask``)."""

    def close(self, states: np.ndarray) -> np.ndarray:
        """The rows of ``states`` with their derived bits recomputed (a new array)."""
        states = states & ~self.mask
        for rules in self.strata:
            # naive iteration to the least fixpoint, vectorised over the rows: each round
            # adds every head whose body holds; it stops when a round adds nothing
            changed = True
            while changed:
                changed = False
                for head, body in rules:
                    word, bit = divmod(head, WORD)
                    flag = np.uint64(1) << np.uint64(bit)
                    missing = (states[:, word] & flag) == 0
                    if not missing.any():
                        continue
                    new = missing if isinstance(body, bool) else missing & body.holds(states)
                    if new.any():
                        states[new, word] |= flag
                        changed = True
        return states


def product(parts: Sequence[tuple[Outcome, ...]], n_words: int) -> tuple[Outcome, ...]:
    """The joint distribution of independent parts: probabilities multiply, changes add up.
    The first change of each joint outcome merges the parts' unconditional changes."""
    joint: list[tuple[float, list[Change]]] = [(1.0, [])]
    for outcomes in parts:
        joint = [(p * o.probability, changes + list(o.changes)) for p, changes in joint
                 for o in outcomes]
        if len(joint) > MAX_OUTCOMES:
            raise GroundingError(f"more than {MAX_OUTCOMES} joint outcomes in one state")
    result = []
    for probability, changes in joint:
        base = [c for c in changes if c.condition is None]
        add_bits = frozenset().union(*(c.add_bits for c in base))
        delete_bits = frozenset().union(*(c.delete_bits for c in base))
        merged = Change(None, mask(add_bits, n_words), mask(delete_bits, n_words),
                        sum(c.reward for c in base), add_bits, delete_bits,
                        tuple(t for c in base for t in c.terms))
        axioms = next((o.axioms for outcomes in parts for o in outcomes), None)
        result.append(Outcome(probability, (merged, *(c for c in changes
                                                      if c.condition is not None)), axioms))
    return tuple(result)


@dataclass(slots=True, eq=False)
class EffectPart:
    """One independent part of a ground action's effect (a factor of its dynamic Bayes net).

    A ground effect is the ``and`` of its parts (top-level ``and`` and ``forall`` flattened);
    ``guard`` is the conjunction of the ``when`` conditions a part sits under (``True`` when it
    has none) and ``outcomes`` the part's own distribution (its branches, the leftover mass of a
    ``probabilistic`` an explicit no-change branch). In a state, the action's outcome
    distribution is the product of the distributions of the parts whose guard holds there; a
    part whose guard fails changes nothing. ``lifted`` numbers the part's leaf in the lifted
    effect, so that the ground parts of one lifted ``forall`` share it.
    """

    guard: GroundCondition | bool
    outcomes: tuple[Outcome, ...]
    lifted: int

    def active(self, states: np.ndarray) -> np.ndarray:
        if isinstance(self.guard, bool):
            return np.full(len(states), self.guard)
        return self.guard.holds(states)


@dataclass(slots=True, eq=False)
class GroundAction:
    """A ground action. ``outcomes`` is its joint outcome distribution, the product of its
    ``parts`` with the guards as conditions on the changes (the same in every state), or
    ``None`` where that product has more than :data:`MAX_OUTCOMES` outcomes; then only the
    per-state distribution (:meth:`successors`, the product of the active parts) exists."""

    schema: str
    args: tuple[str, ...]
    precondition: GroundCondition | bool  # a constant where no fluent decides it
    outcomes: tuple[Outcome, ...] | None
    _parts: tuple[EffectPart, ...] | Callable[[], tuple[EffectPart, ...]] = ()
    _products: dict[bytes, tuple[Outcome, ...]] = field(default_factory=dict, compare=False,
                                                        repr=False)

    @property
    def parts(self) -> tuple[EffectPart, ...]:
        """The independent parts of the effect (built on first use where the grounder left a
        function: the factored learners need them, planning does not)."""
        if callable(self._parts):
            object.__setattr__(self, "_parts", self._parts())
        assert isinstance(self._parts, tuple)
        return self._parts

    @property
    def name(self) -> str:
        return f"({' '.join((self.schema, *self.args))})"

    def applicable(self, states: np.ndarray) -> np.ndarray:
        if isinstance(self.precondition, bool):
            return np.full(len(states), self.precondition)
        return self.precondition.holds(states)

    def changes(self) -> Iterable[Change]:
        """Every change any outcome of the action can make (in some state)."""
        outcomes = self.outcomes if self.outcomes is not None else [
            o for part in self.parts for o in part.outcomes]
        for outcome in outcomes:
            yield from outcome.changes

    def max_reward(self) -> float:
        """An upper bound on the reward effects of one transition: the best outcome, its
        conditional rewards counted where positive (jointly), or the parts' bests added up."""
        def best(outcomes: Iterable[Outcome]) -> float:
            return max((o.changes[0].reward + sum(max(c.reward, 0.0) for c in o.changes[1:])
                        for o in outcomes), default=0.0)
        if self.outcomes is not None:
            return best(self.outcomes)
        return sum(max(best(p.outcomes), 0.0) for p in self.parts)

    def active_parts(self, states: np.ndarray) -> np.ndarray:
        """(N, len(parts)) bool: which parts' guards hold in each state row."""
        if not self.parts:
            return np.zeros((len(states), 0), dtype=bool)
        return np.stack([p.active(states) for p in self.parts], axis=1)

    def outcomes_when(self, active: np.ndarray) -> tuple[Outcome, ...]:
        """The outcome distribution in a state where exactly the ``active`` parts' guards hold
        (computed once per pattern)."""
        key = np.packbits(active).tobytes()
        if key not in self._products:
            n_words = len(self.parts[0].outcomes[0].unconditional.add)
            self._products[key] = product([p.outcomes for p, on in zip(self.parts, active,
                                                                        strict=True) if on],
                                          n_words)
        return self._products[key]

    def successors(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The action's outcome distribution in each row of ``states`` (where it applies):
        next rows ``(n, K, W)``, probabilities ``(n, K)`` and reward effects ``(n, K)``. ``K`` is
        the same for every row of one call; entries of probability 0 are padding (the state
        itself, reward 0)."""
        if self.outcomes is not None:
            nexts, rewards = zip(*(o.apply(states) for o in self.outcomes), strict=True)
            probs = np.broadcast_to(np.array([o.probability for o in self.outcomes]),
                                    (len(states), len(self.outcomes)))
            return np.stack(nexts, axis=1), probs, np.stack(rewards, axis=1)
        patterns, inverse = np.unique(self.active_parts(states), axis=0, return_inverse=True)
        inverse = np.asarray(inverse).reshape(-1)
        groups = [self.outcomes_when(p) for p in patterns]
        k = max(len(g) for g in groups)
        nexts = np.repeat(states[:, None, :], k, axis=1)
        probs = np.zeros((len(states), k))
        rewards = np.zeros((len(states), k))
        for i, outcomes in enumerate(groups):
            rows = np.flatnonzero(inverse == i)
            n = len(outcomes)
            nexts[rows, :n], rewards[rows, :n] = _apply_all(outcomes, states[rows])
            probs[rows, :n] = [o.probability for o in outcomes]
        return nexts, probs, rewards


def _apply_all(outcomes: Sequence[Outcome], states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every outcome applied to every row at once: next rows ``(n, K, W)`` and reward effects
    ``(n, K)``, as :meth:`Outcome.apply` gives them one outcome at a time (each distinct
    condition of a conditional change evaluated once)."""
    n, k = len(states), len(outcomes)
    delete = np.repeat(np.stack([o.changes[0].delete for o in outcomes])[None], n, axis=0)
    add = np.repeat(np.stack([o.changes[0].add for o in outcomes])[None], n, axis=0)
    reward = np.repeat(np.array([[o.changes[0].reward for o in outcomes]]), n, axis=0)
    holds: dict[int, np.ndarray] = {}
    for j, outcome in enumerate(outcomes):
        for change in outcome.changes[1:]:
            assert change.condition is not None
            key = id(change.condition)
            if key not in holds:
                holds[key] = change.condition.holds(states)
            rows = holds[key]
            delete[rows, j] |= change.delete
            add[rows, j] |= change.add
            reward[rows, j] += change.reward
    nexts = (states[:, None, :] & ~delete) | add
    axioms = outcomes[0].axioms if k else None
    if axioms is not None:
        nexts = axioms.close(nexts.reshape(n * k, -1)).reshape(n, k, -1)
    return nexts, reward


@dataclass(frozen=True, eq=False)
class GroundTask:
    """A lifted domain and problem, ground (see the module): ``bit_of[atom]`` is the bit of a
    fluent atom in a state row; the atoms in ``static_true`` hold in every state."""

    domain: Domain
    problem: Problem
    objects: tuple[str, ...]
    objects_of: dict[str, tuple[str, ...]]
    atoms: tuple[Atom, ...]
    static_true: frozenset[Atom]
    actions: tuple[GroundAction, ...]
    initial_state: np.ndarray
    goal: Compiled
    goal_reward: float
    step_reward: float
    bit_of: dict[Atom, int] = field(repr=False)
    reward_terms: tuple[RewardTerm, ...] = ()
    axioms: Axioms | None = None
    """The recursive derived predicates (their atoms are among ``atoms``); None: none."""

    @property
    def n_words(self) -> int:
        return len(self.initial_state)

    def is_goal(self, states: np.ndarray) -> np.ndarray:
        if isinstance(self.goal, bool):
            return np.full(len(states), self.goal)
        return self.goal.holds(states)

    def true_atoms(self, state: np.ndarray) -> list[Atom]:
        """The fluent atoms true in one state row."""
        bits = np.unpackbits(state.astype("<u8").view(np.uint8), bitorder="little")
        return [self.atoms[i] for i in np.flatnonzero(bits[: len(self.atoms)])]

    def state_of(self, atoms: Iterable[Atom]) -> np.ndarray:
        """The state row in which exactly these fluent atoms are true."""
        bits = set()
        for atom in atoms:
            if atom not in self.bit_of:
                raise GroundingError(f"{atom} is not a fluent atom of this task")
            bits.add(self.bit_of[atom])
        state = mask(bits, self.n_words)
        return state if self.axioms is None else self.axioms.close(state[None, :])[0]


@dataclass(frozen=True)
class RewardTerm:
    """One reward effect of the lifted domain (``(increase (reward) r)`` or ``decrease``) with
    the conditions it sits under: ``position`` is its place among the schema's reward effects
    in the order of :func:`~strips_apprentice.model.effects.walk_effect`. Every ground firing
    of it pays ``amount``; a learner told the structure but not the amounts learns one weight
    per term."""

    schema: str
    position: int
    amount: float

    @property
    def name(self) -> str:
        return f"{self.schema}#{self.position}"


def reward_semantics(domain: Domain, problem: Problem,
                     has_reward_effects: bool | None = None) -> tuple[float, float]:
    """(goal reward, step reward) of a problem.

    The reward of a transition (s, a, s') is the sum of the reward effects of the outcome that
    happened, plus the step reward (extension ``(:step-reward r)``, charged on every attempted
    step), plus the goal reward when s' satisfies the goal (s never does: goal states are
    absorbing with reward 0). A problem that declares no reward at all gets a goal reward of 1, so
    that V*(s0) is the probability of reaching the goal within the horizon.
    ``has_reward_effects``: whether any action has a reward effect, where the caller knows.
    """
    step = domain.step_reward or 0.0
    if problem.goal_reward is not None:
        return problem.goal_reward, step
    if has_reward_effects is None:
        has_reward_effects = any(isinstance(e, RewardEffect) for a in domain.actions
                                 for e in walk_effect(a.effect))
    if not has_reward_effects and domain.step_reward is None:
        return 1.0, 0.0
    return 0.0, step
