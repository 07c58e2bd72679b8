"""A reference planner for cross-checking the toolkit: simple and slow on purpose.

It takes the lifted model straight from the parser (:class:`Domain`, :class:`Problem`) and shares no
code with ``strips_apprentice.grounding`` or ``strips_apprentice.planning``. Everything is plain
Python: a state is a frozenset of ground atoms (static facts included, they simply never change),
conditions are evaluated by recursion over the lifted formula under a binding, an effect is expanded
into its outcome distribution in the state it is applied to, reachable states are found breadth
first in dicts, and values come from finite-horizon backward induction over dicts.

Semantics (the toolkit's, restated here so that this file can be read alone):

- An action is applicable where its precondition holds; a goal state or a state with no applicable
  action is terminal, with value 0. Goal states are never expanded.
- ``and`` takes the product of its parts' outcome distributions; ``probabilistic`` picks a branch
  with its probability, the leftover mass being a no-change outcome; ``when`` conditions are
  evaluated in the state before the action; an outcome deletes first, then adds.
- The reward of a transition (s, a, s') is the sum of the outcome's reward effects, plus the step
  reward ``(:step-reward r)``, plus the goal reward when s' satisfies the goal. A problem that
  declares no reward at all gets a goal reward of 1: V*(s0) is then the probability of reaching
  the goal within the horizon.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction

from strips_apprentice.model import (
    OBJECT_TYPE,
    Action,
    And,
    AndEffect,
    Atom,
    AtomEffect,
    Condition,
    ConditionalEffect,
    DerivedPredicate,
    Domain,
    Effect,
    Equals,
    Exists,
    Forall,
    Imply,
    Not,
    Or,
    ProbabilisticEffect,
    Problem,
    RewardEffect,
    UniversalEffect,
)

GroundAtom = tuple[str, ...]
"""``(predicate, arg, ...)``: a plain tuple hashes far faster than a model :class:`Atom`."""
State = frozenset[GroundAtom]
Binding = dict[str, str]
Transition = tuple[float, State, float]
"""(probability, next state, reward)."""


@dataclass(frozen=True)
class RawOutcome:
    """One outcome of an effect in a given state: what it adds, deletes and earns."""

    probability: Fraction
    adds: frozenset[GroundAtom]
    deletes: frozenset[GroundAtom]
    reward: float


NO_CHANGE = RawOutcome(Fraction(1), frozenset(), frozenset(), 0.0)


class ReferenceModel:
    """The MDP of a domain and problem, computed one state at a time on demand."""

    def __init__(self, domain: Domain, problem: Problem) -> None:
        self.domain = domain
        self.problem = problem
        self.type_of: dict[str, str] = {}
        for typed in (*domain.constants, *problem.objects):
            self.type_of.setdefault(typed.name, typed.type)
        self.parent_of: dict[str, str] = {t.name: t.type for t in domain.types}
        self.strata = _strata(domain)
        self.initial_state: State = self.derive(frozenset((a.predicate, *a.args)
                                                          for a in problem.init))
        self.goal_reward, self.step_reward = self._rewards()
        self.changed_predicates = {e.atom.predicate for a in domain.actions
                                   for e in _effects(a.effect) if isinstance(e, AtomEffect)}
        self.changed_predicates |= {a.name for a in domain.derived}
        self.ground_actions = [
            (action, binding)
            for action in domain.actions
            for binding in self.instances(tuple((p.name, p.type) for p in action.parameters))
            if self._possibly_true(action.precondition, binding)
        ]

    # ------------------------------------------------------------------ objects and types
    def is_a(self, type_: str, ancestor: str) -> bool:
        seen: set[str] = set()
        while type_ not in seen:
            if type_ == ancestor:
                return True
            seen.add(type_)
            type_ = self.parent_of.get(type_, OBJECT_TYPE)
        return ancestor == OBJECT_TYPE

    def objects(self, type_: str) -> list[str]:
        return [o for o, t in self.type_of.items() if self.is_a(t, type_)]

    def instances(self, parameters: tuple[tuple[str, str], ...]) -> Iterator[Binding]:
        """Every typed binding of the variables."""
        names = [name for name, _ in parameters]
        for values in itertools.product(*(self.objects(t) for _, t in parameters)):
            yield dict(zip(names, values, strict=True))

    # ------------------------------------------------------------------ derived predicates
    def derive(self, state: State) -> State:
        """``state`` with its derived atoms recomputed: stratum by stratum (lowest first), each
        stratum's axioms applied until nothing new holds (the least fixpoint)."""
        derived = {a.name for a in self.domain.derived}
        state = frozenset(atom for atom in state if atom[0] not in derived)
        for stratum in self.strata:
            while True:
                new = {(axiom.name, *binding.values())
                       for axiom in stratum
                       for binding in self.instances(tuple((p.name, p.type)
                                                           for p in axiom.parameters))
                       if self.holds(axiom.condition, binding, state)}
                if new <= state:
                    break
                state = state | new
        return state

    # ------------------------------------------------------------------ rewards
    def _rewards(self) -> tuple[float, float]:
        """(goal reward, step reward)."""
        step = self.domain.step_reward
        has_reward_effects = any(_has_reward(a.effect) for a in self.domain.actions)
        if self.problem.goal_reward is not None:
            return float(self.problem.goal_reward), float(step or 0.0)
        if step is None and not has_reward_effects:
            return 1.0, 0.0
        return 0.0, float(step or 0.0)

    # ------------------------------------------------------------------ conditions
    def holds(self, cond: Condition, binding: Binding, state: State) -> bool:
        if isinstance(cond, Atom):
            return (cond.predicate, *(binding.get(a, a) for a in cond.args)) in state
        if isinstance(cond, Equals):
            return binding.get(cond.left, cond.left) == binding.get(cond.right, cond.right)
        if isinstance(cond, Not):
            return not self.holds(cond.body, binding, state)
        if isinstance(cond, And):
            return all(self.holds(p, binding, state) for p in cond.parts)
        if isinstance(cond, Or):
            return any(self.holds(p, binding, state) for p in cond.parts)
        if isinstance(cond, Imply):
            return (not self.holds(cond.antecedent, binding, state)
                    or self.holds(cond.consequent, binding, state))
        if isinstance(cond, Exists):
            return any(self.holds(cond.body, {**binding, **inst}, state)
                       for inst in self.instances(cond.parameters))
        if isinstance(cond, Forall):
            return all(self.holds(cond.body, {**binding, **inst}, state)
                       for inst in self.instances(cond.parameters))
        raise TypeError(f"not a condition: {cond!r}")

    def _possibly_true(self, cond: Condition, binding: Binding) -> bool:
        """False only if the condition is false in every state that agrees with the initial
        state on the predicates no action changes (so in every reachable state).

        Pure speed: it spares :meth:`transitions` the bindings that can never apply.
        """
        return _kleene(self, cond, binding, self.changed_predicates, True) is not False

    def is_goal(self, state: State) -> bool:
        return self.holds(self.problem.goal, {}, state)

    # ------------------------------------------------------------------ effects
    def outcomes(self, effect: Effect, binding: Binding, state: State) -> list[RawOutcome]:
        """The outcome distribution of ``effect`` applied in ``state``."""
        if isinstance(effect, AtomEffect):
            atom = (effect.atom.predicate, *(binding.get(a, a) for a in effect.atom.args))
            if effect.positive:
                return [RawOutcome(Fraction(1), frozenset({atom}), frozenset(), 0.0)]
            return [RawOutcome(Fraction(1), frozenset(), frozenset({atom}), 0.0)]
        if isinstance(effect, RewardEffect):
            return [RawOutcome(Fraction(1), frozenset(), frozenset(), effect.amount)]
        if isinstance(effect, AndEffect):
            return _product([self.outcomes(p, binding, state) for p in effect.parts])
        if isinstance(effect, UniversalEffect):
            return _product([self.outcomes(effect.effect, {**binding, **inst}, state)
                             for inst in self.instances(effect.parameters)])
        if isinstance(effect, ProbabilisticEffect):
            out = [RawOutcome(p * o.probability, o.adds, o.deletes, o.reward)
                   for p, branch in effect.branches
                   for o in self.outcomes(branch, binding, state)]
            leftover = 1 - sum((p for p, _ in effect.branches), Fraction(0))
            if leftover < 0:
                raise ValueError(f"probabilities of {effect!r} sum to more than 1")
            out.append(RawOutcome(leftover, frozenset(), frozenset(), 0.0))
            return out
        if isinstance(effect, ConditionalEffect):
            if self.holds(effect.condition, binding, state):
                return self.outcomes(effect.effect, binding, state)
            return [NO_CHANGE]
        raise TypeError(f"not an effect: {effect!r}")

    def transitions(self, state: State) -> dict[str, list[Transition]]:
        """Ground action name -> its (probability, next state, reward) list; empty if terminal."""
        if self.is_goal(state):
            return {}
        result: dict[str, list[Transition]] = {}
        for action, binding in self.ground_actions:
            if not self.holds(action.precondition, binding, state):
                continue
            outcomes = self.outcomes(action.effect, binding, state)
            total = sum((o.probability for o in outcomes), Fraction(0))
            if total != 1:
                raise ValueError(f"outcomes of {_name(action, binding)} sum to {total}")
            merged: dict[tuple[State, float], Fraction] = {}
            for o in outcomes:
                if o.probability == 0:
                    continue
                after = self.derive((state - o.deletes) | o.adds)
                reward = o.reward + self.step_reward + (self.goal_reward if self.is_goal(after)
                                                         else 0.0)
                merged[after, reward] = merged.get((after, reward), Fraction(0)) + o.probability
            result[_name(action, binding)] = [(float(p), s, r) for (s, r), p in merged.items()]
        return result


