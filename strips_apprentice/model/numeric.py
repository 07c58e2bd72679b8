"""Numeric expressions (PDDL 2.1): numbers, function terms and arithmetic over them.

Numbers are exact fractions. A function term such as ``(road-length ?a ?b)`` names a numeric
function of objects; ``(reward)`` and ``(total-cost)`` are the two fluents the planner's reward
is made of (see :mod:`strips_apprentice.language.lowering` for what each construct means).
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction

from strips_apprentice.model.span import Span

REWARD_FLUENT = "reward"
COST_FLUENT = "total-cost"


@dataclass(frozen=True, slots=True)
class Number:
    """A numeric constant, kept exact."""

    value: Fraction
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class FunctionTerm:
    """``(name arg...)``: the value of a numeric function; lifted when an argument is a variable."""

    name: str
    args: tuple[str, ...] = ()
    span: Span | None = field(default=None, compare=False, repr=False)

    def __str__(self) -> str:
        return f"({' '.join((self.name, *self.args))})"

    def substitute(self, binding: dict[str, str]) -> FunctionTerm:
        return FunctionTerm(self.name, tuple(binding.get(a, a) for a in self.args), self.span)


@dataclass(frozen=True, slots=True)
class Operation:
    """``(op e1 e2 ...)`` with op one of ``+ - * /``; ``(- e)`` is a negation (one operand)."""

    op: str
    operands: tuple[Expression, ...]
    span: Span | None = field(default=None, compare=False, repr=False)


Expression = Number | FunctionTerm | Operation


def function_terms(expression: Expression) -> list[FunctionTerm]:
    """The function terms an expression reads, in order."""
    if isinstance(expression, FunctionTerm):
        return [expression]
    if isinstance(expression, Operation):
        return [t for operand in expression.operands for t in function_terms(operand)]
    return []


_APPLY: dict[str, Callable[[Fraction, Fraction], Fraction]] = {
    "+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}


def evaluate(expression: Expression, value_of: Mapping[FunctionTerm, Fraction],
             binding: Mapping[str, str]) -> Fraction | None:
    """The exact value under ``binding``; ``None`` where a function term has no value (PDDL:
    undefined) or a division by zero happens."""
    if isinstance(expression, Number):
        return expression.value
    if isinstance(expression, FunctionTerm):
        return value_of.get(FunctionTerm(expression.name,
                                         tuple(binding.get(a, a) for a in expression.args)))
    values: list[Fraction] = []
    for operand in expression.operands:
        value = evaluate(operand, value_of, binding)
        if value is None:
            return None
        values.append(value)
    if expression.op == "-" and len(values) == 1:
        return -values[0]
    if expression.op == "/" and any(v == 0 for v in values[1:]):
        return None
    return functools.reduce(_APPLY[expression.op], values)
