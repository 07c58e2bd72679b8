"""Model -> text. ``parse(write(parse(f))) == parse(f)`` for every file the loader accepts."""

from __future__ import annotations

from fractions import Fraction

from strips_apprentice.model import (
    FALSE,
    OBJECT_TYPE,
    And,
    AndEffect,
    Atom,
    AtomEffect,
    Comparison,
    Condition,
    ConditionalEffect,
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
    Or,
    ProbabilisticEffect,
    Problem,
    RewardEffect,
    TypedName,
    TypeRef,
    UniversalEffect,
)


def _number(value: float | Fraction) -> str:
    if isinstance(value, Fraction):
        # a short decimal where there is one (0.8), else the exact fraction (1/3)
        for digits in range(7):
            if (value * 10**digits).denominator == 1:
                text = f"{float(value):.{digits}f}"
                return text
        return f"{value.numerator}/{value.denominator}"
    if float(value).is_integer():
        return str(int(value))
    return repr(float(value))


def _typed(items: tuple[TypedName, ...] | tuple[tuple[str, TypeRef], ...]) -> str:
    """``a - t b - u c``: an untyped name is written bare only after the last typed one (before
    it, a bare name would take the next name's type: ``a b - t`` types both)."""
    pairs = [(i.name, i.type) if isinstance(i, TypedName) else i for i in items]
    last_typed = max((k for k, (_, type_) in enumerate(pairs) if type_ != OBJECT_TYPE),
                     default=-1)
    out: list[str] = []
    for k, (name, type_) in enumerate(pairs):
        out.append(name)
        if type_ != OBJECT_TYPE or k < last_typed:
            out.append(f"- {type_}")
    return " ".join(out)


def _atom(atom: Atom) -> str:
    return str(atom)


def write_expression(expression: Expression) -> str:
    if isinstance(expression, Number):
        return _number(expression.value)
    if isinstance(expression, FunctionTerm):
        return str(expression)
    return f"({expression.op} {' '.join(map(write_expression, expression.operands))})"


def write_condition(cond: Condition) -> str:
    if isinstance(cond, Atom):
        return _atom(cond)
    if isinstance(cond, Comparison):
        return f"({cond.op} {write_expression(cond.left)} {write_expression(cond.right)})"
    if isinstance(cond, Equals):
        return f"(= {cond.left} {cond.right})"
    if isinstance(cond, Not):
        return f"(not {write_condition(cond.body)})"
    if isinstance(cond, And):
        return "(and " + " ".join(map(write_condition, cond.parts)) + ")" if cond.parts else "(and)"
    if isinstance(cond, Or):
        return "(or " + " ".join(map(write_condition, cond.parts)) + ")" if cond.parts else "(or)"
    if isinstance(cond, Imply):
        return f"(imply {write_condition(cond.antecedent)} {write_condition(cond.consequent)})"
    if isinstance(cond, Exists):
        return f"(exists ({_typed(cond.parameters)}) {write_condition(cond.body)})"
    if isinstance(cond, Forall):
        return f"(forall ({_typed(cond.parameters)}) {write_condition(cond.body)})"
    raise TypeError(f"not a condition: {cond!r}")


def write_effect(effect: Effect) -> str:
    if isinstance(effect, AtomEffect):
        return _atom(effect.atom) if effect.positive else f"(not {_atom(effect.atom)})"
    if isinstance(effect, RewardEffect):
        verb = "increase" if effect.amount >= 0 else "decrease"
        return f"({verb} (reward) {_number(abs(effect.amount))})"
    if isinstance(effect, AndEffect):
        if not effect.parts:
            return "(and)"
        return "(and " + " ".join(map(write_effect, effect.parts)) + ")"
    if isinstance(effect, ProbabilisticEffect):
        branches = " ".join(f"{_number(p)} {write_effect(e)}" for p, e in effect.branches)
        return f"(probabilistic {branches})"
    if isinstance(effect, OneOfEffect):
        return f"(oneof {' '.join(map(write_effect, effect.branches))})"
    if isinstance(effect, NumericEffect):
        return f"({effect.op} {effect.target} {write_expression(effect.value)})"
    if isinstance(effect, ConditionalEffect):
        return f"(when {write_condition(effect.condition)} {write_effect(effect.effect)})"
    if isinstance(effect, UniversalEffect):
        return f"(forall ({_typed(effect.parameters)}) {write_effect(effect.effect)})"
    raise TypeError(f"not an effect: {effect!r}")


def write_domain(domain: Domain) -> str:
    lines = [f"(define (domain {domain.name})"]
    if domain.requirements:
        lines.append(f"  (:requirements {' '.join(domain.requirements)})")
    if domain.types:
        lines.append(f"  (:types {_typed(domain.types)})")
    if domain.constants:
        lines.append(f"  (:constants {_typed(domain.constants)})")
    if domain.predicates:
        lines.append("  (:predicates")
        for p in domain.predicates:
            params = f" {_typed(p.parameters)}" if p.parameters else ""
            lines.append(f"    ({p.name}{params})")
        lines.append("  )")
    if domain.functions:
        lines.append("  (:functions")
        for f in domain.functions:
            params = f" {_typed(f.parameters)}" if f.parameters else ""
            lines.append(f"    ({f.name}{params}) - number")
        lines.append("  )")
    if domain.step_reward is not None:
        lines.append(f"  (:step-reward {_number(domain.step_reward)})")
    for axiom in domain.derived:
        params = f" {_typed(axiom.parameters)}" if axiom.parameters else ""
        lines.append(f"  (:derived ({axiom.name}{params}) {write_condition(axiom.condition)})")
    for action in domain.actions:
        lines.append(f"  (:action {action.name}")
        lines.append(f"    :parameters ({_typed(action.parameters)})")
        lines.append(f"    :precondition {write_condition(action.precondition)}")
        lines.append(f"    :effect {write_effect(action.effect)})")
    lines.append(")")
    return "\n".join(lines) + "\n"


def write_problem(problem: Problem) -> str:
    lines = [f"(define (problem {problem.name})", f"  (:domain {problem.domain_name})"]
    if problem.requirements:
        lines.append(f"  (:requirements {' '.join(problem.requirements)})")
    if problem.objects:
        lines.append(f"  (:objects {_typed(problem.objects)})")
    values = [f"(= {term} {_number(value)})" for term, value in problem.init_values]
    lines.append("  (:init " + " ".join([*map(_atom, problem.init), *values]) + ")")
    if problem.goal != FALSE:  # no :goal section: no state is a goal
        lines.append(f"  (:goal {write_condition(problem.goal)})")
    if problem.goal_reward is not None:
        lines.append(f"  (:goal-reward {_number(problem.goal_reward)})")
    if problem.metric is not None:
        lines.append(f"  (:metric {problem.metric[0]} ({problem.metric[1]}))")
    if problem.horizon is not None:
        lines.append(f"  (:horizon {problem.horizon})")
    if problem.discount is not None:
        lines.append(f"  (:discount {_number(problem.discount)})")
    lines.append(")")
    return "\n".join(lines) + "\n"