@dataclass(frozen=True)
class Reachable:
    """States found breadth first from the initial state.

    ``depth[s]`` is the number of steps from the initial state to ``s``; ``successors`` holds
    the transitions of every state that was expanded (all non-goal states within ``max_depth - 1``
    steps, or all of them when the exploration was not limited).
    """

    initial_state: State
    depth: dict[State, int]
    successors: dict[State, dict[str, list[Transition]]]
    max_depth: int | None

    @property
    def n_states(self) -> int:
        return len(self.depth)


def explore(model: ReferenceModel, max_depth: int | None = None,
            max_states: int | None = None) -> Reachable:
    """Breadth-first search; states at ``max_depth`` are found but not expanded."""
    s0 = model.initial_state
    depth = {s0: 0}
    known = {s0: s0}
    successors: dict[State, dict[str, list[Transition]]] = {}
    queue = deque([s0])
    while queue:
        state = queue.popleft()
        if max_depth is not None and depth[state] >= max_depth:
            continue
        successors[state] = transitions = model.transitions(state)
        for outcomes in transitions.values():
            for i, (p, after, reward) in enumerate(outcomes):
                if after not in depth:
                    depth[after] = depth[state] + 1
                    queue.append(after)
                    known[after] = after
                # keep one copy of each state: a search of 10^5 states would not fit otherwise
                outcomes[i] = (p, known[after], reward)
        if max_states is not None and len(depth) > max_states:
            raise RuntimeError(f"more than {max_states} reachable states")
    return Reachable(s0, depth, successors, max_depth)


