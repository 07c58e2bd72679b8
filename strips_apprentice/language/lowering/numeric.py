"""The numeric rewrites of one domain and problem, in one walk over conditions and effects.

Comparisons go to :func:`~.statics.static_comparison` (static functions only) or to
:class:`~.fluents.FluentRewrite` (fluents read); numeric effects to
:class:`~.fluents.FluentRewrite` (on a fluent) or to :class:`~.metric.RewardAmounts` (on
(reward), (total-cost) or the metric). The result has no functions and no initial values left.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from strips_apprentice.errors import ModelError
from strips_apprentice.language.lowering.fluents import (
    FluentEncoding,
    FluentRewrite,
    encode_fluents,
    fluent_values,
)
from strips_apprentice.language.lowering.metric import Metric, RewardAmounts
from strips_apprentice.language.lowering.statics import (
    ActionGuards,
    Statics,
    static_comparison,
)
from strips_apprentice.language.source import Source
from strips_apprentice.model import (
    Action,
    And,
    AndEffect,
    Comparison,
    Condition,
    ConditionalEffect,
    Domain,
    Effect,
    Exists,
    Forall,
    FunctionTerm,
    Imply,
    Not,
    NumericEffect,
    Or,
    ProbabilisticEffect,
    Problem,
    RewardEffect,
    TypeRef,
    UniversalEffect,
)
from strips_apprentice.model.effects import walk_effect
from strips_apprentice.model.numeric import function_terms


def lower_numeric(domain: Domain, problem: Problem, domain_source: Source,
                  problem_source: Source, stacklevel: int) -> tuple[Domain, Problem]:
    """The domain and problem without numeric functions (see the package docstring);
    ``stacklevel`` as :func:`warnings.warn`'s, 1 being this function, for the warnings."""
    rewrite = _numeric_rewrite(domain, problem, domain_source)
    actions = tuple(rewrite.action(a) for a in domain.actions)
    goal = rewrite.condition(problem.goal, {}, problem_source)
    rewrite.rewards.warn(domain, stacklevel + 1)
    statics, encoding = rewrite.statics, rewrite.encoding
    types = encoding.types if encoding else ()
    objects = encoding.objects if encoding else ()
    return (replace(domain, actions=actions, functions=(), types=(*domain.types, *types),
                    predicates=(*domain.predicates, *statics.predicates)),
            replace(problem, goal=goal, init_values=(), objects=(*problem.objects, *objects),
                    init=(*problem.init, *statics.init)))


def _numeric_rewrite(domain: Domain, problem: Problem, source: Source) -> _NumericRewrite:
    """The fluents' values and encoding found (if any effect changes one), the rest set up."""
    metric = Metric.of(problem)
    accumulators = metric.accumulators
    effects = [e for a in domain.actions for e in walk_effect(a.effect)
               if isinstance(e, NumericEffect) and e.target.name not in accumulators]
    fluents = {e.target.name for e in effects}
    value_of = {t: v for t, v in problem.init_values
                if t.name not in (*accumulators, *fluents)}
    statics = Statics.of(domain, problem)
    rewrite = None
    if fluents:
        init = [(t, v) for t, v in problem.init_values if t.name in fluents]
        values = fluent_values(effects, init, value_of, domain.actions, source)
        rewrite = FluentRewrite(encode_fluents(domain, values, init, statics), statics,
                                value_of)
    return _NumericRewrite(statics, RewardAmounts(metric, statics, value_of, source), rewrite,
                           source)


