"""Numeric fluents that effects change (``increase``, ``decrease``, ``assign``, ``scale-up``,
``scale-down``), rewritten as predicates over value objects.

The values each can take are found first (:func:`fluent_values`, a fixpoint from :init, a
superset of the reachable ones); each becomes an object of a new type, the fluent a predicate
``(f-value args v)`` true for its current value (:func:`encode_fluents`), so that a state carries
the fluents' values. An effect becomes a universal conditional effect over the values, guarded by
a static relation between old values, the amount's static functions and the new value; a
comparison, an existential over the values it reads (:class:`FluentRewrite`). A fluent with more
than :data:`MAX_FLUENT_VALUES` values (an unbounded counter) is refused, naming it. An action
whose effect reads an undefined fluent term (one without a value) is not applicable (PDDL 2.1);
inside a ``forall`` over other variables such an effect changes nothing.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from fractions import Fraction

from strips_apprentice.errors import ModelError
from strips_apprentice.language.lowering.statics import (
    COMPARISON_NAMES,
    ActionGuards,
    Statics,
    compares,
    with_values,
)
from strips_apprentice.language.source import Source
from strips_apprentice.model import (
    OBJECT_TYPE,
    Action,
    And,
    AndEffect,
    Atom,
    AtomEffect,
    Comparison,
    Condition,
    ConditionalEffect,
    Domain,
    Effect,
    Exists,
    Expression,
    FunctionTerm,
    Number,
    NumericEffect,
    Operation,
    PredicateSignature,
    TypedName,
    TypeRef,
    UniversalEffect,
    conjuncts,
    is_variable,
)
from strips_apprentice.model.effects import walk_effect
from strips_apprentice.model.numeric import evaluate, function_terms

ASSIGN: dict[str, Callable[[Fraction, Fraction], Fraction | None]] = {
    "increase": lambda v, a: v + a, "decrease": lambda v, a: v - a, "assign": lambda v, a: a,
    "scale-up": lambda v, a: v * a, "scale-down": lambda v, a: v / a if a else None}
MAX_FLUENT_VALUES = 256
"""Values one numeric fluent function may take (over all its terms) before it is refused."""

Values = dict[str, set[Fraction]]
"""The values found so far for each fluent function (by name)."""


# ---------------------------------------------------------------------- the values
@dataclass(frozen=True)
class _Fixpoint:
    """What the search for the fluents' values reads: the static functions' values, the actions
    (for the comparisons that bound an effect's target) and the file, for errors."""

    value_of: dict[FunctionTerm, Fraction]
    actions: tuple[Action, ...]
    source: Source

    def possible(self, expression: Expression, values: Values,
                 effect: NumericEffect) -> set[Fraction]:
        """Every value ``expression`` may take (fluents at any of their values so far)."""
        if isinstance(expression, Number):
            return {expression.value}
        if isinstance(expression, FunctionTerm):
            if expression.name in values:
                return set(values[expression.name])
            return {v for t, v in self.value_of.items() if t.name == expression.name}
        parts = [self.possible(o, values, effect) for o in expression.operands]
        out: set[Fraction] = set()
        for combination in itertools.product(*parts):
            value = evaluate(Operation(expression.op, tuple(map(Number, combination))), {}, {})
            if value is not None:
                out.add(value)
            if len(out) > MAX_FLUENT_VALUES:
                raise ModelError(f"an amount of this effect can take more than "
                                 f"{MAX_FLUENT_VALUES} values",
                                 self.source.location(effect.span))
        return out

    def bounds(self, effect: NumericEffect) -> list[Comparison]:
        """The action's top-level comparisons that read the effect's target."""
        action = next(a for a in self.actions
                      if any(e is effect for e in walk_effect(a.effect)))
        return [part for part in conjuncts(action.precondition) if isinstance(part, Comparison)
                and effect.target in function_terms(part.left) + function_terms(part.right)]

    def allows(self, comparison: Comparison, target: FunctionTerm, value: Fraction,
               values: Values, effect: NumericEffect) -> bool:
        """Whether ``comparison`` holds with ``target`` at ``value`` for some values of the
        other function terms it reads."""
        others = [t for t in dict.fromkeys(function_terms(comparison.left)
                                           + function_terms(comparison.right)) if t != target]
        for combination in itertools.product(*(self.possible(t, values, effect)
                                               for t in others)):
            at = {target: value, **dict(zip(others, combination, strict=True))}
            if compares(comparison.op, evaluate(with_values(comparison.left, at), {}, {}),
                        evaluate(with_values(comparison.right, at), {}, {})):
                return True
        return False


def fluent_values(effects: list[NumericEffect], init: list[tuple[FunctionTerm, Fraction]],
                  value_of: dict[FunctionTerm, Fraction], actions: tuple[Action, ...],
                  source: Source) -> Values:
    """The values each fluent function can take, as a fixpoint from its initial values under
    every effect on it (each applied to the values that the action's own comparisons of the
    target allow for some value of their other side): a finite superset of the reachable
    values, or an error naming the fluent."""
    search = _Fixpoint(value_of, actions, source)
    values: Values = {e.target.name: set() for e in effects}
    for term, value in init:
        values[term.name].add(value)
    bounds = {id(e): search.bounds(e) for e in effects}
    changed = True
    while changed:
        changed = False
        for effect in effects:
            found = values[effect.target.name]
            amounts = search.possible(effect.value, values, effect)
            allowed = [v for v in found if all(
                search.allows(c, effect.target, v, values, effect) for c in bounds[id(effect)])]
            new = {w for v in allowed for a in amounts
                   if (w := ASSIGN[effect.op](v, a)) is not None} - found
            if new:
                found |= new
                changed = True
            if len(found) > MAX_FLUENT_VALUES:
                raise ModelError(
                    f"the numeric fluent {effect.target} can take more than "
                    f"{MAX_FLUENT_VALUES} values (found ignoring the other preconditions; "
                    "an unbounded counter?): only fluents with finitely many values are "
                    "supported", source.location(effect.span))
    return values


# ---------------------------------------------------------------------- the encoding
@dataclass(frozen=True)
class FluentEncoding:
    """Each value an object of the new type :attr:`value_type`; each fluent ``f`` the predicate
    ``predicate[f]``, ``(f-value args v)``."""

    values: Values
    value_type: str
    value_name: dict[Fraction, str]
    predicate: dict[str, str]
    types: tuple[TypedName, ...]
    objects: tuple[TypedName, ...]

    def holds_value(self, term: FunctionTerm, value: str) -> Atom:
        return Atom(self.predicate[term.name], (*term.args, value), term.span)


def _number_name(value: Fraction) -> str:
    """An object name for a value: n3, n-2, n1_2 (for 1/2)."""
    text = str(value).replace("/", "_")
    return f"n{text}"


def encode_fluents(domain: Domain, values: Values, init: list[tuple[FunctionTerm, Fraction]],
                   statics: Statics) -> FluentEncoding:
    """The value objects and the fluent predicates (added to ``statics``' predicates, with the
    initial values in its :init)."""
    value_type = "numeric-value"
    while value_type in statics.parents:
        value_type += "-"
    taken = set(statics.objects)
    value_name: dict[Fraction, str] = {}
    for value in sorted(set().union(*values.values())):
        name = _number_name(value)
        while name in taken:
            name += "-"
        taken.add(name)
        value_name[value] = name
    signatures = {f.name: f for f in domain.functions}
    predicate = {}
    for f in sorted(values):
        predicate[f] = statics.fresh(f"{f}-value")
        params = signatures[f].parameters if f in signatures else ()
        statics.predicates.append(PredicateSignature(
            predicate[f], (*params, TypedName("?value", value_type))))
    encoding = FluentEncoding(values, value_type, value_name, predicate,
                              (TypedName(value_type, OBJECT_TYPE),),
                              tuple(TypedName(n, value_type) for n in value_name.values()))
    statics.init.extend(encoding.holds_value(t, value_name[v]) for t, v in init)
    return encoding


# ---------------------------------------------------------------------- the rewrite
@dataclass
class FluentRewrite:
    """Comparisons and effects on the fluents, over :attr:`encoding`'s predicates."""

    encoding: FluentEncoding
    statics: Statics
    value_of: dict[FunctionTerm, Fraction]
    counter: Iterator[int] = field(default_factory=lambda: itertools.count(1))

    def terms(self, expressions: Iterable[Expression]) -> list[FunctionTerm]:
        """The fluent terms ``expressions`` read, in order of appearance."""
        return list(dict.fromkeys(t for e in expressions for t in function_terms(e)
                                  if t.name in self.encoding.values))

    def comparison(self, cond: Comparison, scope: dict[str, TypeRef]) -> Condition:
        """``cond`` as: for some values of the fluent terms it reads, they hold those values
        and the relation of ``cond`` holds between them."""
        terms = self.terms((cond.left, cond.right))

        def test(at: dict[FunctionTerm, Fraction], _: dict[str, Fraction],
                 binding: dict[str, str]) -> bool:  # a Test
            return compares(cond.op, evaluate(with_values(cond.left, at), self.value_of, binding),
                            evaluate(with_values(cond.right, at), self.value_of, binding))

        base = "-".join([COMPARISON_NAMES[cond.op], *(t.name for t in terms)])
        value_vars, relation = _value_relation(self, base, terms, [], (cond.left, cond.right),
                                               scope, test)
        value_type = self.encoding.value_type
        return Exists(tuple((v, value_type) for v in value_vars), And((
            *(self.encoding.holds_value(t, v) for t, v in zip(terms, value_vars, strict=True)),
            relation)), cond.span)

    def effect(self, effect: NumericEffect, scope: dict[str, TypeRef],
               guards: ActionGuards) -> Effect:
        """``(op (f args) e)``: for the values v of the target and of the fluents e reads, and
        the result w, delete ``(f-value args v)`` and add ``(f-value args w)``."""
        target = effect.target
        terms = [target, *(t for t in self.terms((effect.value,)) if t != target)]

        def test(at: dict[FunctionTerm, Fraction], result: dict[str, Fraction],
                 binding: dict[str, str]) -> bool:
            amount = evaluate(with_values(effect.value, at), self.value_of, binding)
            if amount is None:
                return False
            return ASSIGN[effect.op](at[target], amount) == result[target.name]

        value_vars, relation = _value_relation(self, f"{effect.op}-{target.name}", terms,
                                               [target.name], (effect.value,), scope, test)
        before, after = value_vars[0], value_vars[-1]
        holds_value = self.encoding.holds_value
        reads = [holds_value(t, v) for t, v in zip(terms, value_vars, strict=False)]
        self.guard_defined(terms, guards)
        change = AndEffect((AtomEffect(holds_value(target, before), False, effect.span),
                            AtomEffect(holds_value(target, after), True, effect.span)),
                           effect.span)
        value_type = self.encoding.value_type
        return UniversalEffect(tuple((v, value_type) for v in value_vars),
                               ConditionalEffect(And((*reads, relation)), change, effect.span),
                               effect.span)

    def guard_defined(self, terms: list[FunctionTerm], guards: ActionGuards) -> None:
        """PDDL 2.1: an effect that reads an undefined value is not applicable (for the terms
        over the action's parameters only: under a ``forall`` it changes nothing)."""
        for t in terms:
            if set(filter(is_variable, t.args)) <= guards.parameters:
                probe = f"?value--{next(self.counter)}"
                guards.conditions.append(Exists(((probe, self.encoding.value_type),),
                                                self.encoding.holds_value(t, probe), t.span))


Test = Callable[[dict[FunctionTerm, Fraction], dict[str, Fraction], dict[str, str]], bool]
"""Whether a relation holds at (the values of its fluent terms, its extra values, a binding)."""


def _value_relation(rewrite: FluentRewrite, base: str, terms: list[FunctionTerm],
                    extra: list[str], expressions: Iterable[Expression],
                    scope: dict[str, TypeRef], test: Test) -> tuple[list[str], Atom]:
    """A static relation over the variables of the static functions in ``expressions``
    and one value variable per fluent term of ``terms`` (and per name of ``extra``), true
    where ``test(values of the terms, values of the extra, binding)`` holds."""
    encoding = rewrite.encoding
    values = encoding.values
    static_vars = list(dict.fromkeys(
        a for e in expressions for t in function_terms(e) if t.name not in values
        for a in t.args if is_variable(a)))
    value_vars = [f"?value--{next(rewrite.counter)}" for _ in [*terms, *extra]]
    inner = {**scope, **dict.fromkeys(value_vars, encoding.value_type)}
    domains = [sorted(values[t.name]) for t in terms] + [sorted(values[n]) for n in extra]

    def holds() -> Iterable[dict[str, str]]:
        for binding in rewrite.statics.bindings(static_vars, scope):
            for combination in itertools.product(*domains):
                at = dict(zip(terms, combination[:len(terms)], strict=True))
                more = dict(zip(extra, combination[len(terms):], strict=True))
                if test(at, more, binding):
                    yield {**binding, **{v: encoding.value_name[c] for v, c in
                                         zip(value_vars, combination, strict=True)}}

    atom = rewrite.statics.predicate(base, [*static_vars, *value_vars], inner, holds())
    return value_vars, atom