def backward_induction(reachable: Reachable, horizon: int, gamma: float) -> dict[State, float]:
    """V_H over the states within reach of the horizon: ``V_0 = 0`` and
    ``V_t(s) = max_a sum_s' T(s, a, s') (R(s, a, s') + gamma V_{t-1}(s'))``, 0 where terminal.

    ``V_t`` is computed for the states within ``horizon - t`` steps of the initial state, whose
    successors all lie within ``horizon - t + 1`` steps, so a search limited to ``horizon`` steps
    is enough.
    """
    if reachable.max_depth is not None and reachable.max_depth < horizon:
        raise ValueError(f"explored to depth {reachable.max_depth}, need {horizon}")
    values = {s: 0.0 for s in reachable.depth}
    for t in range(1, horizon + 1):
        new: dict[State, float] = {}
        for state, d in reachable.depth.items():
            if d > horizon - t:
                continue
            actions = reachable.successors[state]
            if not actions:
                new[state] = 0.0
                continue
            new[state] = max(sum(p * (r + gamma * values[after]) for p, after, r in outcomes)
                             for outcomes in actions.values())
        values = new
    return values


def optimal_value(domain: Domain, problem: Problem, horizon: int, gamma: float = 1.0) -> float:
    """V*(s0) with ``horizon`` steps to go, searching only as deep as the horizon reaches."""
    model = ReferenceModel(domain, problem)
    reachable = explore(model, max_depth=horizon)
    return backward_induction(reachable, horizon, gamma)[model.initial_state]


