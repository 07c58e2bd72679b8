"""Domains, problems and the parts they are made of."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

from strips_apprentice.model.conditions import FALSE, TRUE, Atom, Condition, walk
from strips_apprentice.model.effects import AndEffect, Effect
from strips_apprentice.model.numeric import FunctionTerm
from strips_apprentice.model.span import Span
from strips_apprentice.model.types import OBJECT_TYPE, TypeRef, is_subtype


def is_variable(term: str) -> bool:
    return term.startswith("?")


@dataclass(frozen=True, slots=True)
class TypedName:
    """A name with its declared type: a parameter ``?x - block``, an object, a constant, a type."""

    name: str
    type: TypeRef = OBJECT_TYPE
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class PredicateSignature:
    """A predicate ``(name ?x - t ...)`` of ``(:predicates ...)``."""

    name: str
    parameters: tuple[TypedName, ...] = ()
    span: Span | None = field(default=None, compare=False, repr=False)

    @property
    def arity(self) -> int:
        return len(self.parameters)


@dataclass(frozen=True, slots=True)
class FunctionSignature:
    """A numeric function ``(name ?x - t ...) - number`` of ``(:functions ...)``."""

    name: str
    parameters: tuple[TypedName, ...] = ()
    span: Span | None = field(default=None, compare=False, repr=False)

    @property
    def arity(self) -> int:
        return len(self.parameters)


@dataclass(frozen=True, slots=True)
class DerivedPredicate:
    """``(:derived (name ?x - t ...) condition)``: an axiom (PDDL 2.2); the atom holds in a state
    iff the condition of one of its axioms does (the least fixpoint, for recursive ones)."""

    name: str
    parameters: tuple[TypedName, ...]
    condition: Condition
    span: Span | None = field(default=None, compare=False, repr=False)


def derived_strata(axioms: Sequence[DerivedPredicate]) -> list[list[str]]:
    """The derived predicates in strata: the strongly connected components of "an axiom of
    one uses the other", each after those it uses (members in the order of their first axiom).
    A stratum of one predicate that does not use itself is non-recursive."""
    order = list(dict.fromkeys(a.name for a in axioms))
    uses: dict[str, list[str]] = {name: [] for name in order}
    for axiom in axioms:
        for cond in walk(axiom.condition):
            if isinstance(cond, Atom) and cond.predicate in uses \
                    and cond.predicate not in uses[axiom.name]:
                uses[axiom.name].append(cond.predicate)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    strata: list[list[str]] = []

    def connect(name: str) -> None:  # Tarjan's: a component comes out after those it uses
        index[name] = low[name] = len(index)
        stack.append(name)
        for used in uses[name]:
            if used not in index:
                connect(used)
                low[name] = min(low[name], low[used])
            elif used in stack:
                low[name] = min(low[name], index[used])
        if low[name] == index[name]:
            component: list[str] = []
            while not component or component[-1] != name:
                component.append(stack.pop())
            strata.append(sorted(component, key=order.index))

    for name in order:
        if name not in index:
            connect(name)
    return strata


@dataclass(frozen=True, slots=True)
class Action:
    """A lifted action schema (a stochastic STRIPS operator when its effect is probabilistic)."""

    name: str
    parameters: tuple[TypedName, ...] = ()
    precondition: Condition = TRUE
    effect: Effect = AndEffect(())
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Domain:
    """A PPDDL domain.

    ``types`` lists (type, parent) pairs in declaration order; ``step_reward`` is the extension
    ``(:step-reward r)``: a reward added to every attempted step, applicable or not. ``derived``
    holds the axioms; their predicates are declared in ``predicates`` like any other.
    """

    name: str
    requirements: tuple[str, ...] = ()
    types: tuple[TypedName, ...] = ()
    constants: tuple[TypedName, ...] = ()
    predicates: tuple[PredicateSignature, ...] = ()
    actions: tuple[Action, ...] = ()
    step_reward: float | None = None
    functions: tuple[FunctionSignature, ...] = ()
    derived: tuple[DerivedPredicate, ...] = ()
    span: Span | None = field(default=None, compare=False, repr=False)

    def action(self, name: str) -> Action:
        for action in self.actions:
            if action.name == name:
                return action
        raise KeyError(name)

    def type_parents(self) -> dict[str, str]:
        """Type -> parent type, ``object`` included as its own root."""
        parents = {OBJECT_TYPE: OBJECT_TYPE}
        for t in self.types:
            if isinstance(t.type, str):  # the checker refuses (either ...) as a parent type
                parents.setdefault(t.name, t.type)
        for t in self.types:  # a parent named only as a parent is a type under object
            if isinstance(t.type, str):
                parents.setdefault(t.type, OBJECT_TYPE)
        return parents

    def is_subtype(self, child: TypeRef, ancestor: TypeRef) -> bool:
        return is_subtype(self.type_parents(), child, ancestor)


@dataclass(frozen=True, slots=True)
class Problem:
    """A PPDDL problem, with the extensions ``(:horizon H)`` and ``(:discount g)``.

    ``goal_reward`` is ``(:goal-reward r)``; ``metric`` is e.g. ``("maximize", "reward")`` or
    ``("minimize", "total-cost")``; ``init_values`` are the ``(= (f a) 2)`` of ``:init``.
    """

    name: str
    domain_name: str
    requirements: tuple[str, ...] = ()
    objects: tuple[TypedName, ...] = ()
    init: tuple[Atom, ...] = ()
    goal: Condition = FALSE
    goal_reward: float | None = None
    metric: tuple[str, str] | None = None
    horizon: int | None = None
    discount: float | None = None
    init_values: tuple[tuple[FunctionTerm, Fraction], ...] = ()
    span: Span | None = field(default=None, compare=False, repr=False)
