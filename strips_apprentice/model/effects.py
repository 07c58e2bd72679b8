"""Effects of PPDDL actions.

Semantics (stated once here, pinned by tests): an effect denotes a distribution over *outcomes*; an
outcome is a set of conditional add/delete/reward changes. ``and`` takes the product of its parts'
distributions; ``probabilistic`` picks one branch with the given probability, the leftover mass
``1 - sum(p)`` being an explicit no-change outcome; ``oneof`` (FOND) picks one branch, the choice
being the environment's (non-deterministic, not probabilistic: the planner's reading is set when
the model is lowered, see :mod:`strips_apprentice.language.lowering`); ``when`` and ``forall``
change nothing about the probabilities. Applying an outcome to a state deletes first, then adds
(so an atom both deleted and added stays true), and the rewards of the changes whose conditions
hold are summed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from fractions import Fraction

from strips_apprentice.model.conditions import Atom, Condition
from strips_apprentice.model.numeric import Expression, FunctionTerm
from strips_apprentice.model.span import Span
from strips_apprentice.model.types import TypeRef


@dataclass(frozen=True, slots=True)
class AtomEffect:
    """Add ``atom`` (positive) or delete it (``(not atom)``)."""

    atom: Atom
    positive: bool = True
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class RewardEffect:
    """``(increase (reward) r)``, or ``(decrease (reward) r)`` stored as ``amount = -r``."""

    amount: float
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class AndEffect:
    """``(and part...)``: every part at once; no parts: no change."""

    parts: tuple[Effect, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class ProbabilisticEffect:
    """``(probabilistic p1 e1 p2 e2 ...)``; probabilities are exact fractions summing to <= 1."""

    branches: tuple[tuple[Fraction, Effect], ...]
    span: Span | None = field(default=None, compare=False, repr=False)

    @property
    def leftover(self) -> Fraction:
        """The probability of the implicit no-change outcome."""
        return 1 - sum((p for p, _ in self.branches), Fraction(0))


@dataclass(frozen=True, slots=True)
class OneOfEffect:
    """``(oneof e1 e2 ...)``: exactly one branch happens, chosen by the environment."""

    branches: tuple[Effect, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class NumericEffect:
    """``(op target value)``, op in ``increase decrease assign scale-up scale-down``."""

    op: str
    target: FunctionTerm
    value: Expression
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class ConditionalEffect:
    """``(when condition effect)``: the condition is evaluated in the state before the action."""

    condition: Condition
    effect: Effect
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class UniversalEffect:
    """``(forall (?v - type ...) effect)``: the effect for every binding of the variables."""

    parameters: tuple[tuple[str, TypeRef], ...]
    effect: Effect
    span: Span | None = field(default=None, compare=False, repr=False)


Effect = (AtomEffect | RewardEffect | AndEffect | ProbabilisticEffect | OneOfEffect
          | NumericEffect | ConditionalEffect | UniversalEffect)


def walk_effect(effect: Effect) -> Iterator[Effect]:
    """Every sub-effect, the effect itself first (depth first, parts in order)."""
    stack = [effect]
    while stack:
        effect = stack.pop()
        yield effect
        if isinstance(effect, AndEffect):
            stack.extend(reversed(effect.parts))
        elif isinstance(effect, ProbabilisticEffect):
            stack.extend(branch for _, branch in reversed(effect.branches))
        elif isinstance(effect, OneOfEffect):
            stack.extend(reversed(effect.branches))
        elif isinstance(effect, ConditionalEffect | UniversalEffect):
            stack.append(effect.effect)


def effect_parts(effect: Effect) -> list[Effect]:
    """The leaves of an effect's independent parts, in order: the effect with its top-level
    ``and`` and ``forall`` flattened and its ``when`` conditions taken off (the grounder numbers
    an action's parts by their place here)."""
    if isinstance(effect, AndEffect):
        return [leaf for part in effect.parts for leaf in effect_parts(part)]
    if isinstance(effect, UniversalEffect | ConditionalEffect):
        return effect_parts(effect.effect)
    return [effect]


def map_effect(effect: Effect, change: Callable[[Effect], Effect | None]) -> Effect:
    """The effect with every sub-effect for which ``change`` returns a replacement replaced
    (outermost first; a replaced sub-effect is not entered)."""
    replaced = change(effect)
    if replaced is not None:
        return replaced
    if isinstance(effect, AndEffect):
        return replace(effect, parts=tuple(map_effect(p, change) for p in effect.parts))
    if isinstance(effect, ProbabilisticEffect):
        return replace(effect, branches=tuple((p, map_effect(b, change))
                                              for p, b in effect.branches))
    if isinstance(effect, ConditionalEffect | UniversalEffect):
        return replace(effect, effect=map_effect(effect.effect, change))
    return effect
