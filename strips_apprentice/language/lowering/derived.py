"""Derived predicates (PDDL 2.2 axioms), rewritten away where they are definitions.

A non-recursive axiom is its definition, so every use of a derived atom is replaced by the
disjunction of its axioms' conditions (bound variables renamed apart). Recursive ones (a
predicate that depends on itself, through others or not) stay axioms, their bodies with the
non-recursive ones replaced: the grounder evaluates them in every state, stratum by stratum, as
the least fixpoint of each stratum (a stratum is a set of predicates that depend on each other).
Negation may apply only to a lower stratum: a program where a predicate depends negatively on
its own stratum is not stratifiable and is refused with the location of the axiom and the cycle.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable
from dataclasses import replace

from strips_apprentice.errors import ModelError
from strips_apprentice.language.source import Source
from strips_apprentice.model import (
    And,
    AndEffect,
    Atom,
    Comparison,
    Condition,
    ConditionalEffect,
    DerivedPredicate,
    Domain,
    Effect,
    Equals,
    Exists,
    Expression,
    Forall,
    FunctionTerm,
    Imply,
    Not,
    OneOfEffect,
    Operation,
    Or,
    ProbabilisticEffect,
    UniversalEffect,
)
from strips_apprentice.model.conditions import walk
from strips_apprentice.model.structure import derived_strata


def _rename_condition(cond: Condition, names: dict[str, str],
                      fresh: Callable[[str], str]) -> Condition:
    """``cond`` with its free variables renamed by ``names`` and its bound ones made fresh."""
    def term(t: str) -> str:
        return names.get(t, t)

    def expression(e: Expression) -> Expression:
        if isinstance(e, FunctionTerm):
            return FunctionTerm(e.name, tuple(map(term, e.args)), e.span)
        if isinstance(e, Operation):
            return Operation(e.op, tuple(map(expression, e.operands)), e.span)
        return e

    if isinstance(cond, Atom):
        return Atom(cond.predicate, tuple(map(term, cond.args)), cond.span)
    if isinstance(cond, Equals):
        return Equals(term(cond.left), term(cond.right), cond.span)
    if isinstance(cond, Comparison):
        return Comparison(cond.op, expression(cond.left), expression(cond.right), cond.span)
    if isinstance(cond, Not):
        return Not(_rename_condition(cond.body, names, fresh), cond.span)
    if isinstance(cond, And | Or):
        return type(cond)(tuple(_rename_condition(p, names, fresh) for p in cond.parts),
                          cond.span)
    if isinstance(cond, Imply):
        return Imply(_rename_condition(cond.antecedent, names, fresh),
                     _rename_condition(cond.consequent, names, fresh), cond.span)
    inner = dict(names)
    params = []
    for name, type_ in cond.parameters:
        inner[name] = fresh(name)
        params.append((inner[name], type_))
    return type(cond)(tuple(params), _rename_condition(cond.body, inner, fresh), cond.span)


def _map_conditions(effect: Effect, f: Callable[[Condition], Condition]) -> Effect:
    """``effect`` with ``f`` applied to the condition of every ``when``."""
    if isinstance(effect, AndEffect):
        return AndEffect(tuple(_map_conditions(p, f) for p in effect.parts), effect.span)
    if isinstance(effect, ProbabilisticEffect):
        return ProbabilisticEffect(tuple((p, _map_conditions(b, f)) for p, b in effect.branches),
                                   effect.span)
    if isinstance(effect, OneOfEffect):
        return OneOfEffect(tuple(_map_conditions(b, f) for b in effect.branches), effect.span)
    if isinstance(effect, ConditionalEffect):
        return ConditionalEffect(f(effect.condition), _map_conditions(effect.effect, f),
                                 effect.span)
    if isinstance(effect, UniversalEffect):
        return UniversalEffect(effect.parameters, _map_conditions(effect.effect, f), effect.span)
    return effect


def _map_actions(domain: Domain, condition: Callable[[Condition], Condition]) -> Domain:
    return replace(domain, actions=tuple(
        replace(a, precondition=condition(a.precondition),
                effect=_map_conditions(a.effect, condition)) for a in domain.actions))


def expand_derived(domain: Domain, source: Source
                    ) -> tuple[Domain, Callable[[Condition], Condition]]:
    """The domain without axioms, and the function that replaces derived atoms in a condition
    (for the goal)."""
    if not domain.derived:
        return domain, lambda cond: cond
    axioms: dict[str, list[DerivedPredicate]] = {}
    for axiom in domain.derived:
        axioms.setdefault(axiom.name, []).append(axiom)
    counter = itertools.count(1)

    def fresh(name: str) -> str:
        return f"{name}--{next(counter)}"

    definitions: dict[str, list[DerivedPredicate]] = {}

    def substitute(cond: Condition) -> Condition:
        if isinstance(cond, Atom) and cond.predicate in definitions:
            cases = [
                _rename_condition(a.condition,
                                  {p.name: arg for p, arg in zip(a.parameters, cond.args,
                                                                 strict=True)}, fresh)
                for a in definitions[cond.predicate]]
            return cases[0] if len(cases) == 1 else Or(tuple(cases), cond.span)
        if isinstance(cond, Not):
            return Not(substitute(cond.body), cond.span)
        if isinstance(cond, And | Or):
            return type(cond)(tuple(map(substitute, cond.parts)), cond.span)
        if isinstance(cond, Imply):
            return Imply(substitute(cond.antecedent), substitute(cond.consequent), cond.span)
        if isinstance(cond, Exists | Forall):
            return type(cond)(cond.parameters, substitute(cond.body), cond.span)
        return cond

    recursive: list[DerivedPredicate] = []
    for names in _axiom_strata(axioms, source):
        if len(names) == 1 and not _depends_on(axioms[names[0]], set(names)):
            definitions[names[0]] = [replace(a, condition=substitute(a.condition))
                                     for a in axioms[names[0]]]
        else:
            recursive.extend(replace(a, condition=substitute(a.condition))
                             for name in names for a in axioms[name])
    inlined = set(definitions)
    lowered = _map_actions(domain, substitute)
    return replace(lowered, derived=tuple(recursive), predicates=tuple(
        p for p in domain.predicates if p.name not in inlined)), substitute


def _depends_on(axioms: list[DerivedPredicate], names: set[str]) -> bool:
    return any(used in names for a in axioms for used in _uses(a.condition))


def _uses(cond: Condition) -> Iterable[str]:
    return (c.predicate for c in walk(cond) if isinstance(c, Atom))


def _polarities(cond: Condition, positive: bool = True) -> Iterable[tuple[str, bool]]:
    """(predicate, whether it occurs positively) for every atom of ``cond``."""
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


def _axiom_strata(axioms: dict[str, list[DerivedPredicate]], source: Source
                  ) -> list[list[str]]:
    """The derived predicates in strata (:func:`derived_strata`); a predicate used under
    negation within its own stratum is refused."""
    strata = derived_strata([a for group in axioms.values() for a in group])
    uses = {name: sorted({u for a in group for u in _uses(a.condition) if u in axioms})
            for name, group in axioms.items()}
    for stratum in strata:
        members = set(stratum)
        for name in stratum:
            for axiom in axioms[name]:
                for used, positive in _polarities(axiom.condition):
                    if used in members and not positive:
                        cycle = " -> ".join(_path(uses, name, used, members) + [name])
                        raise ModelError(
                            f"derived predicates not stratifiable: '{name}' depends on the "
                            f"negation of '{used}', which depends on '{name}' ({cycle}); "
                            "negation may only apply to a lower stratum", source.location(
                                axiom.span))
    return strata


def _path(uses: dict[str, list[str]], start: str, via: str, members: set[str]) -> list[str]:
    """``start``, then a shortest chain of uses from ``via`` back to ``start`` (in one
    stratum)."""
    previous: dict[str, str] = {}
    queue = [via]
    seen = {via}
    while queue:
        name = queue.pop(0)
        if name == start:
            break
        for used in uses[name]:
            if used in members and used not in seen:
                seen.add(used)
                previous[used] = name
                queue.append(used)
    chain = [start]
    while chain[-1] != via:
        chain.append(previous[chain[-1]])
    return [start, *reversed(chain[1:])] if len(chain) > 1 else [start]
