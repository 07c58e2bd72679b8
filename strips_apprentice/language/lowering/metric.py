"""Rewards, action costs and metrics, rewritten as reward effects.

``(increase (reward) e)`` adds ``e`` to the transition's reward, ``(decrease (reward) e)``
subtracts it; ``(increase (total-cost) e)`` subtracts ``e`` when the problem says
``(:metric minimize (total-cost))`` (costs are negative rewards, PDDL 3.1) and is ignored, with a
warning, otherwise (the standard judges a plan by its metric only). Any other 0-ary function a
metric names, ``(:metric minimize (fuel-used))``, is read the same way: its increases are
negative rewards (positive under ``maximize``); no condition may read it. A file with both reward
effects and such changes: the reward of a transition is its reward increases minus its cost
increases (a warning says so).

An amount ``e`` reading functions whose values no effect changes (set by ``(= (f a) 2)`` in
``:init``) becomes one conditional reward effect per value it takes, guarded by a new static
predicate that holds for the bindings giving that value.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from fractions import Fraction

from strips_apprentice.errors import LanguageWarning, ModelError
from strips_apprentice.language.lowering.statics import ActionGuards, Statics, variables
from strips_apprentice.language.source import Source
from strips_apprentice.model import (
    COST_FLUENT,
    REWARD_FLUENT,
    Action,
    AndEffect,
    ConditionalEffect,
    Domain,
    Effect,
    FunctionTerm,
    NumericEffect,
    Problem,
    RewardEffect,
    Span,
    TypeRef,
)
from strips_apprentice.model.effects import walk_effect
from strips_apprentice.model.numeric import evaluate


def refuse_accumulator_changes(domain: Domain, source: Source) -> None:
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


@dataclass(frozen=True)
class Metric:
    """The fluent the problem's metric minimises (or maximises), other than (reward), whose
    changes are rewards of the opposite (the same) sign: ``sign`` -1 (1)."""

    fluent: str | None
    sign: int

    @classmethod
    def of(cls, problem: Problem) -> Metric:
        metric = problem.metric
        return cls(metric[1] if metric and metric[1] != REWARD_FLUENT else None,
                   -1 if metric and metric[0] == "minimize" else 1)

    @property
    def accumulators(self) -> tuple[str | None, ...]:
        """The fluents that only add up rewards: no condition may read them."""
        return (REWARD_FLUENT, COST_FLUENT, self.fluent)


@dataclass
class RewardAmounts:
    """Numeric effects on the accumulators as reward effects, and what the warnings need."""

    metric: Metric
    statics: Statics
    value_of: dict[FunctionTerm, Fraction]
    source: Source
    ignored_cost: list[Span | None] = field(default_factory=list)
    has_cost: bool = False
    has_reward: bool = False

    def effect(self, effect: NumericEffect, scope: dict[str, TypeRef], action: Action,
               guards: ActionGuards) -> Effect:
        """``effect`` (on an accumulator, its amount over static functions) as rewards."""
        target = effect.target
        location = self.source.location(effect.span)
        sign = 1 if effect.op == "increase" else -1
        if target.name == self.metric.fluent:
            if effect.op not in ("increase", "decrease"):
                raise ModelError(f"({target.name}), the metric, can only be increased or "
                                 f"decreased, not {effect.op}d", location)
            self.has_cost = True
            sign *= self.metric.sign
        elif target.name == COST_FLUENT:
            self.has_cost = True
            self.ignored_cost.append(effect.span)
            return AndEffect((), effect.span)
        else:
            self.has_reward = True
        names = variables((effect.value,))
        undefined = f"{effect.value if isinstance(effect.value, FunctionTerm) else 'the amount'}"
        if not names:
            value = evaluate(effect.value, self.value_of, {})
            if value is None:
                raise ModelError(f"{undefined} has no value in :init", location)
            return RewardEffect(sign * float(value), effect.span)
        by_value: dict[Fraction, list[dict[str, str]]] = {}
        defined: list[dict[str, str]] = []
        some_undefined = False
        for binding in self.statics.bindings(names, scope):
            value = evaluate(effect.value, self.value_of, binding)
            if value is None:
                some_undefined = True
                continue
            defined.append(binding)
            by_value.setdefault(value, []).append(binding)
        if some_undefined:
            if not set(names) <= guards.parameters:
                raise ModelError(f"{undefined} has no value in :init for some objects",
                                 location)
            # PDDL 2.1: an action whose effect reads an undefined value is not applicable
            guards.conditions.append(self.statics.predicate(f"defined-{action.name}", names,
                                                            scope, defined))
        base = f"{target.name}-{action.name}"
        return AndEffect(tuple(
            ConditionalEffect(self.statics.predicate(base, names, scope, holds),
                              RewardEffect(sign * float(value), effect.span), effect.span)
            for value, holds in by_value.items()), effect.span)

    def warn(self, domain: Domain, stacklevel: int) -> None:
        """The warnings about costs: ignored, or added to the rewards (``stacklevel`` as
        :func:`warnings.warn`'s, 1 being this method)."""
        if self.ignored_cost:
            warnings.warn(LanguageWarning(
                "total-cost is ignored: the problem's metric is not (minimize (total-cost)), and "
                "a plan is judged by its metric only (PDDL 3.1)",
                self.source.location(self.ignored_cost[0])), stacklevel=stacklevel)
        elif self.has_cost and self.has_reward:
            fluent = self.metric.fluent
            warnings.warn(LanguageWarning(
                f"the domain has both reward effects and changes of the metric "
                f"({fluent}): the reward of a transition is its reward increases "
                f"{'minus' if self.metric.sign < 0 else 'plus'} its ({fluent}) "
                "increases",
                self.source.location(domain.span)), stacklevel=stacklevel)
