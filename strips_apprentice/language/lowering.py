"""Lowering: the constructs the planner reads through others, each rewritten exactly.

A checked domain and problem go in; out come a domain and problem made only of what the grounder
knows (atoms, ``and``/``or``/``not``/quantifiers, ``probabilistic``, ``when``, ``forall`` and reward
effects). The rules, stated once (the README's semantics section repeats them):

- **derived predicates** (PDDL 2.2 axioms): a non-recursive axiom is its definition, so every use
  of a derived atom is replaced by the disjunction of its axioms' conditions (bound variables
  renamed apart). Stratified programs without recursion are exactly these; a recursive axiom (a
  predicate that depends on itself) is refused with its location.
- **oneof** (FOND, ``:non-deterministic``): planned as if each branch had probability ``1/n``, with
  a warning once per file. The choice is the environment's in the standard; a strong-cyclic or
  worst-case planner over the same ground model is the alternative FOND users expect, not built.
- **rewards and action costs**: ``(increase (reward) e)`` adds ``e`` to the transition's reward,
  ``(decrease (reward) e)`` subtracts it; ``(increase (total-cost) e)`` subtracts ``e`` when the
  problem says ``(:metric minimize (total-cost))`` (costs are negative rewards, PDDL 3.1) and is
  ignored, with a warning, otherwise (the standard judges a plan by its metric only). A file with
  both costs and reward effects under ``minimize (total-cost)``: the reward of a transition is its
  reward increases minus its cost increases (a warning says so).
- **numeric functions** whose values no effect changes (set by ``(= (f a) 2)`` in ``:init``):
  an amount ``e`` reading them becomes one conditional reward effect per value it takes, guarded by
  a new static predicate that holds for the bindings giving that value; a comparison such as
  ``(<= (f ?x) 3)`` becomes a new static predicate holding for the bindings where it is true
  (an undefined side makes it false, as in PDDL 2.1). Numeric fluents that effects change are
  refused with the location of the change.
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
    REWARD_FLUENT,
    TRUE,
    Action,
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
    is_subtype,
    is_variable,
)
from strips_apprentice.model.conditions import walk
from strips_apprentice.model.effects import walk_effect
from strips_apprentice.model.numeric import evaluate, function_terms

FALSE: Condition = Or(())

_COMPARE: dict[str, Callable[[Fraction, Fraction], bool]] = {
    "<": lambda a, b: a < b, "<=": lambda a, b: a <= b, "=": lambda a, b: a == b,
    ">=": lambda a, b: a >= b, ">": lambda a, b: a > b}
_COMPARISON_NAMES = {"<": "lt", "<=": "le", "=": "eq", ">=": "ge", ">": "gt"}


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

    for name in _axiom_order(axioms, source):
        definitions[name] = [replace(a, condition=substitute(a.condition)) for a in axioms[name]]
    derived = set(axioms)
    lowered = _map_actions(domain, substitute)
    return replace(lowered, derived=(), predicates=tuple(
        p for p in domain.predicates if p.name not in derived)), substitute


def _uses(cond: Condition) -> Iterable[str]:
    return (c.predicate for c in walk(cond) if isinstance(c, Atom))


def _axiom_order(axioms: dict[str, list[DerivedPredicate]], source: Source) -> list[str]:
    """The derived predicates, each after those its axioms use; a cycle is refused."""
    order: list[str] = []
    state: dict[str, int] = {}  # 1: being visited, 2: done

    def visit(name: str, path: list[str]) -> None:
        if state.get(name) == 2:
            return
        if state.get(name) == 1:
            cycle = " -> ".join([*path[path.index(name):], name])
            raise ModelError(f"derived predicate '{name}' is recursive ({cycle}): only "
                             "non-recursive axioms are supported", source.location(
                                 axioms[name][0].span))
        state[name] = 1
        for axiom in axioms[name]:
            for used in _uses(axiom.condition):
                if used in axioms:
                    visit(used, [*path, name])
        state[name] = 2
        order.append(name)

    for name in axioms:
        visit(name, [])
    return order


# ---------------------------------------------------------------------- numeric fluents
def _refuse_numeric_fluents(domain: Domain, source: Source) -> None:
    """Only (reward) and (total-cost) may change, and only by increase or decrease."""
    for action in domain.actions:
        for effect in walk_effect(action.effect):
            if not isinstance(effect, NumericEffect):
                continue
            target = effect.target
            if target.name not in (REWARD_FLUENT, COST_FLUENT):
                raise ModelError(
                    f"{effect.op} of the numeric fluent {target}: only numeric functions that "
                    "no effect changes (set in :init), (reward) and (total-cost) are supported",
                    source.location(effect.span))
            if effect.op not in ("increase", "decrease"):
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
        "probability 1/n (no strong-cyclic planner is built in)", source.location(first[0])),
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
        self.value_of = {t: v for t, v in self.problem.init_values
                         if t.name not in (REWARD_FLUENT, COST_FLUENT)}
        self.costs_count = self.problem.metric == ("minimize", COST_FLUENT)
        self.used = {p.name for p in self.domain.predicates}
        typed = list(self.domain.constants) + list(self.problem.objects)
        self.objects = list(dict.fromkeys(t.name for t in typed))
        self.type_of = {t.name: t.type for t in typed}
        self.parents = self.domain.type_parents()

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
                "total-cost is ignored: the problem has no (:metric minimize (total-cost)), and "
                "a plan is judged by its metric only (PDDL 3.1)",
                self.domain_source.location(self.ignored_cost[0])), stacklevel=3)
        elif self.has_cost and self.has_reward:
            warnings.warn(LanguageWarning(
                "the domain has both action costs and reward effects: the reward of a "
                "transition is its reward increases minus its total-cost increases",
                self.domain_source.location(self.domain.span)), stacklevel=3)
        domain = replace(self.domain, actions=actions, functions=(),
                         predicates=(*self.domain.predicates, *self.new_predicates))
        problem = replace(self.problem, goal=goal, init_values=(),
                          init=(*self.problem.init, *self.new_init))
        return domain, problem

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
        sign = 1 if effect.op == "increase" else -1
        if target.name == COST_FLUENT:
            self.has_cost = True
            if not self.costs_count:
                self.ignored_cost.append(effect.span)
                return AndEffect((), effect.span)
            sign = -sign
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

