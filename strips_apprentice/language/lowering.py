"""Lowering: the constructs the planner reads through others, each rewritten exactly.

A checked domain and problem go in; out come a domain and problem made only of what the grounder
knows (atoms, ``and``/``or``/``not``/quantifiers, ``probabilistic``, ``when``, ``forall`` and reward
effects). The rules, stated once (the README's semantics section repeats them):

- **derived predicates** (PDDL 2.2 axioms): a non-recursive axiom is its definition, so every use
  of a derived atom is replaced by the disjunction of its axioms' conditions (bound variables
  renamed apart). Recursive ones (a predicate that depends on itself, through others or not) stay
  axioms, their bodies with the non-recursive ones replaced: the grounder evaluates them in every
  state, stratum by stratum, as the least fixpoint of each stratum (a stratum is a set of
  predicates that depend on each other). Negation may apply only to a lower stratum: a program
  where a predicate depends negatively on its own stratum is not stratifiable and is refused
  with the location of the axiom and the cycle.
- **oneof** (FOND, ``:non-deterministic``): planned as if each branch had probability ``1/n``, with
  a warning once per file. The choice is the environment's in the standard; a strong-cyclic or
  worst-case planner over the same ground model is the alternative FOND users expect, not built.
- **rewards and action costs**: ``(increase (reward) e)`` adds ``e`` to the transition's reward,
  ``(decrease (reward) e)`` subtracts it; ``(increase (total-cost) e)`` subtracts ``e`` when the
  problem says ``(:metric minimize (total-cost))`` (costs are negative rewards, PDDL 3.1) and is
  ignored, with a warning, otherwise (the standard judges a plan by its metric only). Any other
  0-ary function a metric names, ``(:metric minimize (fuel-used))``, is read the same way: its
  increases are negative rewards (positive under ``maximize``); no condition may read it. A file
  with both reward effects and such changes: the reward of a transition is its reward increases
  minus its cost increases (a warning says so).
- **numeric functions** whose values no effect changes (set by ``(= (f a) 2)`` in ``:init``):
  an amount ``e`` reading them becomes one conditional reward effect per value it takes, guarded by
  a new static predicate that holds for the bindings giving that value; a comparison such as
  ``(<= (f ?x) 3)`` becomes a new static predicate holding for the bindings where it is true
  (an undefined side makes it false, as in PDDL 2.1).
- **numeric fluents** that effects change (``increase``, ``decrease``, ``assign``,
  ``scale-up``, ``scale-down``): the values each can take are found first (a fixpoint from
  :init, a superset of the reachable ones); each becomes an object of a new type, the fluent a
  predicate ``(f-value args v)`` true for its current value, so that a state carries the
  fluents' values. An effect becomes a universal conditional effect over the values, guarded by
  a static relation between old values, the amount's static functions and the new value; a
  comparison, an existential over the values it reads. A fluent with more than
  :data:`MAX_FLUENT_VALUES` values (an unbounded counter) is refused, naming it. An action whose
  effect reads an undefined fluent term (one without a value) is not applicable (PDDL 2.1); inside
  a ``forall`` over other variables such an effect changes nothing.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from fractions import Fraction

from strips_apprentice.errors import LanguageWarning, ModelError
from strips_apprentice.language.source import Source
from strips_apprentice.model import (
    COST_FLUENT,
    FALSE,
    OBJECT_TYPE,
    REWARD_FLUENT,
    TRUE,
    Action,
    And,
    AndEffect,
    Atom,
    AtomEffect,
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
    Number,
    NumericEffect,
    OneOfEffect,
    Operation,
    Or,
    PredicateSignature,
    ProbabilisticEffect,
    Problem,
    RewardEffect,
    Span,
    TypedName,
    TypeRef,
    UniversalEffect,
    conjuncts,
    is_subtype,
    is_variable,
)
from strips_apprentice.model.conditions import walk
from strips_apprentice.model.effects import walk_effect
from strips_apprentice.model.numeric import evaluate, function_terms
from strips_apprentice.model.structure import derived_strata

_COMPARE: dict[str, Callable[[Fraction, Fraction], bool]] = {
    "<": lambda a, b: a < b, "<=": lambda a, b: a <= b, "=": lambda a, b: a == b,
    ">=": lambda a, b: a >= b, ">": lambda a, b: a > b}
_COMPARISON_NAMES = {"<": "lt", "<=": "le", "=": "eq", ">=": "ge", ">": "gt"}
_ASSIGN: dict[str, Callable[[Fraction, Fraction], Fraction | None]] = {
    "increase": lambda v, a: v + a, "decrease": lambda v, a: v - a, "assign": lambda v, a: a,
    "scale-up": lambda v, a: v * a, "scale-down": lambda v, a: v / a if a else None}
MAX_FLUENT_VALUES = 256
"""Values one numeric fluent function may take (over all its terms) before it is refused."""


def _with_values(expression: Expression, values: dict[FunctionTerm, Fraction]) -> Expression:
    """``expression`` with the given (lifted) function terms replaced by numbers."""
    if isinstance(expression, FunctionTerm) and expression in values:
        return Number(values[expression])
    if isinstance(expression, Operation):
        return Operation(expression.op, tuple(_with_values(o, values)
                                              for o in expression.operands))
    return expression


def _number_name(value: Fraction) -> str:
    """An object name for a value: n3, n-2, n1_2 (for 1/2)."""
    text = str(value).replace("/", "_")
    return f"n{text}"


def lower(domain: Domain, problem: Problem | None, domain_source: Source,
          problem_source: Source | None = None) -> tuple[Domain, Problem | None]:
    """The domain and problem in the grounder's constructs (see the module docstring). Without a
    problem only the problem-independent rules apply (derived predicates and ``oneof``)."""
    _refuse_numeric_fluents(domain, domain_source)
    domain, substitute = _expand_derived(domain, domain_source)
    domain = _lower_oneof(domain, domain_source)
    if problem is None:
        return domain, None
    problem = replace(problem, goal=substitute(problem.goal))
    return _Numeric(domain, problem, domain_source, problem_source or domain_source).lower()


# ---------------------------------------------------------------------- variables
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


# ---------------------------------------------------------------------- derived predicates
def _expand_derived(domain: Domain, source: Source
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


# ---------------------------------------------------------------------- numeric fluents
def _refuse_numeric_fluents(domain: Domain, source: Source) -> None:
    """(reward) and (total-cost) change only by increase or decrease."""
    for action in domain.actions:
        for effect in walk_effect(action.effect):
            if not isinstance(effect, NumericEffect):
                continue
            target = effect.target
            if target.name in (REWARD_FLUENT, COST_FLUENT) and effect.op not in (
                    "increase", "decrease"):
                raise ModelError(f"({target.name}) can only be increased or decreased, not "
                                 f"{effect.op}d", source.location(effect.span))


# ---------------------------------------------------------------------- oneof
def _lower_oneof(domain: Domain, source: Source) -> Domain:
    first: list[Span | None] = []

    def effect(e: Effect) -> Effect:
        if isinstance(e, OneOfEffect):
            first.append(e.span)
            share = Fraction(1, len(e.branches))
            return ProbabilisticEffect(tuple((share, effect(b)) for b in e.branches), e.span)
        if isinstance(e, AndEffect):
            return AndEffect(tuple(map(effect, e.parts)), e.span)
        if isinstance(e, ProbabilisticEffect):
            return ProbabilisticEffect(tuple((p, effect(b)) for p, b in e.branches), e.span)
        if isinstance(e, ConditionalEffect | UniversalEffect):
            return replace(e, effect=effect(e.effect))
        return e

    actions = tuple(replace(a, effect=effect(a.effect)) for a in domain.actions)
    if not first:
        return domain
    warnings.warn(LanguageWarning(
        "oneof is non-deterministic (FOND): planned as if each of its n branches had "
        "probability 1/n (solve --planner strong-cyclic plans for any branch instead)",
        source.location(first[0])),
        stacklevel=3)
    return replace(domain, actions=actions)


# ---------------------------------------------------------------------- numbers
@dataclass
class _Numeric:
    domain: Domain
    problem: Problem
    domain_source: Source
    problem_source: Source
    new_predicates: list[PredicateSignature] = field(default_factory=list)
    new_init: list[Atom] = field(default_factory=list)
    ignored_cost: list[Span | None] = field(default_factory=list)
    has_cost: bool = False
    has_reward: bool = False

    def __post_init__(self) -> None:
        metric = self.problem.metric
        # the fluent the metric minimises (or maximises), other than (reward): its changes are
        # rewards of the opposite (the same) sign
        self.metric_fluent = metric[1] if metric and metric[1] != REWARD_FLUENT else None
        self.metric_sign = -1 if metric and metric[0] == "minimize" else 1
        accumulators = (REWARD_FLUENT, COST_FLUENT, self.metric_fluent)
        self.fluent_effects = [
            e for a in self.domain.actions for e in walk_effect(a.effect)
            if isinstance(e, NumericEffect) and e.target.name not in accumulators]
        self.fluents = {e.target.name for e in self.fluent_effects}
        self.value_of = {t: v for t, v in self.problem.init_values
                         if t.name not in (*accumulators, *self.fluents)}
        self.used = {p.name for p in self.domain.predicates}
        typed = list(self.domain.constants) + list(self.problem.objects)
        self.objects = list(dict.fromkeys(t.name for t in typed))
        self.type_of = {t.name: t.type for t in typed}
        self.parents = self.domain.type_parents()
        self.counter = itertools.count(1)
        self.new_types: list[TypedName] = []
        self.new_objects: list[TypedName] = []
        if self.fluents:
            self.finite_values()

    def fresh(self, base: str) -> str:
        name, k = base, 1
        while name in self.used:
            k += 1
            name = f"{base}-{k}"
        self.used.add(name)
        return name

    def objects_of(self, type_: TypeRef) -> list[str]:
        return [o for o in self.objects if is_subtype(self.parents, self.type_of[o], type_)]

    def lower(self) -> tuple[Domain, Problem]:
        actions = tuple(self.action(a) for a in self.domain.actions)
        goal = self.condition(self.problem.goal, {}, self.problem_source)
        if self.ignored_cost:
            warnings.warn(LanguageWarning(
                "total-cost is ignored: the problem's metric is not (minimize (total-cost)), and "
                "a plan is judged by its metric only (PDDL 3.1)",
                self.domain_source.location(self.ignored_cost[0])), stacklevel=3)
        elif self.has_cost and self.has_reward:
            warnings.warn(LanguageWarning(
                f"the domain has both reward effects and changes of the metric "
                f"({self.metric_fluent}): the reward of a transition is its reward increases "
                f"{'minus' if self.metric_sign < 0 else 'plus'} its ({self.metric_fluent}) "
                "increases",
                self.domain_source.location(self.domain.span)), stacklevel=3)
        domain = replace(self.domain, actions=actions, functions=(),
                         types=(*self.domain.types, *self.new_types),
                         predicates=(*self.domain.predicates, *self.new_predicates))
        problem = replace(self.problem, goal=goal, init_values=(),
                          objects=(*self.problem.objects, *self.new_objects),
                          init=(*self.problem.init, *self.new_init))
        return domain, problem

    # ------------------------------------------------------------------ numeric fluents
    def finite_values(self) -> None:
        """The values each fluent function can take, as a fixpoint from its initial values under
        every effect on it (each applied to the values that the action's own comparisons of the
        target allow for some value of their other side): a finite superset of the reachable
        values, or an error naming the fluent. Each value becomes an object of a new type, each
        fluent ``f`` a predicate ``(f-value args v)``."""
        values: dict[str, set[Fraction]] = {f: set() for f in self.fluents}
        self.fluent_init = [(t, v) for t, v in self.problem.init_values if t.name in self.fluents]
        for term, value in self.fluent_init:
            values[term.name].add(value)
        bounds = {id(e): self.bounds(e) for e in self.fluent_effects}
        changed = True
        while changed:
            changed = False
            for effect in self.fluent_effects:
                found = values[effect.target.name]
                amounts = self.possible(effect.value, values, effect)
                allowed = [v for v in found if all(
                    self.allows(c, effect.target, v, values, effect) for c in bounds[id(effect)])]
                new = {w for v in allowed for a in amounts
                       if (w := _ASSIGN[effect.op](v, a)) is not None} - found
                if new:
                    found |= new
                    changed = True
                if len(found) > MAX_FLUENT_VALUES:
                    raise ModelError(
                        f"the numeric fluent {effect.target} can take more than "
                        f"{MAX_FLUENT_VALUES} values (found ignoring the other preconditions; "
                        "an unbounded counter?): only fluents with finitely many values are "
                        "supported",
                        self.domain_source.location(effect.span))
        self.values = values
        self.value_type = self.fresh_type("numeric-value")
        self.new_types.append(TypedName(self.value_type, OBJECT_TYPE))
        taken = set(self.objects)
        self.value_name: dict[Fraction, str] = {}
        for value in sorted(set().union(*values.values())):
            name = _number_name(value)
            while name in taken:
                name += "-"
            taken.add(name)
            self.value_name[value] = name
            self.new_objects.append(TypedName(name, self.value_type))
        signatures = {f.name: f for f in self.domain.functions}
        self.fluent_predicate = {}
        for f in sorted(self.fluents):
            name = self.fresh(f"{f}-value")
            self.fluent_predicate[f] = name
            params = signatures[f].parameters if f in signatures else ()
            self.new_predicates.append(PredicateSignature(
                name, (*params, TypedName("?value", self.value_type))))
        self.new_init.extend(self.holds_value(t, self.value_name[v]) for t, v in self.fluent_init)

    def fresh_type(self, base: str) -> str:
        taken = set(self.parents)
        name = base
        while name in taken:
            name += "-"
        return name

    def holds_value(self, term: FunctionTerm, value: str) -> Atom:
        return Atom(self.fluent_predicate[term.name], (*term.args, value), term.span)

    def bounds(self, effect: NumericEffect) -> list[Comparison]:
        """The action's top-level comparisons that read the effect's target."""
        action = next(a for a in self.domain.actions
                      if any(e is effect for e in walk_effect(a.effect)))
        return [part for part in conjuncts(action.precondition) if isinstance(part, Comparison)
                and effect.target in function_terms(part.left) + function_terms(part.right)]

    def allows(self, comparison: Comparison, target: FunctionTerm, value: Fraction,
               values: dict[str, set[Fraction]], effect: NumericEffect) -> bool:
        """Whether ``comparison`` holds with ``target`` at ``value`` for some values of the
        other function terms it reads."""
        others = [t for t in dict.fromkeys(function_terms(comparison.left)
                                           + function_terms(comparison.right)) if t != target]
        for combination in itertools.product(*(self.possible(t, values, effect)
                                               for t in others)):
            at = {target: value, **dict(zip(others, combination, strict=True))}
            left = evaluate(_with_values(comparison.left, at), {}, {})
            right = evaluate(_with_values(comparison.right, at), {}, {})
            if left is not None and right is not None and _COMPARE[comparison.op](left, right):
                return True
        return False

    def possible(self, expression: Expression, values: dict[str, set[Fraction]],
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
                                 self.domain_source.location(effect.span))
        return out

    def fluent_terms(self, expressions: Iterable[Expression]) -> list[FunctionTerm]:
        return list(dict.fromkeys(t for e in expressions for t in function_terms(e)
                                  if t.name in self.fluents))

    def relation(self, base: str, terms: list[FunctionTerm], extra: list[str],
                 expressions: Iterable[Expression], scope: dict[str, TypeRef],
                 test: Callable[[dict[FunctionTerm, Fraction], dict[str, Fraction],
                                 dict[str, str]], bool]
                 ) -> tuple[list[str], Atom]:
        """A static relation over the variables of the static functions in ``expressions``
        and one value variable per fluent term of ``terms`` (and per name of ``extra``), true
        where ``test(values of the terms, values of the extra, binding)`` holds."""
        static_vars = list(dict.fromkeys(
            a for e in expressions for t in function_terms(e) if t.name not in self.fluents
            for a in t.args if is_variable(a)))
        value_vars = [f"?value--{next(self.counter)}" for _ in [*terms, *extra]]
        inner = {**scope, **dict.fromkeys(value_vars, self.value_type)}
        domains = [sorted(self.values[t.name]) for t in terms] + [
            sorted(self.values[name]) for name in extra]

        def holds() -> Iterable[dict[str, str]]:
            for binding in self.bindings(static_vars, scope):
                for combination in itertools.product(*domains):
                    at = dict(zip(terms, combination[:len(terms)], strict=True))
                    more = dict(zip(extra, combination[len(terms):], strict=True))
                    if test(at, more, binding):
                        yield {**binding, **{v: self.value_name[c] for v, c in
                                             zip(value_vars, combination, strict=True)}}

        atom = self.static_predicate(base, [*static_vars, *value_vars], inner, holds())
        return value_vars, atom

    def fluent_comparison(self, cond: Comparison, scope: dict[str, TypeRef]) -> Condition:
        terms = self.fluent_terms((cond.left, cond.right))

        def test(at: dict[FunctionTerm, Fraction], _: dict[str, Fraction],
                 binding: dict[str, str]) -> bool:
            left = evaluate(_with_values(cond.left, at), self.value_of, binding)
            right = evaluate(_with_values(cond.right, at), self.value_of, binding)
            return left is not None and right is not None and _COMPARE[cond.op](left, right)

        base = "-".join([_COMPARISON_NAMES[cond.op], *(t.name for t in terms)])
        value_vars, relation = self.relation(base, terms, [], (cond.left, cond.right), scope,
                                             test)
        return Exists(tuple((v, self.value_type) for v in value_vars), And((
            *(self.holds_value(t, v) for t, v in zip(terms, value_vars, strict=True)),
            relation)), cond.span)

    def fluent_effect(self, effect: NumericEffect, scope: dict[str, TypeRef]) -> Effect:
        """``(op (f args) e)``: for the values v of the target and of the fluents e reads, and
        the result w, delete ``(f-value args v)`` and add ``(f-value args w)``."""
        target = effect.target
        terms = [target, *(t for t in self.fluent_terms((effect.value,)) if t != target)]

        def test(at: dict[FunctionTerm, Fraction], result: dict[str, Fraction],
                 binding: dict[str, str]) -> bool:
            amount = evaluate(_with_values(effect.value, at), self.value_of, binding)
            if amount is None:
                return False
            return _ASSIGN[effect.op](at[target], amount) == result[target.name]

        value_vars, relation = self.relation(f"{effect.op}-{target.name}", terms,
                                             [target.name], (effect.value,), scope, test)
        before, after = value_vars[0], value_vars[-1]
        reads = [self.holds_value(t, v) for t, v in zip(terms, value_vars, strict=False)]
        for t in terms:  # PDDL 2.1: an effect that reads an undefined value is not applicable
            if set(filter(is_variable, t.args)) <= self.parameters:
                probe = f"?value--{next(self.counter)}"
                self.guards.append(Exists(((probe, self.value_type),),
                                          self.holds_value(t, probe), t.span))
        change = AndEffect((AtomEffect(self.holds_value(target, before), False, effect.span),
                            AtomEffect(self.holds_value(target, after), True, effect.span)),
                           effect.span)
        return UniversalEffect(tuple((v, self.value_type) for v in value_vars),
                               ConditionalEffect(And((*reads, relation)), change, effect.span),
                               effect.span)


    # ------------------------------------------------------------------ bindings
    def bindings(self, variables: list[str], scope: dict[str, TypeRef]
                 ) -> Iterable[dict[str, str]]:
        for values in itertools.product(*(self.objects_of(scope[v]) for v in variables)):
            yield dict(zip(variables, values, strict=True))

    def static_predicate(self, base: str, variables: list[str], scope: dict[str, TypeRef],
                         holds: Iterable[dict[str, str]]) -> Atom:
        """A new static predicate over ``variables``, true in :init for the ``holds`` bindings."""
        name = self.fresh(base)
        types = [scope[v] for v in variables]
        self.new_predicates.append(PredicateSignature(
            name, tuple(TypedName(f"?x{i}", t) for i, t in enumerate(types))))
        self.new_init.extend(Atom(name, tuple(b[v] for v in variables)) for b in holds)
        return Atom(name, tuple(variables))

    @staticmethod
    def variables(expressions: Iterable[Expression]) -> list[str]:
        return list(dict.fromkeys(a for e in expressions for t in function_terms(e)
                                  for a in t.args if is_variable(a)))

    # ------------------------------------------------------------------ conditions
    def condition(self, cond: Condition, scope: dict[str, TypeRef], source: Source
                  ) -> Condition:
        if isinstance(cond, Comparison):
            return self.comparison(cond, scope)
        if isinstance(cond, Not):
            return Not(self.condition(cond.body, scope, source), cond.span)
        if isinstance(cond, And | Or):
            return type(cond)(tuple(self.condition(p, scope, source) for p in cond.parts),
                              cond.span)
        if isinstance(cond, Imply):
            return Imply(self.condition(cond.antecedent, scope, source),
                         self.condition(cond.consequent, scope, source), cond.span)
        if isinstance(cond, Exists | Forall):
            inner = {**scope, **dict(cond.parameters)}
            return type(cond)(cond.parameters, self.condition(cond.body, inner, source),
                              cond.span)
        return cond

    def comparison(self, cond: Comparison, scope: dict[str, TypeRef]) -> Condition:
        read = [t for t in function_terms(cond.left) + function_terms(cond.right)
                if t.name in (REWARD_FLUENT, COST_FLUENT, self.metric_fluent)]
        if read:
            raise ModelError(f"a condition reads {read[0]}, which the metric accumulates: not "
                             "supported", self.domain_source.location(read[0].span))
        if self.fluent_terms((cond.left, cond.right)):
            return self.fluent_comparison(cond, scope)
        variables = self.variables((cond.left, cond.right))

        def holds(binding: dict[str, str]) -> bool:
            left = evaluate(cond.left, self.value_of, binding)
            right = evaluate(cond.right, self.value_of, binding)
            return left is not None and right is not None and _COMPARE[cond.op](left, right)

        if not variables:
            return TRUE if holds({}) else FALSE
        base = "-".join([_COMPARISON_NAMES[cond.op],
                         *(t.name for t in function_terms(cond.left) + function_terms(cond.right))])
        return self.static_predicate(base, variables, scope,
                                     (b for b in self.bindings(variables, scope) if holds(b)))

    # ------------------------------------------------------------------ effects
    def action(self, action: Action) -> Action:
        scope: dict[str, TypeRef] = {p.name: p.type for p in action.parameters}
        self.guards: list[Condition] = []
        self.parameters = set(scope)
        effect = self.effect(action.effect, scope, action)
        precondition = self.condition(action.precondition, scope, self.domain_source)
        if self.guards:
            precondition = And((precondition, *self.guards), action.precondition.span)
        return replace(action, precondition=precondition, effect=effect)

    def effect(self, effect: Effect, scope: dict[str, TypeRef], action: Action) -> Effect:
        if isinstance(effect, NumericEffect):
            return self.numeric(effect, scope, action)
        if isinstance(effect, AndEffect):
            return AndEffect(tuple(self.effect(p, scope, action) for p in effect.parts),
                             effect.span)
        if isinstance(effect, ProbabilisticEffect):
            return ProbabilisticEffect(
                tuple((p, self.effect(b, scope, action)) for p, b in effect.branches),
                effect.span)
        if isinstance(effect, ConditionalEffect):
            return ConditionalEffect(self.condition(effect.condition, scope, self.domain_source),
                                     self.effect(effect.effect, scope, action), effect.span)
        if isinstance(effect, UniversalEffect):
            inner = {**scope, **dict(effect.parameters)}
            return UniversalEffect(effect.parameters, self.effect(effect.effect, inner, action),
                                   effect.span)
        if isinstance(effect, RewardEffect):
            self.has_reward = True
        return effect

    def numeric(self, effect: NumericEffect, scope: dict[str, TypeRef], action: Action
                ) -> Effect:
        target = effect.target
        location = self.domain_source.location(effect.span)
        if target.name in self.fluents:
            return self.fluent_effect(effect, scope)
        if self.fluent_terms((effect.value,)):
            raise ModelError(f"this {target.name} reads the numeric fluent "
                             f"{self.fluent_terms((effect.value,))[0]}: only static functions "
                             "are supported in a reward or a cost", location)
        sign = 1 if effect.op == "increase" else -1
        if target.name == self.metric_fluent:
            if effect.op not in ("increase", "decrease"):
                raise ModelError(f"({target.name}), the metric, can only be increased or "
                                 f"decreased, not {effect.op}d", location)
            self.has_cost = True
            sign *= self.metric_sign
        elif target.name == COST_FLUENT:
            self.has_cost = True
            self.ignored_cost.append(effect.span)
            return AndEffect((), effect.span)
        else:
            self.has_reward = True
        variables = self.variables((effect.value,))
        undefined = f"{effect.value if isinstance(effect.value, FunctionTerm) else 'the amount'}"
        if not variables:
            value = evaluate(effect.value, self.value_of, {})
            if value is None:
                raise ModelError(f"{undefined} has no value in :init", location)
            return RewardEffect(sign * float(value), effect.span)
        by_value: dict[Fraction, list[dict[str, str]]] = {}
        defined: list[dict[str, str]] = []
        some_undefined = False
        for binding in self.bindings(variables, scope):
            value = evaluate(effect.value, self.value_of, binding)
            if value is None:
                some_undefined = True
                continue
            defined.append(binding)
            by_value.setdefault(value, []).append(binding)
        if some_undefined:
            if not set(variables) <= self.parameters:
                raise ModelError(f"{undefined} has no value in :init for some objects",
                                 location)
            # PDDL 2.1: an action whose effect reads an undefined value is not applicable
            self.guards.append(self.static_predicate(f"defined-{action.name}", variables,
                                                     scope, defined))
        base = f"{target.name}-{action.name}"
        return AndEffect(tuple(
            ConditionalEffect(self.static_predicate(base, variables, scope, holds),
                              RewardEffect(sign * float(value), effect.span), effect.span)
            for value, holds in by_value.items()), effect.span)

