"""Semantic checks of a parsed domain and problem, with the location of every finding.

Errors: undeclared predicate, type, object, constant or variable; arity mismatch; an argument of the
wrong type; duplicate definitions; a problem naming another domain. (Probabilities and requirement
keys are checked by the transformer, where their tokens are.) Warnings: a feature used without the
requirement that declares it.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterable

from strips_apprentice.errors import LanguageWarning, ModelError
from strips_apprentice.language.requirements import closure
from strips_apprentice.language.source import Source
from strips_apprentice.language.suggest import suggest
from strips_apprentice.model import (
    COST_FLUENT,
    FALSE,
    OBJECT_TYPE,
    REWARD_FLUENT,
    And,
    AndEffect,
    Atom,
    AtomEffect,
    Comparison,
    Condition,
    ConditionalEffect,
    Domain,
    Effect,
    Either,
    Equals,
    Exists,
    Expression,
    Forall,
    FunctionSignature,
    FunctionTerm,
    Imply,
    Not,
    NumericEffect,
    OneOfEffect,
    Or,
    ProbabilisticEffect,
    Problem,
    RewardEffect,
    Span,
    TeacherSpec,
    TypedName,
    TypeRef,
    UniversalEffect,
    is_subtype,
    is_variable,
    type_names,
)
from strips_apprentice.model.numeric import function_terms

# feature -> the requirements, any of which declares it
_DECLARED_BY = {
    "typing": (":typing",),
    "negative preconditions": (":negative-preconditions",),
    "disjunctive preconditions": (":disjunctive-preconditions",),
    "equality": (":equality",),
    "existential preconditions": (":existential-preconditions",),
    "universal preconditions": (":universal-preconditions",),
    "conditional effects": (":conditional-effects",),
    "universal effects": (":universal-effects",),
    "probabilistic effects": (":probabilistic-effects",),
    "rewards": (":rewards",),
    "a step reward": (":rewards", ":step-reward"),
    "non-deterministic effects": (":non-deterministic",),
    "numeric fluents": (":numeric-fluents", ":fluents"),
    # PDDL 3.1 allows static functions in the amount of a cost increase under :action-costs
    "numeric functions": (":numeric-fluents", ":fluents", ":action-costs"),
    "action costs": (":action-costs",),
    "derived predicates": (":derived-predicates",),
}

# the fluents of the reward, usable without a declaration in (:functions ...)
_BUILT_IN_FUNCTIONS = {REWARD_FLUENT: "rewards", COST_FLUENT: "action costs"}


class _Checker:
    def __init__(self, domain: Domain, source: Source, requirements: tuple[str, ...]) -> None:
        self.domain = domain
        self.source = source
        self.declared = closure(requirements)
        self.used: dict[str, Span | None] = {}
        self.parents = domain.type_parents()
        self.predicates = {p.name: p for p in domain.predicates}
        self.functions: dict[str, FunctionSignature] = {
            **{name: FunctionSignature(name) for name in _BUILT_IN_FUNCTIONS},
            **{f.name: f for f in domain.functions}}
        self.derived = frozenset(a.name for a in domain.derived)

    # ------------------------------------------------------------------ reporting
    def error(self, message: str, span: Span | None) -> ModelError:
        return ModelError(message, self.source.location(span))

    def use(self, feature: str, span: Span | None) -> None:
        self.used.setdefault(feature, span)

    def warn_undeclared(self) -> None:
        for feature, span in self.used.items():
            keys = _DECLARED_BY[feature]
            if not self.declared.intersection(keys):
                warnings.warn(
                    LanguageWarning(f"{feature} used without declaring {keys[0]}",
                                    self.source.location(span)),
                    stacklevel=4,
                )

    # ------------------------------------------------------------------ names and types
    def check_type(self, type_: TypeRef, span: Span | None, of_name: bool = False) -> None:
        """``of_name``: ``span`` is the typed name's, and the type is found after it only where
        a message needs it (looking costs more than the check, on a file of a million names)."""
        for name in type_names(type_):
            if name not in self.parents:
                where = self.source.type_of(span) if of_name else span
                raise self.error(f"undeclared type '{name}'{suggest(name, self.parents)}", where)
            if name != OBJECT_TYPE and "typing" not in self.used:
                self.use("typing", self.source.type_of(span) if of_name else span)

    def is_subtype(self, child: TypeRef, ancestor: TypeRef) -> bool:
        return is_subtype(self.parents, child, ancestor)

    def named_type(self, item: TypedName, what: str) -> None:
        """Objects, constants and types have one named type: (either ...) is for parameters."""
        if isinstance(item.type, Either):
            raise self.error(f"the {what} '{item.name}' is given {item.type}: either types are "
                             "for parameters and predicate arguments only",
                             self.source.type_of(item.span))

    def unique(self, items: Iterable[TypedName], what: str,
               taken: dict[str, TypeRef] | None = None, owner: str = "") -> dict[str, TypeRef]:
        """name -> type, raising on a name defined twice (also against ``taken``)."""
        seen: dict[str, TypeRef] = dict(taken or {})
        for item in items:
            if item.name in seen:
                raise self.error(f"duplicate {what} '{item.name}'{owner}", item.span)
            if what.startswith(("object", "constant")):
                self.named_type(item, what.split()[0])
            self.check_type(item.type, item.span, of_name=True)
            seen[item.name] = item.type
        return seen

    def check_types(self) -> None:
        seen: set[str] = set()
        for t in self.domain.types:
            if t.name in seen:
                raise self.error(f"duplicate type '{t.name}'", t.span)
            seen.add(t.name)
        for t in self.domain.types:
            self.named_type(t, "type")
            self.check_type(t.type, t.span, of_name=True)
            node, path = t.name, []
            while node != OBJECT_TYPE:
                if node in path:
                    raise self.error(f"type '{t.name}' is its own ancestor", t.span)
                path.append(node)
                node = self.parents[node]

    # ------------------------------------------------------------------ atoms and conditions
    def term_type(self, term: str, scope: dict[str, TypeRef], names: dict[str, TypeRef],
                  span: Span | None) -> TypeRef:
        if is_variable(term):
            if term not in scope:
                raise self.error(f"undeclared variable '{term}'{suggest(term, scope)}", span)
            return scope[term]
        if term not in names:
            what = "object or constant" if self.in_problem else "constant"
            raise self.error(f"undeclared {what} '{term}'{suggest(term, names)}", span)
        return names[term]

    def check_atom(self, atom: Atom, scope: dict[str, TypeRef], names: dict[str, TypeRef]) -> None:
        signature = self.predicates.get(atom.predicate)
        if signature is None:
            raise self.error(
                f"undeclared predicate '{atom.predicate}'"
                f"{suggest(atom.predicate, self.predicates)}",
                atom.span)
        if len(atom.args) != signature.arity:
            raise self.error(
                f"predicate '{atom.predicate}' takes {signature.arity} argument"
                f"{'' if signature.arity == 1 else 's'}, given {len(atom.args)}", atom.span)
        for i, (arg, param) in enumerate(zip(atom.args, signature.parameters, strict=True)):
            span = self.source.word(atom.span, i + 1)
            arg_type = self.term_type(arg, scope, names, span)
            if not self.is_subtype(arg_type, param.type):
                raise self.error(
                    f"argument {i + 1} of '{atom.predicate}' must be of type '{param.type}', "
                    f"but '{arg}' is of type '{arg_type}'", span)

    def check_term(self, term: FunctionTerm, scope: dict[str, TypeRef], names: dict[str, TypeRef],
                   feature: str = "numeric fluents") -> None:
        signature = self.functions.get(term.name)
        if signature is None:
            hint = suggest(term.name, self.functions)
            if term.name in self.predicates:
                hint = f" ('{term.name}' is a predicate, not a function)"
            raise self.error(f"undeclared function '{term.name}'{hint}", term.span)
        if len(term.args) != signature.arity:
            raise self.error(f"function '{term.name}' takes {signature.arity} argument"
                             f"{'' if signature.arity == 1 else 's'}, given {len(term.args)}",
                             term.span)
        for i, (arg, param) in enumerate(zip(term.args, signature.parameters, strict=True)):
            span = self.source.word(term.span, i + 1)
            arg_type = self.term_type(arg, scope, names, span)
            if not self.is_subtype(arg_type, param.type):
                raise self.error(
                    f"argument {i + 1} of '{term.name}' must be of type '{param.type}', "
                    f"but '{arg}' is of type '{arg_type}'", span)
        self.use(_BUILT_IN_FUNCTIONS.get(term.name, feature), term.span)

    def check_expression(self, expression: Expression, scope: dict[str, TypeRef],
                         names: dict[str, TypeRef], feature: str = "numeric fluents") -> None:
        for term in function_terms(expression):
            self.check_term(term, scope, names, feature)

    def bind(self, parameters: tuple[tuple[str, TypeRef], ...], scope: dict[str, TypeRef],
             span: Span | None) -> dict[str, TypeRef]:
        inner = dict(scope)
        for name, type_ in parameters:
            self.check_type(type_, span)
            inner[name] = type_
        return inner

    def check_condition(self, cond: Condition, scope: dict[str, TypeRef],
                        names: dict[str, TypeRef]) -> None:
        if isinstance(cond, Atom):
            self.check_atom(cond, scope, names)
        elif isinstance(cond, Equals):
            self.use("equality", cond.span)
            # the words of the condition are '(', '=', left, right
            for i, term in enumerate((cond.left, cond.right)):
                self.term_type(term, scope, names, self.source.word(cond.span, 2 + i))
        elif isinstance(cond, Not):
            if isinstance(cond.body, Atom):
                self.use("negative preconditions", cond.span)
            elif not isinstance(cond.body, Equals):
                self.use("disjunctive preconditions", cond.span)
            self.check_condition(cond.body, scope, names)
        elif isinstance(cond, And | Or):
            if isinstance(cond, Or):
                self.use("disjunctive preconditions", cond.span)
            for part in cond.parts:
                self.check_condition(part, scope, names)
        elif isinstance(cond, Imply):
            self.use("disjunctive preconditions", cond.span)
            self.check_condition(cond.antecedent, scope, names)
            self.check_condition(cond.consequent, scope, names)
        elif isinstance(cond, Exists | Forall):
            self.use("existential preconditions" if isinstance(cond, Exists)
                     else "universal preconditions", cond.span)
            self.check_condition(cond.body, self.bind(cond.parameters, scope, cond.span), names)
        elif isinstance(cond, Comparison):
            self.use("numeric fluents", cond.span)
            self.check_expression(cond.left, scope, names)
            self.check_expression(cond.right, scope, names)

    def check_effect(self, effect: Effect, scope: dict[str, TypeRef],
                     names: dict[str, TypeRef]) -> None:
        if isinstance(effect, AtomEffect):
            self.check_atom(effect.atom, scope, names)
            if effect.atom.predicate in self.derived:
                raise self.error(f"'{effect.atom.predicate}' is a derived predicate: no effect "
                                 "may change it", effect.atom.span)
        elif isinstance(effect, AndEffect):
            for part in effect.parts:
                self.check_effect(part, scope, names)
        elif isinstance(effect, ProbabilisticEffect):
            self.use("probabilistic effects", effect.span)
            for _, branch in effect.branches:
                self.check_effect(branch, scope, names)
        elif isinstance(effect, ConditionalEffect):
            self.use("conditional effects", effect.span)
            self.check_condition(effect.condition, scope, names)
            self.check_effect(effect.effect, scope, names)
        elif isinstance(effect, UniversalEffect):
            self.use("universal effects", effect.span)
            inner = self.bind(effect.parameters, scope, effect.span)
            self.check_effect(effect.effect, inner, names)
        elif isinstance(effect, RewardEffect):
            self.use("rewards", effect.span)
        elif isinstance(effect, OneOfEffect):
            self.use("non-deterministic effects", effect.span)
            for branch in effect.branches:
                self.check_effect(branch, scope, names)
        elif isinstance(effect, NumericEffect):
            self.check_term(effect.target, scope, names)
            self.check_expression(effect.value, scope, names, "numeric functions"
                                  if effect.target.name == COST_FLUENT else "numeric fluents")

    # ------------------------------------------------------------------ whole files
    in_problem = False

    def check_domain(self) -> dict[str, TypeRef]:
        domain = self.domain
        self.check_types()
        constants = self.unique(domain.constants, "constant")
        seen: set[str] = set()
        for signature in domain.predicates:
            if signature.name in seen:
                raise self.error(f"duplicate predicate '{signature.name}'", signature.span)
            seen.add(signature.name)
            self.unique(signature.parameters, "parameter", owner=f" of '{signature.name}'")
        seen = set()
        for action in domain.actions:
            if action.name in seen:
                raise self.error(f"duplicate action '{action.name}'", action.span)
            seen.add(action.name)
            scope = self.unique(action.parameters, "parameter", owner=f" of '{action.name}'")
            self.check_condition(action.precondition, scope, constants)
            self.check_effect(action.effect, scope, constants)
        if domain.step_reward is not None:
            self.use("a step reward", domain.span)
        self.check_functions()
        self.check_derived(constants)
        return constants

    def check_functions(self) -> None:
        seen: set[str] = set()
        for f in self.domain.functions:
            if f.name in seen:
                raise self.error(f"duplicate function '{f.name}'", f.span)
            seen.add(f.name)
            self.unique(f.parameters, "parameter", owner=f" of '{f.name}'")

    def check_derived(self, constants: dict[str, TypeRef]) -> None:
        for axiom in self.domain.derived:
            self.use("derived predicates", axiom.span)
            signature = self.predicates.get(axiom.name)
            if signature is None:
                raise self.error(f"derived predicate '{axiom.name}' is not declared in "
                                 f"(:predicates ...){suggest(axiom.name, self.predicates)}",
                                 axiom.span)
            scope = self.unique(axiom.parameters, "parameter", owner=f" of '{axiom.name}'")
            if len(axiom.parameters) != signature.arity:
                raise self.error(f"this axiom has {len(axiom.parameters)} parameters, but "
                                 f"'{axiom.name}' is declared with {signature.arity}",
                                 axiom.span)
            for p, declared in zip(axiom.parameters, signature.parameters, strict=True):
                if p.type == OBJECT_TYPE:  # untyped, as pddlgym writes them: the declared type
                    scope[p.name] = declared.type
                elif not self.is_subtype(p.type, declared.type):
                    raise self.error(f"parameter '{p.name}' of this axiom is of type "
                                     f"'{p.type}', but '{axiom.name}' declares "
                                     f"'{declared.type}'", p.span)
            self.check_condition(axiom.condition, scope, constants)

    def check_problem(self, problem: Problem, constants: dict[str, TypeRef]) -> None:
        self.in_problem = True
        if problem.domain_name != self.domain.name:
            raise self.error(
                f"problem '{problem.name}' is for domain '{problem.domain_name}', "
                f"but the domain is '{self.domain.name}'",
                self.source.after(problem.span, ":domain"))
        names = self.unique(problem.objects, "object or constant", constants)
        seen: set[Atom] = set()
        for atom in problem.init:
            self.check_atom(atom, {}, names)
            if atom in seen:
                warnings.warn(LanguageWarning(f"initial atom {atom} is listed twice",
                                              self.source.location(atom.span)), stacklevel=3)
            seen.add(atom)
        for term, _ in problem.init_values:
            self.check_term(term, {}, names, "numeric functions")
        if problem.goal != FALSE:  # FALSE: the problem declares no goal
            self.check_condition(problem.goal, {}, names)
        if problem.goal_reward is not None:
            self.use("rewards", problem.span)
        if problem.metric is not None and problem.metric[1] != REWARD_FLUENT:
            where = self.source.after(problem.span, ":metric")
            self.check_term(FunctionTerm(problem.metric[1], (), where), {}, names,
                            "numeric functions")


def check_domain(domain: Domain, source: Source) -> None:
    checker = _Checker(domain, source, domain.requirements)
    checker.check_domain()
    checker.warn_undeclared()


def check_problem(problem: Problem, domain: Domain, source: Source) -> None:
    """Check ``problem`` against ``domain``; ``source`` is the problem's text."""
    checker = _Checker(domain, source, domain.requirements + problem.requirements)
    constants = {c.name: c.type for c in domain.constants}
    checker.check_problem(problem, constants)
    checker.warn_undeclared()


