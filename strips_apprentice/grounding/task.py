"""Lifted -> ground: a domain and problem become a :class:`GroundTask`.

The mapping (names on the left are the lifted model's, on the right the task's):

- ``problem.objects + domain.constants`` -> ``objects``, with the objects of each type
  (subtypes included) in ``objects_of``;
- predicates that no action changes -> *static*: their atoms are evaluated against
  ``problem.init`` while grounding and prune the actions whose precondition they falsify;
- the ground atoms that some effect changes -> ``atoms`` (the fluents), bit ``i`` of a state;
- ``problem.init`` -> ``initial_state`` (a row of 64-bit words);
- each action and typed binding of its parameters -> a :class:`GroundAction` whose
  ``precondition`` is compiled and whose ``effect`` is expanded into :class:`Outcome` s;
- ``problem.goal`` -> ``goal``; rewards -> ``goal_reward`` and ``step_reward`` (see
  :func:`reward_semantics`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import partial
from operator import itemgetter

import numpy as np

from strips_apprentice.errors import GroundingError
from strips_apprentice.grounding.conditions import (
    WORD,
    Compiled,
    ConditionCompiler,
    GroundCondition,
    Key,
    Literals,
    literals_of,
    mask,
    typed_bindings,
    words_for,
)
from strips_apprentice.model import (
    Action,
    AndEffect,
    Atom,
    AtomEffect,
    Condition,
    ConditionalEffect,
    Domain,
    Effect,
    ProbabilisticEffect,
    Problem,
    RewardEffect,
    TypeRef,
    UniversalEffect,
    is_subtype,
    is_variable,
)
from strips_apprentice.model.effects import effect_parts, walk_effect
from strips_apprentice.model.structure import derived_strata

MAX_OUTCOMES = 4096
"""Outcomes one ground action may have in one state after expanding nested probabilistic
effects."""

MAX_JOINT_OUTCOMES = 64
"""Past this many joint outcomes (the product of an action's parts, the same in every state), an
action keeps only its parts and builds its distribution per state from the parts active there:
guarded parts (a DBN's conditional probability tables) make the joint product exponential where
few parts are active in any one state."""

MAX_GROUND_ACTIONS = 2_000_000

SMALL_PRODUCT = 64
"""Bindings of an action schema whose typed product has at most this many rows are found by
filtering that product, not by the static join (whose set-up costs more there)."""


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


class _Enough(Exception):
    """Raised inside a count that has passed its limit."""


_Literal = tuple[bool, str | None, tuple[str, ...]]
"""(positive, predicate or None for ``=``, terms): a literal of a precondition."""


class _Join:
    """The static join of one action's parameters (see :meth:`_Grounder.bindings`):
    ``order`` the parameters in the order they are bound; per step, the candidate indices of
    the static atoms that hold its parameter (``steps``) and the literals whose last variable
    it binds (``checks``, which has one more entry first: the literals of no variable)."""

    def __init__(self, order: list[str], domains: dict[str, tuple[str, ...]],
                 steps: list[list[tuple[tuple[str, ...], dict[tuple[str, ...], set[str]]]]],
                 checks: list[list[_Literal]], init: set[Key], empty: bool,
                 typed: list[frozenset[str]]) -> None:
        self.order = order
        self.domains = domains
        self.steps = steps
        self.checks = checks
        self.init = init
        self.empty = empty
        """A ground static atom of the precondition is false: no binding at all."""
        self.typed = typed
        """Per step, the objects of its parameter's type."""

    def holds(self, binding: dict[str, str], depth: int) -> bool:
        for positive, predicate, terms in self.checks[depth]:
            if predicate is None:
                truth = binding.get(terms[0], terms[0]) == binding.get(terms[1], terms[1])
            else:
                truth = (predicate, tuple([binding.get(t, t) for t in terms])) in self.init
            if truth != positive:
                return False
        return True

    def candidates(self, binding: dict[str, str], depth: int) -> Iterable[str]:
        """The objects of the parameter bound at ``depth`` that agree with every static atom
        (not yet filtered by type)."""
        var = self.order[depth]
        found: set[str] | None = None
        for before, index in self.steps[depth]:
            allowed = index.get(tuple(binding[v] for v in before))
            if not allowed:
                return ()
            found = allowed if found is None else found & allowed
        return self.domains[var] if found is None else found

    def extend(self, binding: dict[str, str], depth: int) -> Iterable[dict[str, str]]:
        """Every binding extending ``binding`` (the same dict, changed in place)."""
        if self.empty or not self.holds(binding, depth):
            return
        if depth == len(self.order):
            yield binding
            return
        var, typed = self.order[depth], self.typed[depth]
        for obj in self.candidates(binding, depth):
            if obj in typed:
                binding[var] = obj
                yield from self.extend(binding, depth + 1)
        binding.pop(var, None)

    def count(self, limit: int, steps: int | None = None) -> int:
        """The bindings, counted up to ``limit + 1``; with ``steps``, -1 past that many
        partial bindings visited."""
        if self.empty:
            return 0
        n = visited = 0
        last, typed = len(self.order) - 1, self.typed

        def walk(binding: dict[str, str], depth: int) -> None:
            nonlocal n, visited
            visited += 1
            if steps is not None and visited > steps:
                raise _Enough
            if not self.holds(binding, depth):
                return
            if depth > last:
                n += 1
            elif depth == last and all(p is None for _, p, _ in self.checks[depth + 1]):
                n += self._count_last(binding, typed[depth])
            else:
                var = self.order[depth]
                for obj in self.candidates(binding, depth):
                    if obj in typed[depth]:
                        binding[var] = obj
                        walk(binding, depth + 1)
                binding.pop(var, None)
            if n > limit:
                raise _Enough

        try:
            walk({}, 0)
        except _Enough:
            return limit + 1 if steps is None or visited <= steps else -1
        return n

    def _count_last(self, binding: dict[str, str], typed: frozenset[str]) -> int:
        """The values of the last parameter that complete ``binding``, counted: its candidates
        of its type, less those its (in)equalities exclude (the only checks left for it)."""
        var = self.order[-1]
        candidates = self.candidates(binding, len(self.order) - 1)
        required: set[str] | None = None
        excluded: set[str] = set()
        for value, _, (first, second) in self.checks[-1]:
            left, right = binding.get(first, first), binding.get(second, second)
            if first == var and second == var:
                if not value:
                    return 0
                continue
            other = right if first == var else left
            if value:
                required = {other} if required is None else required & {other}
            else:
                excluded.add(other)
        if required is not None:
            return sum(1 for o in required - excluded if o in typed and o in set(candidates))
        if candidates is self.domains[var]:
            return len(candidates) - sum(1 for o in excluded if o in typed)
        return sum(1 for o in candidates if o in typed) - sum(
            1 for o in excluded if o in typed and o in candidates)


class _Grounder:
    def __init__(self, domain: Domain, problem: Problem, prune: bool = True) -> None:
        self.prune = prune
        self.domain = domain
        self.problem = problem
        typed = list(domain.constants) + list(problem.objects)
        self.objects = tuple(dict.fromkeys(t.name for t in typed))
        self.rank = {o: i for i, o in enumerate(self.objects)}
        """An object's place in ``objects``: the order of the objects of every type too."""
        self.type_of = {t.name: t.type for t in typed}
        parents = domain.type_parents()
        self.objects_of_cache: dict[TypeRef, tuple[str, ...]] = {}
        self.parents = parents
        # every action's sub-effects, walked once
        self.sub_effects = {id(a): list(walk_effect(a.effect)) for a in domain.actions}
        changed: set[str] = set()
        for effects in self.sub_effects.values():
            for e in effects:
                if isinstance(e, AtomEffect):
                    changed.add(e.atom.predicate)
        # derived atoms change with the state: never pruned against the initial state
        self.fluent_predicates = frozenset(changed | {a.name for a in domain.derived})
        self.init = frozenset(problem.init)
        self.term_of: dict[int, int] = {}  # id of a lifted reward effect -> its term
        self.init_keys = {(a.predicate, a.args) for a in problem.init}
        self.init_by_predicate: dict[str, list[tuple[str, ...]]] = {}
        for predicate, args in self.init_keys:
            self.init_by_predicate.setdefault(predicate, []).append(args)
        self.typed_sets: dict[tuple[str, ...], frozenset[str]] = {}
        self.literals_cache: dict[int, Literals | None] = {}
        self.index_cache: dict[tuple[object, ...], dict[tuple[str, ...], set[str]]] = {}

    def objects_of(self, type_: TypeRef) -> tuple[str, ...]:
        if type_ not in self.objects_of_cache:
            self.objects_of_cache[type_] = tuple(
                o for o in self.objects if is_subtype(self.parents, self.type_of[o], type_))
        return self.objects_of_cache[type_]

    # ------------------------------------------------------------------ bindings
    def bindings(self, action: Action) -> list[tuple[str, ...]]:
        """Typed bindings of the parameters, pruned by the static top-level conjuncts, as rows
        of objects in the order of the declared parameters, sorted lexicographically by the
        objects' order.

        As a relational join: the parameters are bound in an order chosen from the static
        atoms (next, the one that the most static atoms constrain given those bound, then the
        one with the fewest objects), each drawing its candidates from an index of the initial
        state's tuples keyed by the values already bound: a binding is dropped as soon as one
        static atom has no tuple that agrees with it. Negative static literals and equalities
        are checked once their last variable is bound.

        Where the typed product has at most :data:`SMALL_PRODUCT` rows, it is filtered row by
        row instead: the same rows, without the join's set-up."""
        params = [p.name for p in action.parameters]
        domains = {p.name: self.objects_of(p.type) for p in action.parameters}
        if self.prune and math.prod(len(d) for d in domains.values()) <= SMALL_PRODUCT:
            place = {p: i for i, p in enumerate(params)}
            checks = [(positive, predicate, _row_getter(terms, place))
                      for positive, predicate, terms in self._static_literals(action)]
            init = self.init_keys

            def holds(row: tuple[str, ...]) -> bool:
                for positive, predicate, get in checks:
                    terms = get(row)
                    if (terms[0] == terms[1] if predicate is None
                            else (predicate, terms) in init) != positive:
                        return False
                return True

            return [row for row in itertools.product(*domains.values()) if holds(row)]
        join = self._join(action, params, domains)
        if join is None:
            return list(itertools.product(*domains.values()))
        rank = self.rank
        found = [tuple([binding[p] for p in params]) for binding in join.extend({}, 0)]
        found.sort(key=lambda row: [rank[o] for o in row])
        return found

    def upper_bound(self, action: Action) -> int:
        """The typed product: at least as many as :meth:`bindings` yields."""
        return math.prod(len(self.objects_of(p.type)) for p in action.parameters)

    def count(self, action: Action, limit: int, steps: int | None = None) -> tuple[int, bool]:
        """How many bindings :meth:`bindings` yields, without building them, and whether that
        is exact: the typed product where nothing static prunes (exact); else the join, with
        the candidates of its last parameter counted, not bound, where no check waits for it,
        stopped at ``limit + 1`` (then not exact). With ``steps``, the count goes on past the
        limit for at most that many partial bindings: exact if it ends, else ``(-1, False)``."""
        params = [p.name for p in action.parameters]
        domains = {p.name: self.objects_of(p.type) for p in action.parameters}
        join = self._join(action, params, domains)
        if join is None:
            return math.prod(len(d) for d in domains.values()), True
        if steps is not None:
            n = join.count(math.inf, steps)  # type: ignore[arg-type]
            return n, n >= 0
        n = join.count(limit)
        return n, n <= limit

    def _join(self, action: Action, params: list[str], domains: dict[str, tuple[str, ...]]
              ) -> _Join | None:
        """The join of :meth:`bindings`, or None where the bindings are the typed product."""
        if not self.prune:
            return None
        positive: list[tuple[str, tuple[str, ...]]] = []
        later: list[_Literal] = []
        for literal in self._static_literals(action):
            value, predicate, terms = literal
            if predicate is not None and value:
                positive.append((predicate, terms))
            else:
                later.append(literal)
        if not positive and not later:  # nothing static to prune by
            return None
        order = self._join_order(params, domains, positive)
        position = {p: i for i, p in enumerate(order)}
        # per step: the candidate sets, from each static atom holding this parameter
        steps: list[list[tuple[tuple[str, ...], dict[tuple[str, ...], set[str]]]]] = [
            [] for _ in order]
        empty = False
        for predicate, terms in positive:
            variables = [t for t in dict.fromkeys(terms) if t in position]
            if not variables:
                empty = empty or (predicate, terms) not in self.init_keys
                continue
            for var in variables:
                before = tuple(v for v in variables if position[v] < position[var])
                steps[position[var]].append((before, self._index(predicate, terms, before, var)))
        checks: list[list[_Literal]] = [[] for _ in range(len(order) + 1)]
        for literal in later:
            depth = max((position[t] + 1 for t in literal[2] if t in position), default=0)
            checks[depth].append(literal)
        return _Join(order, domains, steps, checks, self.init_keys, empty,
                     [self.typed_set(domains[v]) for v in order])

    def literals(self, action: Action) -> Literals | None:
        """The precondition as a conjunction of literals, or None where it is not one
        (computed once per action)."""
        key = id(action)
        if key not in self.literals_cache:
            self.literals_cache[key] = literals_of(action.precondition)
        return self.literals_cache[key]

    def _static_literals(self, action: Action) -> list[_Literal]:
        """The literals among the top-level conjuncts of the precondition that grounding
        decides: the (in)equalities and the static atoms."""
        literals = self.literals(action)
        if literals is None:
            literals = literals_of(action.precondition, partial=True)
            assert literals is not None
        fluent = self.fluent_predicates
        return [literal for literal in literals if literal[1] not in fluent]

    def typed_set(self, objects: tuple[str, ...]) -> frozenset[str]:
        """``objects`` (those of a type, from :meth:`objects_of`) as a set, built once."""
        out = self.typed_sets.get(objects)
        if out is None:
            out = self.typed_sets[objects] = frozenset(objects)
        return out

    def _join_order(self, params: list[str], domains: dict[str, tuple[str, ...]],
                    atoms: list[tuple[str, tuple[str, ...]]]) -> list[str]:
        """Greedy: next, the parameter that the most static atoms join to those bound, then
        the one that the most static atoms hold, then the one with the fewest objects (the
        declared order among equals)."""
        if not atoms or len(params) < 2:
            return sorted(params, key=lambda p: len(domains[p]))  # as below, stable
        linked = {p: [terms for _, terms in atoms if p in terms] for p in params}
        order: list[str] = []
        left = list(params)
        bound: set[str] = set()
        while len(left) > 1:
            best = min(left, key=lambda p: (-sum(1 for args in linked[p]
                                                 if not bound.isdisjoint(args)),
                                            -len(linked[p]), len(domains[p])))
            order.append(best)
            bound.add(best)
            left.remove(best)
        return order + left

    def _index(self, predicate: str, terms: tuple[str, ...], before: tuple[str, ...], var: str
               ) -> dict[tuple[str, ...], set[str]]:
        """Values of ``before`` -> the values of ``var`` in some initial tuple of the atom
        (constants of the atom matched, a variable repeated in it equal in the tuple)."""
        key = (predicate, terms, before, var)
        cached = self.index_cache.get(key)
        if cached is not None:
            return cached
        first: dict[str, int] = {}  # a variable -> its first place in the atom
        same: list[tuple[int, str | int]] = []  # places that must hold a constant or repeat one
        for i, term in enumerate(terms):
            if not is_variable(term):
                same.append((i, term))
            elif term in first:
                same.append((i, first[term]))
            else:
                first[term] = i
        places, place = [first[v] for v in before], first[var]
        index: dict[tuple[str, ...], set[str]] = {}
        n = len(terms)
        for args in self.init_by_predicate.get(predicate, ()):
            if len(args) != n or any(args[i] != (t if isinstance(t, str) else args[t])
                                     for i, t in same):
                continue
            index.setdefault(tuple([args[i] for i in places]), set()).add(args[place])
        self.index_cache[key] = index
        return index

    # ------------------------------------------------------------------ effects
    def expand(self, effect: Effect, binding: dict[str, str], where: str) -> list[RawOutcome]:
        """The effect's outcome distribution, before atoms become bits."""
        if isinstance(effect, AtomEffect):
            atom = effect.atom.substitute(binding)
            adds, deletes = ({atom}, set()) if effect.positive else (set(), {atom})
            return [(ONE, [RawChange((), adds, deletes, 0.0)])]
        if isinstance(effect, RewardEffect):
            return [(ONE, [RawChange((), set(), set(), effect.amount,
                                             (self.term_of[id(effect)],))])]
        if isinstance(effect, AndEffect | UniversalEffect):
            if isinstance(effect, AndEffect):
                parts = [self.expand(p, binding, where) for p in effect.parts]
            else:
                parts = [self.expand(effect.effect, {**binding, **inst}, where)
                         for inst in typed_bindings(effect.parameters, self.objects_of)]
            out: list[RawOutcome] = [(ONE, [])]
            for part in parts:
                out = [(_times(p, q), a + b) for p, a in out for q, b in part]
                if len(out) > MAX_OUTCOMES:
                    raise GroundingError(f"{where} has more than {MAX_OUTCOMES} outcomes")
            return out
        if isinstance(effect, ProbabilisticEffect):
            out = []
            for p, branch in effect.branches:
                out.extend((p * q, b) for q, b in self.expand(branch, binding, where))
            if effect.leftover > 0:
                out.append((effect.leftover, []))
            return [(p, b) for p, b in out if p > 0]
        if isinstance(effect, ConditionalEffect):
            guard = (effect.condition, dict(binding))
            return [(p, [_guarded(c, (guard,)) for c in changes])
                    for p, changes in self.expand(effect.effect, binding, where)]
        raise TypeError(f"not an effect: {effect!r}")

    def effect_atoms(self, effect: Effect, binding: dict[str, str],
                     out: set[tuple[str, tuple[str, ...]]]) -> None:
        """Add to ``out`` every atom the effect may add or delete under ``binding``, as a
        (predicate, args) key."""
        if isinstance(effect, AtomEffect):
            atom = effect.atom
            out.add((atom.predicate, tuple([binding.get(a, a) for a in atom.args])))
        elif isinstance(effect, AndEffect):
            for part in effect.parts:
                self.effect_atoms(part, binding, out)
        elif isinstance(effect, ProbabilisticEffect):
            for _, branch in effect.branches:
                self.effect_atoms(branch, binding, out)
        elif isinstance(effect, ConditionalEffect):
            self.effect_atoms(effect.effect, binding, out)
        elif isinstance(effect, UniversalEffect):
            for inst in typed_bindings(effect.parameters, self.objects_of):
                self.effect_atoms(effect.effect, {**binding, **inst}, out)

    def parts(self, effect: Effect, binding: dict[str, str], where: str,
              guards: tuple[tuple[Condition, dict[str, str]], ...] = ()) -> list[RawPart]:
        """The independent parts of an effect (see :class:`EffectPart`): top-level ``and`` and
        ``forall`` are flattened, ``when`` conditions become the guards of what they hold."""
        if isinstance(effect, AndEffect):
            return [q for p in effect.parts for q in self.parts(p, binding, where, guards)]
        if isinstance(effect, UniversalEffect):
            return [q for inst in typed_bindings(effect.parameters, self.objects_of)
                    for q in self.parts(effect.effect, {**binding, **inst}, where, guards)]
        if isinstance(effect, ConditionalEffect):
            return self.parts(effect.effect, binding, where,
                              (*guards, (effect.condition, dict(binding))))
        return [(guards, id(effect), self.expand(effect, binding, where))]

    def number_terms(self, action: Action, terms: list[RewardTerm]) -> None:
        """Give each reward effect of ``action`` its index in ``terms`` (appended)."""
        rewards = [e for e in self.sub_effects[id(action)] if isinstance(e, RewardEffect)]
        for position, effect in enumerate(rewards):
            self.term_of[id(effect)] = len(terms)
            terms.append(RewardTerm(action.name, position, effect.amount))


ONE = Fraction(1)


def _times(p: Fraction, q: Fraction) -> Fraction:
    """``p * q``, without the cost of a Fraction product where one of them is one (the
    deterministic effects, nearly all of them)."""
    return q if p is ONE else p if q is ONE else p * q


def _guarded(change: RawChange, guards: tuple[tuple[Condition, dict[str, str]], ...]
             ) -> RawChange:
    return RawChange((*guards, *change.conditions), change.adds, change.deletes, change.reward,
                     change.terms)


def joint(parts: Sequence[RawPart], where: str) -> list[RawOutcome] | None:
    """The parts' product with the guards moved onto the changes (the joint outcome
    distribution, the same in every state), or None past :data:`MAX_OUTCOMES` outcomes."""
    out: list[RawOutcome] = [(ONE, [])]
    for guards, _, outcomes in parts:
        guarded = [(q, [_guarded(c, guards) for c in b]) for q, b in outcomes] if guards \
            else outcomes
        out = [(_times(p, q), a + b) for p, a in out for q, b in guarded]
        if len(out) > MAX_JOINT_OUTCOMES:
            return None
    return out



@dataclass(slots=True, eq=False)
class RawChange:
    """A change before compilation: its guards are (condition, binding) pairs, all to hold."""

    conditions: tuple[tuple[Condition, dict[str, str]], ...]
    adds: set[Atom]
    deletes: set[Atom]
    reward: float
    terms: tuple[int, ...] = ()


RawOutcome = tuple[Fraction, list[RawChange]]
RawPart = tuple[tuple[tuple[Condition, dict[str, str]], ...], int, list[RawOutcome]]
"""(guards, id of the lifted leaf effect, the leaf's outcomes)"""


def ground(domain: Domain, problem: Problem, keep_inapplicable: bool = False,
           max_actions: int = MAX_GROUND_ACTIONS) -> GroundTask:
    """Ground a checked domain and problem (see the module docstring for the mapping).

    With ``keep_inapplicable`` every typed binding of every action is kept, its precondition
    compiled but nothing pruned: the ground actions of a learning agent, which is not told the
    preconditions and may attempt any of them.

    A problem with more than ``max_actions`` bindings (typed, pruned by the static atoms) is
    refused before any is built: the bindings are counted first (:meth:`_Grounder.count`).
    """
    g = _Grounder(domain, problem, prune=not keep_inapplicable)
    _check_size(g, domain, problem, max_actions)
    # first pass: the bindings and the atoms their effects touch (the fluents), as
    # (predicate, args) keys; the effects are expanded only for the bindings whose
    # precondition survives the fluents' compilation
    effect_keys: set[Key] = set()
    terms: list[RewardTerm] = []
    schemas = []
    for action in domain.actions:
        g.number_terms(action, terms)
        schemas.append(_Schema(action, g, effect_keys))
    for axiom in domain.derived:  # the derived atoms, as the axioms' parameters allow
        for binding in typed_bindings([(p.name, p.type) for p in axiom.parameters],
                                      g.objects_of):
            effect_keys.add((axiom.name, tuple(binding.values())))
    atoms = tuple(Atom(predicate, args) for predicate, args in sorted(effect_keys))
    bit_of = {a: i for i, a in enumerate(atoms)}
    n_words = words_for(len(atoms))
    static_true = frozenset(a for a in g.init if a not in bit_of)
    compiler = ConditionCompiler(bit_of, static_true, g.objects_of, n_words)
    shared: dict[tuple[int, bool | None, int], EffectPart] = {}
    actions: list[GroundAction] = []
    for schema in schemas:
        schema.ground(g, compiler, shared, keep_inapplicable, actions)

    axioms = _ground_axioms(domain, g, compiler)
    if axioms is not None:
        actions = [_with_axioms(a, axioms) for a in actions]
    goal_reward, step_reward = reward_semantics(domain, problem, bool(terms))
    initial = mask({bit_of[a] for a in g.init if a in bit_of}, n_words)
    if axioms is not None:
        initial = axioms.close(initial[None, :])[0]
    return GroundTask(
        domain=domain,
        problem=problem,
        objects=g.objects,
        objects_of={t: g.objects_of(t) for t in domain.type_parents()},
        atoms=atoms,
        static_true=static_true,
        actions=tuple(actions),
        initial_state=initial,
        goal=compiler.compile(problem.goal, {}),
        goal_reward=goal_reward,
        step_reward=step_reward,
        bit_of=bit_of,
        reward_terms=tuple(terms),
        axioms=axioms,
    )


def _ground_axioms(domain: Domain, g: _Grounder, compiler: ConditionCompiler) -> Axioms | None:
    """The recursive derived predicates that lowering left as axioms, grounded in strata."""
    if not domain.derived:
        return None
    strata = []
    heads: set[int] = set()
    for names in derived_strata(domain.derived):
        rules = []
        for axiom in (a for a in domain.derived if a.name in names):
            params = [(p.name, p.type) for p in axiom.parameters]
            for binding in typed_bindings(params, g.objects_of):
                body = compiler.compile(axiom.condition, binding)
                head = compiler.bit_of_key[(axiom.name, tuple(binding[p] for p, _ in params))]
                heads.add(head)
                if body is not False:
                    rules.append((head, body))
        strata.append(tuple(rules))
    return Axioms(tuple(strata), mask(heads, compiler.n_words), frozenset(heads))


def _with_axioms(action: GroundAction, axioms: Axioms) -> GroundAction:
    """The action with the axioms re-evaluated after each of its outcomes."""
    def outcomes(os: tuple[Outcome, ...]) -> tuple[Outcome, ...]:
        return tuple(Outcome(o.probability, o.changes, axioms) for o in os)

    return GroundAction(action.schema, action.args, action.precondition,
                        None if action.outcomes is None else outcomes(action.outcomes),
                        tuple(EffectPart(p.guard, outcomes(p.outcomes), p.lifted)
                              for p in action.parts))


def _check_size(g: _Grounder, domain: Domain, problem: Problem, max_actions: int) -> None:
    """Refuse, before building any, a problem whose actions have more than ``max_actions``
    bindings in all, naming the action schema with the most."""
    if sum(g.upper_bound(a) for a in domain.actions) <= max_actions:
        return
    counts: list[tuple[int, bool, Action]] = []
    total = 0
    for action in domain.actions:
        n, exact = g.count(action, max(max_actions - total, 0))
        counts.append((n, exact, action))
        total += n
        if total > max_actions:
            break
    if total <= max_actions:
        return
    n, exact, action = max(counts, key=lambda c: c[0])
    if not exact:  # name the count where it takes no more than a bounded walk of the join
        total, done = g.count(action, max_actions, steps=max_actions)
        n, exact = (total, True) if done else (n, False)
    line = f" (line {action.span.line} of the domain)" if action.span is not None else ""
    raise GroundingError(
        f"problem '{problem.name}' has more than {max_actions:,} ground actions, counted "
        f"before building any: action '{action.name}'{line} alone has "
        f"{'' if exact else 'more than '}{n - (not exact):,}; raise the bound with "
        "--max-actions N (max_actions= in the library) or solve a smaller problem")


def _unguarded_leaves(sub_effects: list[Effect], effect: Effect) -> list[Effect] | None:
    """The leaves of an effect without ``when`` and ``forall`` (its parts are the same for
    every binding), or None for any other effect."""
    if all(isinstance(e, _FLAT) for e in sub_effects):
        return effect_parts(effect)
    return None


_FLAT = (AndEffect, AtomEffect, RewardEffect, ProbabilisticEffect)  # a tuple: faster than a |


def _row_getter(args: tuple[str, ...], place: dict[str, int]
                ) -> Callable[[tuple[str, ...]], tuple[str, ...]]:
    """The function from a binding row (parameter ``v`` at ``row[place[v]]``) to ``args``
    substituted (constants kept)."""
    if not all(a in place for a in args):
        return lambda row: tuple([row[place[a]] if a in place else a for a in args])
    if len(args) >= 2:
        return itemgetter(*[place[a] for a in args])  # type: ignore[return-value]
    if len(args) == 1:
        i = place[args[0]]
        return lambda row: (row[i],)
    return lambda row: ()


class _Schema:
    """One action schema grounded in one problem: its bindings, as rows of objects in the
    order of its parameters, and each distinct lifted atom of its precondition's literals and
    of its effect (where it has no ``when`` and ``forall``) substituted once per row, as a
    :data:`Key`. Constructing it is the grounder's first pass (the effects' keys are added to
    ``effect_keys``); :meth:`ground` the second."""

    def __init__(self, action: Action, g: _Grounder, effect_keys: set[Key]) -> None:
        self.action = action
        self.names = names = [p.name for p in action.parameters]
        self.rows = g.bindings(action)
        sub_effects = g.sub_effects[id(action)]
        self.flat = _unguarded_leaves(sub_effects, action.effect)
        self.atoms: dict[tuple[str, tuple[str, ...]], int] = {}
        """Lifted atom (predicate, terms) -> its place in each row's keys."""
        place = {name: i for i, name in enumerate(names)}
        literals = g.literals(action)
        self.literals: list[tuple[bool, int]] | None = None
        self.equalities: list[tuple[bool, Callable[[tuple[str, ...]], tuple[str, ...]]]] = []
        if literals is not None:
            self.literals = []
            for positive, predicate, terms in literals:
                if predicate is None:
                    self.equalities.append((positive, _row_getter(terms, place)))
                else:
                    self.literals.append((positive, self._place(predicate, terms)))
        # a deterministic effect's one outcome: the places of the atoms it adds and deletes
        self.plan: _Plan | None = None
        if self.flat is not None and all(isinstance(e, AtomEffect | RewardEffect)
                                         for e in self.flat):
            adds: list[int] = []
            deletes: list[int] = []
            for leaf in self.flat:
                if isinstance(leaf, AtomEffect):
                    (adds if leaf.positive else deletes).append(
                        self._place(leaf.atom.predicate, leaf.atom.args))
            rewards = [leaf for leaf in self.flat if isinstance(leaf, RewardEffect)]
            self.plan = (1.0, adds, deletes, sum(leaf.amount for leaf in rewards),
                         tuple(g.term_of[id(leaf)] for leaf in rewards))
        effect = [] if self.flat is None else [
            self._place(e.atom.predicate, e.atom.args) for e in sub_effects
            if isinstance(e, AtomEffect)]
        getters: dict[tuple[str, ...], Callable[[tuple[str, ...]], tuple[str, ...]]] = {}
        for _, terms in self.atoms:
            if terms not in getters:
                getters[terms] = _row_getter(terms, place)
        substitute = [(predicate, getters[terms]) for predicate, terms in self.atoms]
        self.keys = [[(predicate, get(row)) for predicate, get in substitute]
                     for row in self.rows]
        if self.flat is None:
            for row in self.rows:
                g.effect_atoms(action.effect, self.binding(row), effect_keys)
        else:
            for keys in self.keys:
                effect_keys.update([keys[i] for i in effect])

    def binding(self, row: tuple[str, ...]) -> dict[str, str]:
        return dict(zip(self.names, row, strict=True))

    def _place(self, predicate: str, terms: tuple[str, ...]) -> int:
        return self.atoms.setdefault((predicate, terms), len(self.atoms))

    def precondition(self, compiler: ConditionCompiler, row: tuple[str, ...], keys: list[Key]
                     ) -> Compiled:
        if self.literals is None:
            return compiler.compile(self.action.precondition, self.binding(row))
        for positive, get in self.equalities:
            left, right = get(row)
            if (left == right) != positive:
                return False
        return compiler.conjunction([(positive, keys[i]) for positive, i in self.literals])

    def ground(self, g: _Grounder, compiler: ConditionCompiler,
               shared: dict[tuple[int, bool | None, int], EffectPart], keep_inapplicable: bool,
               out: list[GroundAction]) -> None:
        """Append the schema's ground actions to ``out``, in the order of its rows."""
        action, flat, plan = self.action, self.flat, self.plan
        template: _LiftedEffect | None = None
        leaves: dict[int, int] = {}
        for row, keys in zip(self.rows, self.keys, strict=True):
            pre = self.precondition(compiler, row, keys)
            if pre is False and not keep_inapplicable:
                continue
            if flat is not None:
                if template is None:
                    where = f"action ({' '.join((action.name, *row))})"  # as any other
                    template = _LiftedEffect(g, flat, compiler, where, shared, self.atoms,
                                             plan)
                outcomes = (template.outcome(plan, keys),) if plan is not None else \
                    template.outcomes(keys)
                out.append(GroundAction(action.name, row, pre, outcomes,
                                        partial(template.parts, keys)))
                continue
            if not leaves:
                leaves = {id(leaf): i for i, leaf in enumerate(effect_parts(action.effect))}
            where = f"action ({' '.join((action.name, *row))})"
            parts = g.parts(action.effect, self.binding(row), where)
            joint_outcomes = joint(parts, where)
            compiled = (None if joint_outcomes is None
                        else _compile_outcomes(joint_outcomes, compiler, compiler.bit_of))
            ground_parts = []
            for guards, leaf, part_outcomes in parts:
                guard = compiler.conjoin([compiler.compile(c, b) for c, b in guards])
                if guard is not False:
                    ground_parts.append(EffectPart(guard, _compile_outcomes(
                        part_outcomes, compiler, compiler.bit_of), leaves[leaf]))
            out.append(GroundAction(action.name, row, pre, compiled, tuple(ground_parts)))


_Plan = tuple[float, list[int], list[int], float, tuple[int, ...]]
"""A lifted outcome: probability, the atoms it adds and deletes (as places in a row's keys, see
:class:`_Schema`), its reward and reward terms."""


class _LiftedEffect:
    """An effect without ``when`` and ``forall``, expanded once for its action schema: its
    outcomes and its parts' outcomes are the same lifted distributions for every binding, only
    their atoms are looked up per binding (in the row's keys, see :class:`_Schema`). The
    deterministic parts of one atom or one reward equal in value are shared between the ground
    actions of one task."""

    def __init__(self, grounder: _Grounder, leaves: list[Effect], compiler: ConditionCompiler,
                 where: str, shared: dict[tuple[int, bool | None, int], EffectPart],
                 places: dict[tuple[str, tuple[str, ...]], int], plan: _Plan | None) -> None:
        """``plan``: the one outcome of a deterministic effect (else None: expanded here)."""
        self.compiler = compiler
        self.bit_of = compiler.bit_of_key
        self.shared = shared
        self.term_of = grounder.term_of
        self.places = places
        self.lifted_leaves = leaves
        self.expanded: list[list[RawOutcome]] | None = None
        if plan is not None:
            self.joint: list[_Plan] | None = [plan]
        else:
            self.expanded = [grounder.expand(leaf, {}, where) for leaf in leaves]
            outcomes = joint([((), i, o) for i, o in enumerate(self.expanded)], where)
            self.joint = None if outcomes is None else [self._plan(o) for o in outcomes]
        self._leaves: list[tuple[int, Effect, list[_Plan], int]] | None = None

    @property
    def leaves(self) -> list[tuple[int, Effect, list[_Plan], int]]:
        """Per leaf: its number, the leaf, its outcomes' plans and the place of its atom (-1
        for a reward); built on the first :meth:`parts` (the factored learners' need)."""
        if self._leaves is None:
            plans = ([[self._leaf_plan(leaf)] for leaf in self.lifted_leaves]
                     if self.expanded is None else
                     [[self._plan(o) for o in outcomes] for outcomes in self.expanded])
            self._leaves = [
                (i, leaf, leaf_plans, self.places[(leaf.atom.predicate, leaf.atom.args)]
                 if isinstance(leaf, AtomEffect) else -1)
                for i, (leaf, leaf_plans) in enumerate(zip(self.lifted_leaves, plans,
                                                           strict=True))]
        return self._leaves

    def _leaf_plan(self, leaf: Effect) -> _Plan:
        if isinstance(leaf, RewardEffect):
            return (1.0, [], [], leaf.amount, (self.term_of[id(leaf)],))
        assert isinstance(leaf, AtomEffect)
        place = self.places[(leaf.atom.predicate, leaf.atom.args)]
        return (1.0, [place], [], 0.0, ()) if leaf.positive else (1.0, [], [place], 0.0, ())

    def _plan(self, outcome: RawOutcome) -> _Plan:
        probability, changes = outcome
        places = self.places
        adds = [places[(a.predicate, a.args)] for c in changes for a in c.adds]
        deletes = [places[(a.predicate, a.args)] for c in changes for a in c.deletes]
        return (float(probability), adds, deletes, sum(c.reward for c in changes),
                tuple(t for c in changes for t in c.terms))

    def outcome(self, plan: _Plan, keys: list[Key]) -> Outcome:
        bit_of, mask = self.bit_of, self.compiler.mask
        probability, adds, deletes, reward, terms = plan
        add_bits = frozenset([bit_of[keys[i]] for i in adds])
        delete_bits = frozenset([bit_of[keys[i]] for i in deletes])
        return Outcome(probability, (Change(None, mask(add_bits), mask(delete_bits), reward,
                                            add_bits, delete_bits, terms),))

    def outcomes(self, keys: list[Key]) -> tuple[Outcome, ...] | None:
        """The joint outcomes of the row whose keys are ``keys`` (None past
        :data:`MAX_JOINT_OUTCOMES`)."""
        return None if self.joint is None else tuple([self.outcome(p, keys) for p in self.joint])

    def parts(self, keys: list[Key]) -> tuple[EffectPart, ...]:
        out = []
        for lifted, leaf, plans, place in self.leaves:
            key: tuple[int, bool | None, int] | None = None
            if isinstance(leaf, AtomEffect):
                key = (lifted, leaf.positive, self.bit_of[keys[place]])
            elif isinstance(leaf, RewardEffect):
                key = (lifted, None, self.term_of[id(leaf)])
            part = None if key is None else self.shared.get(key)
            if part is None:
                part = EffectPart(True, tuple([self.outcome(p, keys) for p in plans]), lifted)
                if key is not None:
                    self.shared[key] = part
            out.append(part)
        return tuple(out)


def _compile_outcomes(outcomes: Sequence[RawOutcome], compiler: ConditionCompiler,
                      bit_of: Mapping[Atom, int]) -> tuple[Outcome, ...]:
    result: list[Outcome] = []
    for probability, changes in outcomes:
        base_add: set[int] = set()
        base_del: set[int] = set()
        base_reward = 0.0
        base_terms: list[int] = []
        conditional: list[Change] = []
        for change in changes:
            add_bits = frozenset([bit_of[a] for a in change.adds])
            del_bits = frozenset([bit_of[a] for a in change.deletes])
            guard = (True if not change.conditions else
                     compiler.conjoin([compiler.compile(c, b) for c, b in change.conditions]))
            if guard is False:
                continue
            if guard is True:
                base_add |= add_bits
                base_del |= del_bits
                base_reward += change.reward
                base_terms.extend(change.terms)
            else:
                conditional.append(Change(guard, compiler.mask(add_bits), compiler.mask(del_bits),
                                          change.reward, add_bits, del_bits, change.terms))
        adds, deletes = frozenset(base_add), frozenset(base_del)
        base = Change(None, compiler.mask(adds), compiler.mask(deletes), base_reward, adds,
                      deletes, tuple(base_terms))
        result.append(Outcome(float(probability), (base, *conditional)))
    return tuple(result)