@dataclass
class _NumericRewrite:
    """Where each comparison and numeric effect goes; ``fluents`` is ``None`` when no effect
    changes a function other than the accumulators."""

    statics: Statics
    rewards: RewardAmounts
    fluents: FluentRewrite | None
    source: Source

    @property
    def encoding(self) -> FluentEncoding | None:
        return self.fluents.encoding if self.fluents else None

    def fluent_terms(self, cond: Comparison | NumericEffect) -> list[FunctionTerm]:
        if self.fluents is None:
            return []
        if isinstance(cond, Comparison):
            return self.fluents.terms((cond.left, cond.right))
        return self.fluents.terms((cond.value,))

    def action(self, action: Action) -> Action:
        scope: dict[str, TypeRef] = {p.name: p.type for p in action.parameters}
        guards = ActionGuards(set(scope))
        effect = self.effect(action.effect, scope, action, guards)
        precondition = self.condition(action.precondition, scope, self.source)
        if guards.conditions:
            precondition = And((precondition, *guards.conditions), action.precondition.span)
        return replace(action, precondition=precondition, effect=effect)

    def comparison(self, cond: Comparison, scope: dict[str, TypeRef], source: Source
                   ) -> Condition:
        """``cond`` rewritten (``source``: the file it is in, the domain's or the problem's)."""
        read = [t for t in function_terms(cond.left) + function_terms(cond.right)
                if t.name in self.rewards.metric.accumulators]
        if read:
            raise ModelError(f"a condition reads {read[0]}, which the metric accumulates: not "
                             "supported", source.location(read[0].span))
        if self.fluents is not None and self.fluent_terms(cond):
            return self.fluents.comparison(cond, scope)
        return static_comparison(self.statics, cond, scope, self.rewards.value_of)

    def numeric(self, effect: NumericEffect, scope: dict[str, TypeRef], action: Action,
                guards: ActionGuards) -> Effect:
        if self.fluents is not None and effect.target.name in self.fluents.encoding.values:
            return self.fluents.effect(effect, scope, guards)
        if read := self.fluent_terms(effect):
            raise ModelError(f"this {effect.target.name} reads the numeric fluent {read[0]}: "
                             "only static functions are supported in a reward or a cost",
                             self.source.location(effect.span))
        return self.rewards.effect(effect, scope, action, guards)

    def condition(self, cond: Condition, scope: dict[str, TypeRef], source: Source
                  ) -> Condition:
        return map_comparisons(cond, scope, lambda c, inner: self.comparison(c, inner, source))

    def effect(self, effect: Effect, scope: dict[str, TypeRef], action: Action,
               guards: ActionGuards) -> Effect:
        """``effect`` with every numeric effect and every ``when`` condition rewritten."""
        if isinstance(effect, NumericEffect):
            return self.numeric(effect, scope, action, guards)
        if isinstance(effect, AndEffect):
            return AndEffect(tuple(self.effect(p, scope, action, guards) for p in effect.parts),
                             effect.span)
        if isinstance(effect, ProbabilisticEffect):
            return ProbabilisticEffect(
                tuple((p, self.effect(b, scope, action, guards)) for p, b in effect.branches),
                effect.span)
        if isinstance(effect, ConditionalEffect):
            return ConditionalEffect(self.condition(effect.condition, scope, self.source),
                                     self.effect(effect.effect, scope, action, guards),
                                     effect.span)
        if isinstance(effect, UniversalEffect):
            inner = {**scope, **dict(effect.parameters)}
            return UniversalEffect(effect.parameters,
                                   self.effect(effect.effect, inner, action, guards), effect.span)
        if isinstance(effect, RewardEffect):
            self.rewards.has_reward = True
        return effect


def map_comparisons(cond: Condition, scope: dict[str, TypeRef],
                    rewrite: Callable[[Comparison, dict[str, TypeRef]], Condition]) -> Condition:
    """``cond`` with every comparison rewritten (``scope``: the types of its free variables)."""
    if isinstance(cond, Comparison):
        return rewrite(cond, scope)
    if isinstance(cond, Not):
        return Not(map_comparisons(cond.body, scope, rewrite), cond.span)
    if isinstance(cond, And | Or):
        return type(cond)(tuple(map_comparisons(p, scope, rewrite) for p in cond.parts),
                          cond.span)
    if isinstance(cond, Imply):
        return Imply(map_comparisons(cond.antecedent, scope, rewrite),
                     map_comparisons(cond.consequent, scope, rewrite), cond.span)
    if isinstance(cond, Exists | Forall):
        inner = {**scope, **dict(cond.parameters)}
        return type(cond)(cond.parameters, map_comparisons(cond.body, inner, rewrite),
                          cond.span)
    return cond