def check_teacher(teacher: TeacherSpec, domain: Domain, problem: Problem | None,
                  source: Source) -> None:
    """A teacher must name its domain, existing action schemas, and well-formed rules."""
    checker = _Checker(domain, source, domain.requirements)

    def at(name: str) -> Span | None:
        return _find_word(source, teacher.span, name)

    if teacher.domain_name != domain.name:
        raise checker.error(f"teacher '{teacher.name}' is for domain '{teacher.domain_name}', "
                            f"but the domain is '{domain.name}'", at(teacher.domain_name))
    schemas = {a.name: a for a in domain.actions}
    named = list(teacher.actions or ()) + [n for pair in teacher.twins for n in pair] + [
        n for n in teacher.ignore_rewards if n not in ("step", "goal")]
    for name in named:
        if name not in schemas:
            raise checker.error(f"no action schema '{name}'{suggest(name, schemas)}", at(name))
    names = {c.name: c.type for c in domain.constants}
    if problem is not None:
        names.update({o.name: o.type for o in problem.objects})
    checker.in_problem = problem is not None
    for rule in teacher.rules:
        scope = checker.unique(rule.parameters, "rule parameter")
        checker.check_condition(rule.condition, scope, names)
        action = schemas.get(rule.action.predicate)
        if action is None:
            raise checker.error(f"no action schema '{rule.action.predicate}'"
                                f"{suggest(rule.action.predicate, schemas)}", rule.action.span)
        if len(rule.action.args) != len(action.parameters):
            raise checker.error(f"action '{action.name}' takes {len(action.parameters)} "
                                f"arguments, given {len(rule.action.args)}", rule.action.span)
        for i, (arg, param) in enumerate(zip(rule.action.args, action.parameters, strict=True)):
            at_arg = source.word(rule.action.span, i + 1)  # the argument, not the action's name
            arg_type = checker.term_type(arg, scope, names, at_arg)
            if not checker.is_subtype(arg_type, param.type):
                raise checker.error(f"'{arg}' is of type '{arg_type}', but '{action.name}' "
                                    f"expects '{param.type}'", at_arg)


def _find_word(source: Source, start: Span | None, word: str) -> Span | None:
    """The first whole-word occurrence of ``word`` from ``start`` on (case-insensitive)."""
    first = start.line if start is not None else 1
    pattern = re.compile(rf"(?<![\w\-?]){re.escape(word)}(?![\w\-])", re.IGNORECASE)
    for number, line in enumerate(source.lines[first - 1:], first):
        match = pattern.search(line)
        if match:
            return Span(number, match.start() + 1, len(word))
    return start