# ---------------------------------------------------------------------- small pieces
def _strata(domain: Domain) -> list[list[DerivedPredicate]]:
    """The axioms grouped by stratum number, lowest first: a predicate's stratum is at least
    that of each derived predicate it uses, and above that of each it uses under negation."""
    names = {a.name for a in domain.derived}
    level = dict.fromkeys(names, 0)
    for _ in range(len(names) + 1):
        changed = False
        for axiom in domain.derived:
            for used, positive in _polarities(axiom.condition, True):
                if used in names:
                    least = level[used] + (0 if positive else 1)
                    if level[axiom.name] < least:
                        level[axiom.name], changed = least, True
        if not changed:
            break
    else:
        raise ValueError("derived predicates not stratifiable")
    return [[a for a in domain.derived if level[a.name] == k]
            for k in sorted(set(level.values()))]


def _polarities(cond: Condition, positive: bool) -> Iterator[tuple[str, bool]]:
    if isinstance(cond, Atom):
        yield cond.predicate, positive
    elif isinstance(cond, Not):
        yield from _polarities(cond.body, not positive)
    elif isinstance(cond, And | Or):
        for part in cond.parts:
            yield from _polarities(part, positive)
    elif isinstance(cond, Imply):
        yield from _polarities(cond.antecedent, not positive)
        yield from _polarities(cond.consequent, positive)
    elif isinstance(cond, Exists | Forall):
        yield from _polarities(cond.body, positive)


def _product(parts: list[list[RawOutcome]]) -> list[RawOutcome]:
    out = [NO_CHANGE]
    for part in parts:
        out = [RawOutcome(a.probability * b.probability, a.adds | b.adds, a.deletes | b.deletes,
                          a.reward + b.reward) for a in out for b in part]
    return out


def _effects(effect: Effect) -> Iterator[Effect]:
    yield effect
    if isinstance(effect, AndEffect):
        for part in effect.parts:
            yield from _effects(part)
    elif isinstance(effect, ProbabilisticEffect):
        for _, branch in effect.branches:
            yield from _effects(branch)
    elif isinstance(effect, ConditionalEffect | UniversalEffect):
        yield from _effects(effect.effect)


def _has_reward(effect: Effect) -> bool:
    return any(isinstance(e, RewardEffect) for e in _effects(effect))


def _name(action: Action, binding: Binding) -> str:
    return f"({' '.join((action.name, *(binding[p.name] for p in action.parameters)))})"


def _kleene(model: ReferenceModel, cond: Condition, binding: Binding, changed: set[str],
            positive: bool) -> bool | None:
    """Three-valued truth of ``cond`` (negated unless ``positive``): atoms of changed predicates
    are unknown (None), the others are read from the initial state."""
    if isinstance(cond, Atom):
        if cond.predicate in changed:
            return None
        return model.holds(cond, binding, model.initial_state) == positive
    if isinstance(cond, Equals):
        return model.holds(cond, binding, model.initial_state) == positive
    if isinstance(cond, Not):
        return _kleene(model, cond.body, binding, changed, not positive)
    if isinstance(cond, Imply):
        return _kleene(model, Or((Not(cond.antecedent), cond.consequent)), binding, changed,
                       positive)
    if isinstance(cond, And | Or | Exists | Forall):
        if isinstance(cond, And | Or):
            values = [_kleene(model, p, binding, changed, positive) for p in cond.parts]
        else:
            values = [_kleene(model, cond.body, {**binding, **inst}, changed, positive)
                      for inst in model.instances(cond.parameters)]
        if isinstance(cond, And | Forall) == positive:  # a conjunction
            return False if False in values else (None if None in values else True)
        return True if True in values else (None if None in values else False)
    raise TypeError(f"not a condition: {cond!r}")
