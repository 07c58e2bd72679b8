"""``oneof`` (FOND, ``:non-deterministic``), planned as if each branch had probability ``1/n``.

A warning says so once per file. The choice is the environment's in the standard; a strong-cyclic
planner over the same ground model (``solve --planner strong-cyclic``) plans for any branch.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from fractions import Fraction

from strips_apprentice.errors import LanguageWarning
from strips_apprentice.language.source import Source
from strips_apprentice.model import (
    AndEffect,
    ConditionalEffect,
    Domain,
    Effect,
    OneOfEffect,
    ProbabilisticEffect,
    Span,
    UniversalEffect,
)


def lower_oneof(domain: Domain, source: Source) -> Domain:
    """The domain with every ``oneof`` a uniform ``probabilistic``, and a warning at the first."""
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
