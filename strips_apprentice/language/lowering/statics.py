"""New static predicates: what the numeric rewrites compute from :init, as atoms over objects.

A comparison such as ``(<= (f ?x) 3)`` over functions whose values no effect changes becomes a
new static predicate holding for the bindings where it is true (an undefined side makes it
false, as in PDDL 2.1); the reward and fluent rewrites make their guards and relations the same
way, through one :class:`Statics` per problem.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from fractions import Fraction

from strips_apprentice.model import (
    FALSE,
    TRUE,
    Atom,
    Comparison,
    Condition,
    Domain,
    Expression,
    FunctionTerm,
    Number,
    Operation,
    PredicateSignature,
    Problem,
    TypedName,
    TypeRef,
    is_subtype,
    is_variable,
)
from strips_apprentice.model.numeric import evaluate, function_terms

_COMPARE: dict[str, Callable[[Fraction, Fraction], bool]] = {
    "<": lambda a, b: a < b, "<=": lambda a, b: a <= b, "=": lambda a, b: a == b,
    ">=": lambda a, b: a >= b, ">": lambda a, b: a > b}
COMPARISON_NAMES = {"<": "lt", "<=": "le", "=": "eq", ">=": "ge", ">": "gt"}


def compares(op: str, left: Fraction | None, right: Fraction | None) -> bool:
    """Whether ``left op right`` holds; false when a side is undefined (PDDL 2.1)."""
    return left is not None and right is not None and _COMPARE[op](left, right)


def with_values(expression: Expression, values: dict[FunctionTerm, Fraction]) -> Expression:
    """``expression`` with the given (lifted) function terms replaced by numbers."""
    if isinstance(expression, FunctionTerm) and expression in values:
        return Number(values[expression])
    if isinstance(expression, Operation):
        return Operation(expression.op, tuple(with_values(o, values)
                                              for o in expression.operands))
    return expression


def variables(expressions: Iterable[Expression]) -> list[str]:
    """The variables the function terms of ``expressions`` read, in order of appearance."""
    return list(dict.fromkeys(a for e in expressions for t in function_terms(e)
                              for a in t.args if is_variable(a)))


@dataclass
class ActionGuards:
    """What an action's effects add to its precondition: the action is applicable only where
    the values they read are defined (PDDL 2.1)."""

    parameters: set[str]
    conditions: list[Condition] = field(default_factory=list)


@dataclass
class Statics:
    """A problem's objects and the names taken, with the static predicates made so far: their
    signatures (:attr:`predicates`) and their atoms in :init (:attr:`init`)."""

    objects: list[str]
    type_of: dict[str, TypeRef]
    parents: dict[str, str]
    used: set[str]
    predicates: list[PredicateSignature] = field(default_factory=list)
    init: list[Atom] = field(default_factory=list)

    @classmethod
    def of(cls, domain: Domain, problem: Problem) -> Statics:
        typed = list(domain.constants) + list(problem.objects)
        return cls(list(dict.fromkeys(t.name for t in typed)), {t.name: t.type for t in typed},
                   domain.type_parents(), {p.name for p in domain.predicates})

    def fresh(self, base: str) -> str:
        """A predicate name not taken yet: ``base``, else ``base-2``, ``base-3``, ..."""
        name, k = base, 1
        while name in self.used:
            k += 1
            name = f"{base}-{k}"
        self.used.add(name)
        return name

    def objects_of(self, type_: TypeRef) -> list[str]:
        return [o for o in self.objects if is_subtype(self.parents, self.type_of[o], type_)]

    def bindings(self, variables: list[str], scope: dict[str, TypeRef]
                 ) -> Iterable[dict[str, str]]:
        """Every binding of ``variables`` to objects of their types in ``scope``."""
        for values in itertools.product(*(self.objects_of(scope[v]) for v in variables)):
            yield dict(zip(variables, values, strict=True))

    def predicate(self, base: str, variables: list[str], scope: dict[str, TypeRef],
                  holds: Iterable[dict[str, str]]) -> Atom:
        """A new static predicate over ``variables``, true in :init for the ``holds`` bindings."""
        name = self.fresh(base)
        types = [scope[v] for v in variables]
        self.predicates.append(PredicateSignature(
            name, tuple(TypedName(f"?x{i}", t) for i, t in enumerate(types))))
        self.init.extend(Atom(name, tuple(b[v] for v in variables)) for b in holds)
        return Atom(name, tuple(variables))


def static_comparison(statics: Statics, cond: Comparison, scope: dict[str, TypeRef],
                      value_of: dict[FunctionTerm, Fraction]) -> Condition:
    """``cond``, over functions with the values ``value_of``, as a new static predicate over
    its variables (``true`` or ``false`` without any)."""
    names = variables((cond.left, cond.right))

    def holds(binding: dict[str, str]) -> bool:
        return compares(cond.op, evaluate(cond.left, value_of, binding),
                        evaluate(cond.right, value_of, binding))

    if not names:
        return TRUE if holds({}) else FALSE
    base = "-".join([COMPARISON_NAMES[cond.op],
                     *(t.name for t in function_terms(cond.left) + function_terms(cond.right))])
    return statics.predicate(base, names, scope,
                             (b for b in statics.bindings(names, scope) if holds(b)))
