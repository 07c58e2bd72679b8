"""Conditions (PDDL goal descriptions): preconditions, goals and the antecedents of `when`.

Terms are plain lower-case strings; a variable starts with ``?``. ``And(())`` is the true condition.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from strips_apprentice.model.numeric import Expression
from strips_apprentice.model.span import Span
from strips_apprentice.model.types import TypeRef


@dataclass(frozen=True, slots=True)
class Atom:
    """``(predicate arg...)``: an atomic formula, lifted when an argument is a variable."""

    predicate: str
    args: tuple[str, ...] = ()
    span: Span | None = field(default=None, compare=False, repr=False)

    def __str__(self) -> str:
        return f"({' '.join((self.predicate, *self.args))})"

    def substitute(self, binding: dict[str, str]) -> Atom:
        return Atom(self.predicate, tuple(binding.get(a, a) for a in self.args), self.span)


@dataclass(frozen=True, slots=True)
class Equals:
    """``(= left right)``: the two terms denote the same object."""

    left: str
    right: str
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Not:
    """``(not body)``."""

    body: Condition
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class And:
    """``(and part...)``; no parts: true."""

    parts: tuple[Condition, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Or:
    """``(or part...)``; no parts: false."""

    parts: tuple[Condition, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Imply:
    """``(imply antecedent consequent)``."""

    antecedent: Condition
    consequent: Condition
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Exists:
    """``(exists (?v - type ...) body)``; parameters are (variable, type) pairs."""

    parameters: tuple[tuple[str, TypeRef], ...]
    body: Condition
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Forall:
    """``(forall (?v - type ...) body)``; parameters are (variable, type) pairs."""

    parameters: tuple[tuple[str, TypeRef], ...]
    body: Condition
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Comparison:
    """``(op left right)``, op in ``< <= = >= >``: a numeric comparison (PDDL 2.1); false where
    a side is undefined."""

    op: str
    left: Expression
    right: Expression
    span: Span | None = field(default=None, compare=False, repr=False)


Condition = Atom | Equals | Not | And | Or | Imply | Exists | Forall | Comparison

TRUE: Condition = And(())
FALSE: Condition = Or(())
"""The empty disjunction: the goal of a problem that declares none (no state is a goal)."""


def conjuncts(condition: Condition) -> tuple[Condition, ...]:
    """The top-level conjuncts of a condition (nested ``and`` flattened)."""
    if isinstance(condition, And):
        out: list[Condition] = []
        for part in condition.parts:
            out.extend(conjuncts(part))
        return tuple(out)
    return (condition,)


def walk(condition: Condition) -> Iterator[Condition]:
    """Every sub-condition, the condition itself first."""
    yield condition
    if isinstance(condition, Not):
        yield from walk(condition.body)
    elif isinstance(condition, And | Or):
        for part in condition.parts:
            yield from walk(part)
    elif isinstance(condition, Imply):
        yield from walk(condition.antecedent)
        yield from walk(condition.consequent)
    elif isinstance(condition, Exists | Forall):
        yield from walk(condition.body)
