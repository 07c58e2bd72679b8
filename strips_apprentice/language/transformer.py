"""Source text -> model values (:mod:`strips_apprentice.model`), built while the parser reduces.

Methods carry the names of the grammar rules they build. :func:`build` runs them inside the LALR
parser: no parse tree is held, whose nodes took three to five times the memory of the model
(:class:`_Pending`). Names are folded to lower case (the language is case-insensitive). Errors
found while building (a parameter list holding an object name, a probability that is no
number...) are raised as :class:`ModelError` with their location.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable
from contextvars import ContextVar
from dataclasses import replace
from fractions import Fraction
from typing import Any

from strips_apprentice.errors import LanguageWarning, ModelError
from strips_apprentice.language.file_size import check_size
from strips_apprentice.language.grammar import parser
from strips_apprentice.language.ppddl_parser import Meta, Token, Tree
from strips_apprentice.language.requirements import REQUIREMENTS
from strips_apprentice.language.source import Source, shorten
from strips_apprentice.language.suggest import suggest
from strips_apprentice.model import (
    FALSE,
    OBJECT_TYPE,
    REWARD_FLUENT,
    TEACHER_POLICIES,
    Action,
    And,
    AndEffect,
    Atom,
    AtomEffect,
    Comparison,
    ConditionalEffect,
    Demonstration,
    DerivedPredicate,
    Domain,
    Either,
    Equals,
    Exists,
    Expression,
    Forall,
    FunctionSignature,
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
    RecordedStep,
    Recording,
    RewardEffect,
    Rule,
    Span,
    TeacherSpec,
    TypedName,
    UniversalEffect,
)


def token_span(token: Token) -> Span:
    return Span(token.line or 1, token.column or 1, max(1, len(token)))


def meta_span(meta: Meta) -> Span | None:
    if getattr(meta, "empty", True):
        return None
    width = meta.end_column - meta.column if meta.end_line == meta.line else 1
    return Span(meta.line, meta.column, max(1, width))


METRIC_FLUENTS = {"reward": "maximize", "total-cost": "minimize"}
"""The built-in metric fluents, each with the only direction that makes sense for it."""


def _show(value: Fraction) -> str:
    return str(value) if value.denominator == 1 else f"{value} ({float(value):g})"


class _TypeMarker:
    __slots__ = ("name", "span")

    def __init__(self, name: str | Either, span: Span) -> None:
        self.name = name
        self.span = span


class _Word:
    """A bare word of a numeric expression (a number, a 0-ary function, or in ``(= a b)`` an
    object or variable), read once its context is known."""

    __slots__ = ("token",)

    def __init__(self, token: Token) -> None:
        self.token = token


class _InitValue:
    __slots__ = ("term", "value")

    def __init__(self, term: FunctionTerm, value: Fraction) -> None:
        self.term = term
        self.value = value


class _Section:
    """A named part of a domain, action or problem, kept with its span until assembled."""

    __slots__ = ("kind", "value", "span")

    def __init__(self, kind: str, value: Any, span: Span | None) -> None:
        self.kind = kind
        self.value = value
        self.span = span


class ModelBuilder:
    """The methods, one per grammar rule, take the node's position (lark's ``meta``) and its
    children (tokens and model values), and return a model value."""

    def __init__(self, source: Source) -> None:
        self.source = source
        self.name_spans: dict[str, Span] = {}  # where teacher files name action schemas
        self.digit_name: Token | None = None  # the first name that starts with a digit

    def _name(self, token: Token) -> str:
        """A name, lower-cased; the first one that starts with a digit is remembered (a warning
        once per file: PDDL names start with a letter, but other planners accept these)."""
        text = sys.intern(str(token).lower())  # one string per name, not one per use
        if text[:1].isdigit() or token.type == "NUMBER":
            if self.digit_name is None:
                self.digit_name = token
        return text

    def _warn_digit_names(self) -> None:
        token = self.digit_name
        if token is not None:
            warnings.warn(LanguageWarning(
                f"names such as '{token}' start with a digit: not PDDL, accepted as other "
                "planners do", self.source.location(token_span(token))), stacklevel=2)

    # ------------------------------------------------------------------ helpers
    def _error(self, message: str, span: Span | None) -> ModelError:
        return ModelError(message, self.source.location(span))

    def _number(self, token: Token) -> Fraction:
        try:
            return Fraction(str(token))
        except (ValueError, ZeroDivisionError):
            many = " (too many digits)" if len(token) > sys.get_int_max_str_digits() else ""
            raise self._error(f"'{shorten(token)}' is not a number{many}",
                              token_span(token)) from None

    def _real(self, token: Token) -> float:
        """A reward: a number that must fit a float (``float(Fraction)`` overflows otherwise)."""
        try:
            return float(self._number(token))
        except OverflowError:
            raise self._error("this number is too large", token_span(token)) from None

    def _sections(self, items: list[Any], allowed: dict[str, bool], what: str) -> dict[str, Any]:
        """Collect sections by kind; ``allowed[kind]`` tells whether the kind may repeat."""
        found: dict[str, Any] = {}
        for item in items:
            if not isinstance(item, _Section):
                continue
            if item.kind not in allowed:
                raise self._error(f"{item.kind} is not allowed in {what}", item.span)
            if allowed[item.kind]:
                found.setdefault(item.kind, []).append(item)
            elif item.kind in found:
                raise self._error(f"duplicate {item.kind} section in {what}", item.span)
            else:
                found[item.kind] = item
        return found

    def _typed(self, items: list[Any], kind: str) -> tuple[TypedName, ...]:
        """Group a flat ``a b - t c`` list. ``kind`` is 'variable' or 'name'."""
        out: list[TypedName] = []
        pending: list[Token] = []
        for item in items:
            if isinstance(item, _TypeMarker):
                if not pending:
                    raise self._error(f"type '- {item.name}' follows no name", item.span)
                out.extend(TypedName(self._name(t), item.name, token_span(t)) for t in pending)
                pending = []
                continue
            is_var = item.type == "VARIABLE"
            if is_var != (kind == "variable"):
                expected = "a variable such as ?x" if kind == "variable" else "a name"
                raise self._error(f"expected {expected}, found '{item}'", token_span(item))
            pending.append(item)
        out.extend(TypedName(self._name(t), OBJECT_TYPE, token_span(t)) for t in pending)
        return tuple(out)

    # ------------------------------------------------------------------ files
    def domain_file(self, meta: Meta, children: list[Any]) -> list[Any]:
        self._warn_digit_names()
        return children

    problem_file = domain_file
    pddl_file = domain_file

    # ------------------------------------------------------------------ domain
    def domain(self, meta: Meta, children: list[Any]) -> Domain:
        name = children[1]
        sections = self._sections(
            children[2:],
            {"requirements": False, "types": False, "constants": False, "predicates": False,
             "functions": False, "step-reward": False, "action": True, "derived": True},
            f"domain '{self._name(name)}'",
        )

        def value(kind: str, default: Any) -> Any:
            return sections[kind].value if kind in sections else default

        return Domain(
            name=self._name(name),
            requirements=value("requirements", ()),
            types=value("types", ()),
            constants=value("constants", ()),
            predicates=value("predicates", ()),
            actions=tuple(s.value for s in sections.get("action", [])),
            step_reward=value("step-reward", None),
            functions=value("functions", ()),
            derived=tuple(s.value for s in sections.get("derived", [])),
            span=token_span(name),
        )

    def requirements(self, meta: Meta, children: list[Token]) -> _Section:
        for token in children:
            key = str(token).lower()
            if key not in REQUIREMENTS:
                raise self._error(f"unknown requirement '{token}'{suggest(key, REQUIREMENTS)}",
                                  token_span(token))
        return _Section("requirements", tuple(str(t).lower() for t in children), meta_span(meta))

    def types(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("types", self._typed(children[0], "name"), meta_span(meta))

    def constants(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("constants", self._typed(children[0], "name"), meta_span(meta))

    def objects(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("objects", self._typed(children[0], "name"), meta_span(meta))

    def predicates(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("predicates", tuple(children), meta_span(meta))

    def predicate_decl(self, meta: Meta, children: list[Any]) -> PredicateSignature:
        name, params = children
        return PredicateSignature(str(name).lower(), self._typed(params, "variable"),
                                  token_span(name))

    def functions(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("functions", tuple(children), meta_span(meta))

    def function_decl(self, meta: Meta, children: list[Any]) -> FunctionSignature:
        name, params = children[0], children[1]
        if len(children) > 2 and str(children[2]).lower() != "number":
            raise self._error(f"function '{name}' has type '{children[2]}': only numeric "
                              "functions (- number) are supported, not object fluents",
                              token_span(children[2]))
        return FunctionSignature(str(name).lower(), self._typed(params, "variable"),
                                 token_span(name))

    def derived(self, meta: Meta, children: list[Any]) -> _Section:
        name, params = children[0]
        axiom = DerivedPredicate(str(name).lower(), params, children[1], token_span(name))
        return _Section("derived", axiom, meta_span(meta))

    def derived_head(self, meta: Meta, children: list[Any]) -> tuple[Token, tuple[TypedName, ...]]:
        params = self._typed(children[1], "variable") if len(children) > 1 else ()
        return children[0], params

    def step_reward(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("step-reward", self._real(children[0]), meta_span(meta))

    def typed_list(self, meta: Meta, children: list[Any]) -> list[Any]:
        return children

    def type_marker(self, meta: Meta, children: list[Token]) -> _TypeMarker:
        return _TypeMarker(str(children[0]).lower(), token_span(children[0]))

    def either_marker(self, meta: Meta, children: list[Token]) -> _TypeMarker:
        names = tuple(dict.fromkeys(str(t).lower() for t in children[1:]))
        type_ = names[0] if len(names) == 1 else Either(names)
        return _TypeMarker(type_, token_span(children[1]))

    # ------------------------------------------------------------------ actions
    def action(self, meta: Meta, children: list[Any]) -> _Section:
        name = children[0]
        what = f"action '{str(name).lower()}'"
        parts = self._sections(
            children[1:], {"parameters": False, "precondition": False, "effect": False}, what)
        action = Action(
            name=str(name).lower(),
            parameters=parts["parameters"].value if "parameters" in parts else (),
            precondition=parts["precondition"].value if "precondition" in parts else And(()),
            effect=parts["effect"].value if "effect" in parts else AndEffect(()),
            span=token_span(name),
        )
        return _Section("action", action, token_span(name))

    def parameters(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("parameters", self._typed(children[0], "variable"), meta_span(meta))

    def precondition(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("precondition", children[0], meta_span(meta))

    def effect_part(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("effect", children[0], meta_span(meta))

    # ------------------------------------------------------------------ conditions
    def c_true(self, meta: Meta, children: list[Any]) -> And:
        return And((), meta_span(meta))

    def c_and(self, meta: Meta, children: list[Any]) -> And:
        return And(tuple(children[1:]), meta_span(meta))

    def c_or(self, meta: Meta, children: list[Any]) -> Or:
        return Or(tuple(children[1:]), meta_span(meta))

    def c_not(self, meta: Meta, children: list[Any]) -> Not:
        return Not(children[1], meta_span(meta))

    def c_imply(self, meta: Meta, children: list[Any]) -> Imply:
        return Imply(children[1], children[2], meta_span(meta))

    def c_exists(self, meta: Meta, children: list[Any]) -> Exists:
        params = tuple((p.name, p.type) for p in self._typed(children[1], "variable"))
        return Exists(params, children[2], meta_span(meta))

    def c_forall(self, meta: Meta, children: list[Any]) -> Forall:
        params = tuple((p.name, p.type) for p in self._typed(children[1], "variable"))
        return Forall(params, children[2], meta_span(meta))

    def c_equals(self, meta: Meta, children: list[Any]) -> Equals | Comparison:
        """``(= a b)``: equality of objects, unless a side is a function term or an operation
        (then a numeric comparison; a number beside a name is then an object named by digits)."""
        if all(isinstance(c, _Word) for c in children):
            left, right = (self._name(c.token) for c in children)
            return Equals(left, right, meta_span(meta))
        return Comparison("=", self._expression(children[0]), self._expression(children[1]),
                          meta_span(meta))

    def c_compare(self, meta: Meta, children: list[Any]) -> Comparison:
        return Comparison(str(children[0]), self._expression(children[1]),
                          self._expression(children[2]), meta_span(meta))

    def c_bare(self, meta: Meta, children: list[Token]) -> Atom:
        """A 0-ary atom written without parentheses, as IPPC-2008 files do."""
        return self._atom(children)

    def c_atom(self, meta: Meta, children: list[Token]) -> Atom:
        return self._atom(children)

    def atom(self, meta: Meta, children: list[Token]) -> Atom:
        return self._atom(children)

    def _atom(self, children: list[Token]) -> Atom:
        name = children[0]
        return Atom(sys.intern(str(name).lower()), tuple(self._name(t) for t in children[1:]),
                    token_span(name))

    # ------------------------------------------------------------------ numeric expressions
    def _expression(self, item: Any) -> Expression:
        if not isinstance(item, _Word):
            return item
        token = item.token
        if token.type == "NUMBER":
            return Number(self._number(token), token_span(token))
        if token.type == "VARIABLE":
            raise self._error(f"expected a number or a function such as (f ?x), found the "
                              f"variable '{token}'", token_span(token))
        return FunctionTerm(str(token).lower(), (), token_span(token))  # a 0-ary function

    def f_number(self, meta: Meta, children: list[Token]) -> _Word:
        return _Word(children[0])

    f_bare = f_number
    f_variable = f_number

    def f_head(self, meta: Meta, children: list[Token]) -> FunctionTerm:
        return FunctionTerm(str(children[0]).lower(), tuple(self._name(t) for t in children[1:]),
                            token_span(children[0]))

    f_target = f_head

    def f_operation(self, meta: Meta, children: list[Any]) -> Operation:
        operator, *operands = children
        if str(operator) == "/" and len(operands) != 2:
            raise self._error("'/' takes two operands", token_span(operator))
        return Operation(str(operator), tuple(map(self._expression, operands)), meta_span(meta))

    def f_minus(self, meta: Meta, children: list[Any]) -> Operation:
        return Operation("-", tuple(map(self._expression, children)), meta_span(meta))

    # ------------------------------------------------------------------ effects
    def e_and(self, meta: Meta, children: list[Any]) -> AndEffect:
        parts = [c for c in children if not isinstance(c, Token)]
        return AndEffect(tuple(parts), meta_span(meta))

    def e_add(self, meta: Meta, children: list[Token]) -> AtomEffect:
        atom = self._atom(children)
        return AtomEffect(atom, True, atom.span)

    e_bare = e_add  # a 0-ary atom without parentheses (IPPC-2008)

    def e_delete(self, meta: Meta, children: list[Any]) -> AtomEffect:
        return AtomEffect(children[1], False, meta_span(meta))

    def e_delete_bare(self, meta: Meta, children: list[Token]) -> AtomEffect:
        return AtomEffect(self._atom(children[1:]), False, meta_span(meta))

    def e_oneof(self, meta: Meta, children: list[Any]) -> OneOfEffect:
        return OneOfEffect(tuple(children[1:]), meta_span(meta))

    def assign_op(self, meta: Meta, children: list[Token]) -> Token:
        return children[0]

    def e_numeric(self, meta: Meta, children: list[Any]) -> RewardEffect | NumericEffect:
        """``(increase (reward) 5)`` (also ``reward`` bare, IPPC-2008) is a reward effect; any
        other change of a function is a numeric effect, lowered or refused by the lowering."""
        op, target, value = str(children[0]).lower(), children[1], children[2]
        if (target.name == REWARD_FLUENT and not target.args and op in ("increase", "decrease")
                and isinstance(value, _Word) and value.token.type == "NUMBER"):
            return RewardEffect((1 if op == "increase" else -1) * self._real(value.token),
                                meta_span(meta))
        return NumericEffect(op, target, self._expression(value), meta_span(meta))

    def prob_branch(self, meta: Meta, children: list[Any]) -> tuple[Fraction, Any, Token]:
        return (self._number(children[0]), children[1], children[0])

    def e_probabilistic(self, meta: Meta, children: list[Any]) -> ProbabilisticEffect:
        branches = children[1:]
        for p, _, token in branches:
            if p < 0 or p > 1:
                raise self._error(f"probability {token} is outside [0, 1]", token_span(token))
        total = sum((p for p, _, _ in branches), Fraction(0))
        if total > 1:
            raise self._error(f"the probabilities of this effect sum to {_show(total)}, above 1",
                              meta_span(meta))
        return ProbabilisticEffect(tuple((p, e) for p, e, _ in branches), meta_span(meta))

    def e_when(self, meta: Meta, children: list[Any]) -> ConditionalEffect:
        return ConditionalEffect(children[1], children[2], meta_span(meta))

    def e_forall(self, meta: Meta, children: list[Any]) -> UniversalEffect:
        params = tuple((p.name, p.type) for p in self._typed(children[1], "variable"))
        return UniversalEffect(params, children[2], meta_span(meta))

    # ------------------------------------------------------------------ problems
    def problem(self, meta: Meta, children: list[Any]) -> Problem:
        name = children[1]
        what = f"problem '{self._name(name)}'"
        sections = self._sections(
            children[2:],
            {"domain": False, "requirements": False, "objects": False, "init": False,
             "goal": False, "goal-reward": False, "metric": False, "horizon": False,
             "discount": False},
            what,
        )
        init = sections["init"].value if "init" in sections else ()
        if "domain" not in sections:
            raise self._error(f"{what} names no domain: add (:domain NAME)", token_span(name))

        def value(kind: str, default: Any) -> Any:
            return sections[kind].value if kind in sections else default

        return Problem(
            name=self._name(name),
            domain_name=sections["domain"].value,
            requirements=value("requirements", ()),
            objects=value("objects", ()),
            init=tuple(a for a in init if isinstance(a, Atom)),
            init_values=tuple((v.term, v.value) for v in init if isinstance(v, _InitValue)),
            goal=value("goal", FALSE),
            goal_reward=value("goal-reward", None),
            metric=value("metric", None),
            horizon=value("horizon", None),
            discount=value("discount", None),
            span=token_span(name),
        )

    def problem_domain(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("domain", self._name(children[0]), token_span(children[0]))

    def init(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("init", tuple(children), meta_span(meta))

    def init_atom(self, meta: Meta, children: list[Token]) -> Atom:
        return self._atom(children)

    def init_value(self, meta: Meta, children: list[Token]) -> _InitValue:
        """``(= (f a b) 2)`` in ``:init``: a function's initial value."""
        name, *args, number = children
        term = FunctionTerm(str(name).lower(), tuple(self._name(t) for t in args),
                            token_span(name))
        return _InitValue(term, self._number(number))

    def goal(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("goal", children[0], meta_span(meta))

    def goal_reward(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("goal-reward", self._real(children[0]), meta_span(meta))

    def metric(self, meta: Meta, children: list[Any]) -> _Section:
        direction = str(children[0]).lower()
        if direction not in ("maximize", "minimize"):
            raise self._error(f"metric direction must be maximize or minimize, not '{direction}'",
                              token_span(children[0]))
        fluent = self._expression(children[1])
        if not (isinstance(fluent, FunctionTerm) and not fluent.args):
            raise self._error("only a metric that is one 0-ary function, such as (maximize "
                              "(reward)) or (minimize (total-cost)), is supported",
                              meta_span(meta))
        if fluent.name in METRIC_FLUENTS and direction != METRIC_FLUENTS[fluent.name]:
            raise self._error(f"({fluent.name}) can only be {METRIC_FLUENTS[fluent.name]}d",
                              token_span(children[0]))
        return _Section("metric", (direction, fluent.name), meta_span(meta))

    def horizon(self, meta: Meta, children: list[Token]) -> _Section:
        value = self._number(children[0])
        if value.denominator != 1 or value < 1:
            raise self._error(f"the horizon must be a positive whole number, not {children[0]}",
                              token_span(children[0]))
        return _Section("horizon", int(value), meta_span(meta))

    def discount(self, meta: Meta, children: list[Token]) -> _Section:
        value = self._number(children[0])
        if not 0 < value <= 1:
            raise self._error(f"the discount must be in (0, 1], not {children[0]}",
                              token_span(children[0]))
        return _Section("discount", float(value), meta_span(meta))

    # ------------------------------------------------------------------ teachers
    teacher_file = domain_file

    def teacher(self, meta: Meta, children: list[Any]) -> TeacherSpec:
        name = children[1]
        what = f"teacher '{str(name).lower()}'"
        sections = self._sections(
            children[2:],
            {"domain": False, "policy": False, "ignore-rewards": False, "actions": False,
             "noise": False, "rule": True, "recording": False},
            what,
        )
        if "domain" not in sections:
            raise self._error(f"{what} names no domain: add (:domain NAME)", token_span(name))
        policy = sections["policy"].value if "policy" in sections else "optimal"
        rules = tuple(s.value for s in sections.get("rule", []))
        if rules and "policy" not in sections:
            policy = "rules"
        if policy == "rules" and not rules:
            raise self._error(f"{what} has the rules policy but no (:rule ...)",
                              sections["policy"].span)
        noise, twins = sections["noise"].value if "noise" in sections else (0.0, ())
        return TeacherSpec(
            name=str(name).lower(),
            domain_name=sections["domain"].value,
            policy=policy,
            ignore_rewards=sections["ignore-rewards"].value if "ignore-rewards" in sections
            else (),
            actions=sections["actions"].value if "actions" in sections else None,
            noise=noise,
            twins=twins,
            rules=rules,
            recording=sections["recording"].value if "recording" in sections else None,
            span=token_span(name),
        )

    def teacher_domain(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("domain", self._name(children[0]), token_span(children[0]))

    def teacher_policy(self, meta: Meta, children: list[Token]) -> _Section:
        policy = str(children[0]).lower()
        if policy not in TEACHER_POLICIES:
            raise self._error(f"unknown teacher policy '{children[0]}'"
                              f"{suggest(policy, TEACHER_POLICIES)} (one of "
                              f"{', '.join(TEACHER_POLICIES)})", token_span(children[0]))
        return _Section("policy", policy, token_span(children[0]))

    def teacher_ignore(self, meta: Meta, children: list[Token]) -> _Section:
        self.name_spans.update({str(t).lower(): token_span(t) for t in children})
        return _Section("ignore-rewards", tuple(str(t).lower() for t in children),
                        meta_span(meta))

    def teacher_actions(self, meta: Meta, children: list[Token]) -> _Section:
        self.name_spans.update({str(t).lower(): token_span(t) for t in children})
        return _Section("actions", tuple(str(t).lower() for t in children), meta_span(meta))

    def teacher_noise(self, meta: Meta, children: list[Any]) -> _Section:
        value = self._number(children[0])
        if not 0 <= value <= 1:
            raise self._error(f"the noise must be a probability in [0, 1], not {children[0]}",
                              token_span(children[0]))
        return _Section("noise", (float(value), tuple(children[1:])), meta_span(meta))

    def teacher_recording(self, meta: Meta, children: list[Token]) -> _Section:
        path = str(children[0])[1:-1]
        if not path:
            raise self._error("the recording needs a file name", token_span(children[0]))
        return _Section("recording", path, token_span(children[0]))

    def twin(self, meta: Meta, children: list[Token]) -> tuple[str, str]:
        self.name_spans.update({str(t).lower(): token_span(t) for t in children})
        return (str(children[0]).lower(), str(children[1]).lower())

    def teacher_rule(self, meta: Meta, children: list[Any]) -> _Section:
        span = meta_span(meta)
        parts = self._sections(children, {"parameters": False, "condition": False,
                                          "action": False}, "a rule")
        if "action" not in parts:
            raise self._error("a rule needs an :action", span)
        rule = Rule(parts["parameters"].value if "parameters" in parts else (),
                    parts["condition"].value if "condition" in parts else And(()),
                    parts["action"].value, span)
        return _Section("rule", rule, span)

    def rule_parameters(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("parameters", self._typed(children[0], "variable"), meta_span(meta))

    def rule_condition(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("condition", children[0], meta_span(meta))

    def rule_action(self, meta: Meta, children: list[Any]) -> _Section:
        return _Section("action", children[0], meta_span(meta))

    # ------------------------------------------------------------------ traces
    def _whole(self, token: Token, what: str) -> int:
        value = self._number(token)
        if value.denominator != 1 or value < 1:
            raise self._error(f"{what} must be a positive whole number, not {token}",
                              token_span(token))
        return int(value)

    def trace_file(self, meta: Meta, children: list[Any]) -> list[Recording]:
        header, lines = children[0], children[1:]
        demonstrations: list[Demonstration] = []
        steps: list[RecordedStep] = []
        current: Demonstration | None = None
        for line in lines:
            if isinstance(line, RecordedStep):
                if current is None:
                    raise self._error("a step before any (demonstration N): every step "
                                      "belongs to the demonstration above it", line.span)
                steps.append(line)
                continue
            if current is not None:
                demonstrations.append(replace(current, steps=tuple(steps)))
            current, steps = line, []
        if current is not None:
            demonstrations.append(replace(current, steps=tuple(steps)))
        return [Recording(header.domain_name, header.problem_name, tuple(demonstrations),
                          header.span)]

    def trace_header(self, meta: Meta, children: list[Any]) -> Recording:
        span = meta_span(meta)
        parts = self._sections(children, {"domain": False, "problem": False}, "a trace header")
        if "domain" not in parts:
            raise self._error("the trace header names no domain: add :domain NAME", span)
        problem = parts["problem"].value if "problem" in parts else None
        return Recording(parts["domain"].value, problem, (), span)

    def trace_domain(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("domain", str(children[0]).lower(), token_span(children[0]))

    def trace_problem(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("problem", str(children[0]).lower(), token_span(children[0]))

    def trace_demonstration(self, meta: Meta, children: list[Any]) -> Demonstration:
        span = meta_span(meta)
        parts = self._sections(children[1:], {"episode": False, "teacher": False},
                               "a demonstration")
        return Demonstration(
            self._whole(children[0], "a demonstration's number"), (),
            parts["episode"].value if "episode" in parts else None,
            parts["teacher"].value if "teacher" in parts else None, span)

    def demonstration_episode(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("episode", self._whole(children[0], "an episode"), meta_span(meta))

    def demonstration_teacher(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("teacher", str(children[0]).lower(), meta_span(meta))

    def trace_step(self, meta: Meta, children: list[Any]) -> RecordedStep:
        span = meta_span(meta)
        parts = self._sections(children[1:], {"reward": False, "add": False, "delete": False},
                               "a step")
        if "reward" not in parts:
            raise self._error("a step needs its :reward", span)
        return RecordedStep(children[0], parts["reward"].value,
                            parts["add"].value if "add" in parts else (),
                            parts["delete"].value if "delete" in parts else (), span)

    def step_reward_part(self, meta: Meta, children: list[Token]) -> _Section:
        return _Section("reward", self._real(children[0]), meta_span(meta))

    def step_add(self, meta: Meta, children: list[Atom]) -> _Section:
        return _Section("add", tuple(children), meta_span(meta))

    def step_delete(self, meta: Meta, children: list[Atom]) -> _Section:
        return _Section("delete", tuple(children), meta_span(meta))


# ---------------------------------------------------------------------- building while parsing
class _Pending(Tree):
    """A reduced rule waiting to be built: lark gives a node its position (``meta``, from the
    children it was reduced from) only after the rule's callback has returned, and the methods
    above need it, so a node is built one reduction late, when the rule above it is reduced.
    Only the nodes on the parser's stack are ever pending; the rest is model values."""

    __slots__ = ()


_BUILDER: ContextVar[ModelBuilder] = ContextVar("strips_apprentice_model_builder")


_METHODS: dict[str, Callable[..., Any]] = {
    name: value for name, value in vars(ModelBuilder).items()
    if not name.startswith("_") and callable(value)}
"""rule -> the function that builds it (looked up once: an attribute access per node costs)"""


def _value(node: _Pending) -> Any:
    """The model value of a node whose position is known."""
    method = _METHODS.get(node.data)
    if method is None:  # a rule without a method (none today): kept as a tree, as lark does
        return Tree(node.data, node.children, node.meta)
    return method(_BUILDER.get(), node.meta, node.children)


class _Reduce:
    """lark's callbacks for every rule (``Lark(transformer=...)`` calls ``__default__``)."""

    def __default__(self, data: str, children: list[Any], meta: Any) -> _Pending:
        if data.startswith("_"):
            # a helper rule of `x*` or `x+`, which lark flattens into the rule above; each
            # reduction adds one item, last: build it now (so that a list of a million atoms
            # is a list of atoms), and the rule above finds the rest built
            last = children[-1]
            if type(last) is _Pending and not last.data.startswith("_"):
                children[-1] = _value(last)
        else:
            for i, child in enumerate(children):
                if type(child) is _Pending:
                    children[i] = _value(child)
        return _Pending(data, children)


_REDUCE = _Reduce()  # one instance: parser() is cached by its arguments


def build(source: Source, start: str) -> list[Any]:
    """The definitions of ``source`` (a list, as the ``*_file`` methods return), built while
    parsing from the start symbol ``start``. Raises lark's ``UnexpectedInput`` for a syntax
    error and :class:`ModelError` for what the methods refuse, whichever comes first, and
    :class:`InputFileError` for a source above the size limit
    (:func:`~strips_apprentice.language.file_size.max_file_size`)."""
    check_size(source.path, source.text)
    token = _BUILDER.set(ModelBuilder(source))
    try:
        root = parser(transformer=_REDUCE).parse(source.text, start=start)
        return list(_value(root))  # type: ignore[arg-type]  # the transformer made it a _Pending
    finally:
        _BUILDER.reset(token)
