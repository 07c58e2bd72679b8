"""Lifted -> ground: a domain and problem become a :class:`~.task.GroundTask` (the static join of
the bindings in :mod:`.join`, the effect expansion in :mod:`.expansion`).

The mapping (names on the left are the lifted model's, on the right the task's):

- ``problem.objects + domain.constants`` -> ``objects``, with the objects of each type
  (subtypes included) in ``objects_of``;
- predicates that no action changes -> *static*: their atoms are evaluated against
  ``problem.init`` while grounding and prune the actions whose precondition they falsify;
- the ground atoms that some effect changes -> ``atoms`` (the fluents), bit ``i`` of a state;
- ``problem.init`` -> ``initial_state`` (a row of 64-bit words);
- each action and typed binding of its parameters -> a :class:`GroundAction` whose
  ``precondition`` is compiled and whose ``effect`` is expanded into :class:`Outcome` s;
- ``problem.goal`` -> ``goal``; rewards -> ``goal_reward`` and ``step_reward`` (see
  :func:`reward_semantics`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from functools import partial
from operator import itemgetter

from strips_apprentice.errors import GroundingError
from strips_apprentice.grounding.conditions import (
    Compiled,
    ConditionCompiler,
    Key,
    Literals,
    literals_of,
    mask,
    typed_bindings,
    words_for,
)
from strips_apprentice.grounding.expansion import (
    ONE,
    LiftedEffect,
    Plan,
    RawChange,
    RawOutcome,
    RawPart,
    compile_outcomes,
    joint,
    times,
    unguarded_leaves,
    with_guards,
)
from strips_apprentice.grounding.join import LiftedLiteral, StaticJoin
from strips_apprentice.grounding.task import (
    MAX_OUTCOMES,
    Axioms,
    EffectPart,
    GroundAction,
    GroundTask,
    Outcome,
    RewardTerm,
    reward_semantics,
)
from strips_apprentice.model import (
    Action,
    AndEffect,
    Atom,
    AtomEffect,
    Condition,
    ConditionalEffect,
    Domain,
    Effect,
    ProbabilisticEffect,
    Problem,
    RewardEffect,
    TypeRef,
    UniversalEffect,
    is_subtype,
    is_variable,
)
from strips_apprentice.model.effects import effect_parts, walk_effect
from strips_apprentice.model.structure import derived_strata

MAX_GROUND_ACTIONS = 2_000_000

SMALL_PRODUCT = 64
"""Bindings of an action schema whose typed product has at most this many rows are found by
filtering that product, not by the static join (whose set-up costs more there)."""


class _Grounder:
    def __init__(self, domain: Domain, problem: Problem, prune: bool = True) -> None:
        self.prune = prune
        self.domain = domain
        self.problem = problem
        typed = list(domain.constants) + list(problem.objects)
        self.objects = tuple(dict.fromkeys(t.name for t in typed))
        self.rank = {o: i for i, o in enumerate(self.objects)}
        """An object's place in ``objects``: the order of the objects of every type too."""
        self.type_of = {t.name: t.type for t in typed}
        parents = domain.type_parents()
        self.objects_of_cache: dict[TypeRef, tuple[str, ...]] = {}
        self.parents = parents
        # every action's sub-effects, walked once
        self.sub_effects = {id(a): list(walk_effect(a.effect)) for a in domain.actions}
        changed: set[str] = set()
        for effects in self.sub_effects.values():
            for e in effects:
                if isinstance(e, AtomEffect):
                    changed.add(e.atom.predicate)
        # derived atoms change with the state: never pruned against the initial state
        self.fluent_predicates = frozenset(changed | {a.name for a in domain.derived})
        self.init = frozenset(problem.init)
        self.term_of: dict[int, int] = {}  # id of a lifted reward effect -> its term
        self.init_keys = {(a.predicate, a.args) for a in problem.init}
        self.init_by_predicate: dict[str, list[tuple[str, ...]]] = {}
        for predicate, args in self.init_keys:
            self.init_by_predicate.setdefault(predicate, []).append(args)
        self.typed_sets: dict[tuple[str, ...], frozenset[str]] = {}
        self.literals_cache: dict[int, Literals | None] = {}
        self.index_cache: dict[tuple[object, ...], dict[tuple[str, ...], set[str]]] = {}

    def objects_of(self, type_: TypeRef) -> tuple[str, ...]:
        if type_ not in self.objects_of_cache:
            self.objects_of_cache[type_] = tuple(
                o for o in self.objects if is_subtype(self.parents, self.type_of[o], type_))
        return self.objects_of_cache[type_]

    # ------------------------------------------------------------------ bindings
    def bindings(self, action: Action) -> list[tuple[str, ...]]:
        """Typed bindings of the parameters, pruned by the static top-level conjuncts, as rows
        of objects in the order of the declared parameters, sorted lexicographically by the
        objects' order.

        As a relational join: the parameters are bound in an order chosen from the static
        atoms (next, the one that the most static atoms constrain given those bound, then the
        one with the fewest objects), each drawing its candidates from an index of the initial
        state's tuples keyed by the values already bound: a binding is dropped as soon as one
        static atom has no tuple that agrees with it. Negative static literals and equalities
        are checked once their last variable is bound.

        Where the typed product has at most :data:`SMALL_PRODUCT` rows, it is filtered row by
        row instead: the same rows, without the join's set-up."""
        params = [p.name for p in action.parameters]
        domains = {p.name: self.objects_of(p.type) for p in action.parameters}
        if self.prune and math.prod(len(d) for d in domains.values()) <= SMALL_PRODUCT:
            place = {p: i for i, p in enumerate(params)}
            checks = [(positive, predicate, _row_getter(terms, place))
                      for positive, predicate, terms in self._static_literals(action)]
            init = self.init_keys

            def holds(row: tuple[str, ...]) -> bool:
                for positive, predicate, get in checks:
                    terms = get(row)
                    if (terms[0] == terms[1] if predicate is None
                            else (predicate, terms) in init) != positive:
                        return False
                return True

            return [row for row in itertools.product(*domains.values()) if holds(row)]
        join = self._join(action, params, domains)
        if join is None:
            return list(itertools.product(*domains.values()))
        rank = self.rank
        found = [tuple([binding[p] for p in params]) for binding in join.extend({}, 0)]
        found.sort(key=lambda row: [rank[o] for o in row])
        return found

    def upper_bound(self, action: Action) -> int:
        """The typed product: at least as many as :meth:`bindings` yields."""
        return math.prod(len(self.objects_of(p.type)) for p in action.parameters)

    def count(self, action: Action, limit: int, steps: int | None = None) -> tuple[int, bool]:
        """How many bindings :meth:`bindings` yields, without building them, and whether that
        is exact: the typed product where nothing static prunes (exact); else the join, with
        the candidates of its last parameter counted, not bound, where no check waits for it,
        stopped at ``limit + 1`` (then not exact). With ``steps``, the count goes on past the
        limit for at most that many partial bindings: exact if it ends, else ``(-1, False)``."""
        params = [p.name for p in action.parameters]
        domains = {p.name: self.objects_of(p.type) for p in action.parameters}
        join = self._join(action, params, domains)
        if join is None:
            return math.prod(len(d) for d in domains.values()), True
        if steps is not None:
            n = join.count(math.inf, steps)  # type: ignore[arg-type]
            return n, n >= 0
        n = join.count(limit)
        return n, n <= limit

    def _join(self, action: Action, params: list[str], domains: dict[str, tuple[str, ...]]
              ) -> StaticJoin | None:
        """The join of :meth:`bindings`, or None where the bindings are the typed product."""
        if not self.prune:
            return None
        positive: list[tuple[str, tuple[str, ...]]] = []
        later: list[LiftedLiteral] = []
        for literal in self._static_literals(action):
            value, predicate, terms = literal
            if predicate is not None and value:
                positive.append((predicate, terms))
            else:
                later.append(literal)
        if not positive and not later:  # nothing static to prune by
            return None
        order = self._join_order(params, domains, positive)
        position = {p: i for i, p in enumerate(order)}
        # per step: the candidate sets, from each static atom holding this parameter
        steps: list[list[tuple[tuple[str, ...], dict[tuple[str, ...], set[str]]]]] = [
            [] for _ in order]
        empty = False
        for predicate, terms in positive:
            variables = [t for t in dict.fromkeys(terms) if t in position]
            if not variables:
                empty = empty or (predicate, terms) not in self.init_keys
                continue
            for var in variables:
                before = tuple(v for v in variables if position[v] < position[var])
                steps[position[var]].append((before, self._index(predicate, terms, before, var)))
        checks: list[list[LiftedLiteral]] = [[] for _ in range(len(order) + 1)]
        for literal in later:
            depth = max((position[t] + 1 for t in literal[2] if t in position), default=0)
            checks[depth].append(literal)
        return StaticJoin(order, domains, steps, checks, self.init_keys, empty,
                     [self.typed_set(domains[v]) for v in order])

    def literals(self, action: Action) -> Literals | None:
        """The precondition as a conjunction of literals, or None where it is not one
        (computed once per action)."""
        key = id(action)
        if key not in self.literals_cache:
            self.literals_cache[key] = literals_of(action.precondition)
        return self.literals_cache[key]

    def _static_literals(self, action: Action) -> list[LiftedLiteral]:
        """The literals among the top-level conjuncts of the precondition that grounding
        decides: the (in)equalities and the static atoms."""
        literals = self.literals(action)
        if literals is None:
            literals = literals_of(action.precondition, partial=True)
            assert literals is not None
        fluent = self.fluent_predicates
        return [literal for literal in literals if literal[1] not in fluent]

    def typed_set(self, objects: tuple[str, ...]) -> frozenset[str]:
        """``objects`` (those of a type, from :meth:`objects_of`) as a set, built once."""
        out = self.typed_sets.get(objects)
        if out is None:
            out = self.typed_sets[objects] = frozenset(objects)
        return out

    def _join_order(self, params: list[str], domains: dict[str, tuple[str, ...]],
                    atoms: list[tuple[str, tuple[str, ...]]]) -> list[str]:
        """Greedy: next, the parameter that the most static atoms join to those bound, then
        the one that the most static atoms hold, then the one with the fewest objects (the
        declared order among equals)."""
        if not atoms or len(params) < 2:
            return sorted(params, key=lambda p: len(domains[p]))  # as below, stable
        linked = {p: [terms for _, terms in atoms if p in terms] for p in params}
        order: list[str] = []
        left = list(params)
        bound: set[str] = set()
        while len(left) > 1:
            best = min(left, key=lambda p: (-sum(1 for args in linked[p]
                                                 if not bound.isdisjoint(args)),
                                            -len(linked[p]), len(domains[p])))
            order.append(best)
            bound.add(best)
            left.remove(best)
        return order + left

    def _index(self, predicate: str, terms: tuple[str, ...], before: tuple[str, ...], var: str
               ) -> dict[tuple[str, ...], set[str]]:
        """Values of ``before`` -> the values of ``var`` in some initial tuple of the atom
        (constants of the atom matched, a variable repeated in it equal in the tuple)."""
        key = (predicate, terms, before, var)
        cached = self.index_cache.get(key)
        if cached is not None:
            return cached
        first: dict[str, int] = {}  # a variable -> its first place in the atom
        same: list[tuple[int, str | int]] = []  # places that must hold a constant or repeat one
        for i, term in enumerate(terms):
            if not is_variable(term):
                same.append((i, term))
            elif term in first:
                same.append((i, first[term]))
            else:
                first[term] = i
        places, place = [first[v] for v in before], first[var]
        index: dict[tuple[str, ...], set[str]] = {}
        n = len(terms)
        for args in self.init_by_predicate.get(predicate, ()):
            if len(args) != n or any(args[i] != (t if isinstance(t, str) else args[t])
                                     for i, t in same):
                continue
            index.setdefault(tuple([args[i] for i in places]), set()).add(args[place])
        self.index_cache[key] = index
        return index

    # ------------------------------------------------------------------ effects
    def expand(self, effect: Effect, binding: dict[str, str], where: str) -> list[RawOutcome]:
        """The effect's outcome distribution, before atoms become bits."""
        if isinstance(effect, AtomEffect):
            atom = effect.atom.substitute(binding)
            adds, deletes = ({atom}, set()) if effect.positive else (set(), {atom})
            return [(ONE, [RawChange((), adds, deletes, 0.0)])]
        if isinstance(effect, RewardEffect):
            return [(ONE, [RawChange((), set(), set(), effect.amount,
                                             (self.term_of[id(effect)],))])]
        if isinstance(effect, AndEffect | UniversalEffect):
            if isinstance(effect, AndEffect):
                parts = [self.expand(p, binding, where) for p in effect.parts]
            else:
                parts = [self.expand(effect.effect, {**binding, **inst}, where)
                         for inst in typed_bindings(effect.parameters, self.objects_of)]
            out: list[RawOutcome] = [(ONE, [])]
            for part in parts:
                out = [(times(p, q), a + b) for p, a in out for q, b in part]
                if len(out) > MAX_OUTCOMES:
                    raise GroundingError(f"{where} has more than {MAX_OUTCOMES} outcomes")
            return out
        if isinstance(effect, ProbabilisticEffect):
            out = []
            for p, branch in effect.branches:
                out.extend((p * q, b) for q, b in self.expand(branch, binding, where))
            if effect.leftover > 0:
                out.append((effect.leftover, []))
            return [(p, b) for p, b in out if p > 0]
        if isinstance(effect, ConditionalEffect):
            guard = (effect.condition, dict(binding))
            return [(p, [with_guards(c, (guard,)) for c in changes])
                    for p, changes in self.expand(effect.effect, binding, where)]
        raise TypeError(f"not an effect: {effect!r}")

    def effect_atoms(self, effect: Effect, binding: dict[str, str],
                     out: set[tuple[str, tuple[str, ...]]]) -> None:
        """Add to ``out`` every atom the effect may add or delete under ``binding``, as a
        (predicate, args) key."""
        if isinstance(effect, AtomEffect):
            atom = effect.atom
            out.add((atom.predicate, tuple([binding.get(a, a) for a in atom.args])))
        elif isinstance(effect, AndEffect):
            for part in effect.parts:
                self.effect_atoms(part, binding, out)
        elif isinstance(effect, ProbabilisticEffect):
            for _, branch in effect.branches:
                self.effect_atoms(branch, binding, out)
        elif isinstance(effect, ConditionalEffect):
            self.effect_atoms(effect.effect, binding, out)
        elif isinstance(effect, UniversalEffect):
            for inst in typed_bindings(effect.parameters, self.objects_of):
                self.effect_atoms(effect.effect, {**binding, **inst}, out)

    def parts(self, effect: Effect, binding: dict[str, str], where: str,
              guards: tuple[tuple[Condition, dict[str, str]], ...] = ()) -> list[RawPart]:
        """The independent parts of an effect (see :class:`EffectPart`): top-level ``and`` and
        ``forall`` are flattened, ``when`` conditions become the guards of what they hold."""
        if isinstance(effect, AndEffect):
            return [q for p in effect.parts for q in self.parts(p, binding, where, guards)]
        if isinstance(effect, UniversalEffect):
            return [q for inst in typed_bindings(effect.parameters, self.objects_of)
                    for q in self.parts(effect.effect, {**binding, **inst}, where, guards)]
        if isinstance(effect, ConditionalEffect):
            return self.parts(effect.effect, binding, where,
                              (*guards, (effect.condition, dict(binding))))
        return [(guards, id(effect), self.expand(effect, binding, where))]

    def number_terms(self, action: Action, terms: list[RewardTerm]) -> None:
        """Give each reward effect of ``action`` its index in ``terms`` (appended)."""
        rewards = [e for e in self.sub_effects[id(action)] if isinstance(e, RewardEffect)]
        for position, effect in enumerate(rewards):
            self.term_of[id(effect)] = len(terms)
            terms.append(RewardTerm(action.name, position, effect.amount))


def ground(domain: Domain, problem: Problem, keep_inapplicable: bool = False,
           max_actions: int = MAX_GROUND_ACTIONS) -> GroundTask:
    """Ground a checked domain and problem (see the module docstring for the mapping).

    With ``keep_inapplicable`` every typed binding of every action is kept, its precondition
    compiled but nothing pruned: the ground actions of a learning agent, which is not told the
    preconditions and may attempt any of them.

    A problem with more than ``max_actions`` bindings (typed, pruned by the static atoms) is
    refused before any is built: the bindings are counted first (:meth:`_Grounder.count`).
    """
    g = _Grounder(domain, problem, prune=not keep_inapplicable)
    _check_size(g, domain, problem, max_actions)
    # first pass: the bindings and the atoms their effects touch (the fluents), as
    # (predicate, args) keys; the effects are expanded only for the bindings whose
    # precondition survives the fluents' compilation
    effect_keys: set[Key] = set()
    terms: list[RewardTerm] = []
    schemas = []
    for action in domain.actions:
        g.number_terms(action, terms)
        schemas.append(_Schema(action, g, effect_keys))
    for axiom in domain.derived:  # the derived atoms, as the axioms' parameters allow
        for binding in typed_bindings([(p.name, p.type) for p in axiom.parameters],
                                      g.objects_of):
            effect_keys.add((axiom.name, tuple(binding.values())))
    atoms = tuple(Atom(predicate, args) for predicate, args in sorted(effect_keys))
    bit_of = {a: i for i, a in enumerate(atoms)}
    n_words = words_for(len(atoms))
    static_true = frozenset(a for a in g.init if a not in bit_of)
    compiler = ConditionCompiler(bit_of, static_true, g.objects_of, n_words)
    shared: dict[tuple[int, bool | None, int], EffectPart] = {}
    actions: list[GroundAction] = []
    for schema in schemas:
        schema.ground(g, compiler, shared, keep_inapplicable, actions)

    axioms = _ground_axioms(domain, g, compiler)
    if axioms is not None:
        actions = [_with_axioms(a, axioms) for a in actions]
    goal_reward, step_reward = reward_semantics(domain, problem, bool(terms))
    initial = mask({bit_of[a] for a in g.init if a in bit_of}, n_words)
    if axioms is not None:
        initial = axioms.close(initial[None, :])[0]
    return GroundTask(
        domain=domain,
        problem=problem,
        objects=g.objects,
        objects_of={t: g.objects_of(t) for t in domain.type_parents()},
        atoms=atoms,
        static_true=static_true,
        actions=tuple(actions),
        initial_state=initial,
        goal=compiler.compile(problem.goal, {}),
        goal_reward=goal_reward,
        step_reward=step_reward,
        bit_of=bit_of,
        reward_terms=tuple(terms),
        axioms=axioms,
    )


def _ground_axioms(domain: Domain, g: _Grounder, compiler: ConditionCompiler) -> Axioms | None:
    """The recursive derived predicates that lowering left as axioms, grounded in strata."""
    if not domain.derived:
        return None
    strata = []
    heads: set[int] = set()
    for names in derived_strata(domain.derived):
        rules = []
        for axiom in (a for a in domain.derived if a.name in names):
            params = [(p.name, p.type) for p in axiom.parameters]
            for binding in typed_bindings(params, g.objects_of):
                body = compiler.compile(axiom.condition, binding)
                head = compiler.bit_of_key[(axiom.name, tuple(binding[p] for p, _ in params))]
                heads.add(head)
                if body is not False:
                    rules.append((head, body))
        strata.append(tuple(rules))
    return Axioms(tuple(strata), mask(heads, compiler.n_words), frozenset(heads))


def _with_axioms(action: GroundAction, axioms: Axioms) -> GroundAction:
    """The action with the axioms re-evaluated after each of its outcomes."""
    def outcomes(os: tuple[Outcome, ...]) -> tuple[Outcome, ...]:
        return tuple(Outcome(o.probability, o.changes, axioms) for o in os)

    return GroundAction(action.schema, action.args, action.precondition,
                        None if action.outcomes is None else outcomes(action.outcomes),
                        tuple(EffectPart(p.guard, outcomes(p.outcomes), p.lifted)
                              for p in action.parts))


def _check_size(g: _Grounder, domain: Domain, problem: Problem, max_actions: int) -> None:
    """Refuse, before building any, a problem whose actions have more than ``max_actions``
    bindings in all, naming the action schema with the most."""
    if sum(g.upper_bound(a) for a in domain.actions) <= max_actions:
        return
    counts: list[tuple[int, bool, Action]] = []
    total = 0
    for action in domain.actions:
        n, exact = g.count(action, max(max_actions - total, 0))
        counts.append((n, exact, action))
        total += n
        if total > max_actions:
            break
    if total <= max_actions:
        return
    n, exact, action = max(counts, key=lambda c: c[0])
    if not exact:  # name the count where it takes no more than a bounded walk of the join
        total, done = g.count(action, max_actions, steps=max_actions)
        n, exact = (total, True) if done else (n, False)
    line = f" (line {action.span.line} of the domain)" if action.span is not None else ""
    raise GroundingError(
        f"problem '{problem.name}' has more than {max_actions:,} ground actions, counted "
        f"before building any: action '{action.name}'{line} alone has "
        f"{'' if exact else 'more than '}{n - (not exact):,}; raise the bound with "
        "--max-actions N (max_actions= in the library) or solve a smaller problem")


def _row_getter(args: tuple[str, ...], place: dict[str, int]
                ) -> Callable[[tuple[str, ...]], tuple[str, ...]]:
    """The function from a binding row (parameter ``v`` at ``row[place[v]]``) to ``args``
    substituted (constants kept)."""
    if not all(a in place for a in args):
        return lambda row: tuple([row[place[a]] if a in place else a for a in args])
    if len(args) >= 2:
        return itemgetter(*[place[a] for a in args])  # type: ignore[return-value]
    if len(args) == 1:
        i = place[args[0]]
        return lambda row: (row[i],)
    return lambda row: ()


class _Schema:
    """One action schema grounded in one problem: its bindings, as rows of objects in the
    order of its parameters, and each distinct lifted atom of its precondition's literals and
    of its effect (where it has no ``when`` and ``forall``) substituted once per row, as a
    :data:`Key`. Constructing it is the grounder's first pass (the effects' keys are added to
    ``effect_keys``); :meth:`ground` the second."""

    def __init__(self, action: Action, g: _Grounder, effect_keys: set[Key]) -> None:
        self.action = action
        self.names = names = [p.name for p in action.parameters]
        self.rows = g.bindings(action)
        sub_effects = g.sub_effects[id(action)]
        self.flat = unguarded_leaves(sub_effects, action.effect)
        self.atoms: dict[tuple[str, tuple[str, ...]], int] = {}
        """Lifted atom (predicate, terms) -> its place in each row's keys."""
        place = {name: i for i, name in enumerate(names)}
        literals = g.literals(action)
        self.literals: list[tuple[bool, int]] | None = None
        self.equalities: list[tuple[bool, Callable[[tuple[str, ...]], tuple[str, ...]]]] = []
        if literals is not None:
            self.literals = []
            for positive, predicate, terms in literals:
                if predicate is None:
                    self.equalities.append((positive, _row_getter(terms, place)))
                else:
                    self.literals.append((positive, self._place(predicate, terms)))
        # a deterministic effect's one outcome: the places of the atoms it adds and deletes
        self.plan: Plan | None = None
        if self.flat is not None and all(isinstance(e, AtomEffect | RewardEffect)
                                         for e in self.flat):
            adds: list[int] = []
            deletes: list[int] = []
            for leaf in self.flat:
                if isinstance(leaf, AtomEffect):
                    (adds if leaf.positive else deletes).append(
                        self._place(leaf.atom.predicate, leaf.atom.args))
            rewards = [leaf for leaf in self.flat if isinstance(leaf, RewardEffect)]
            self.plan = (1.0, adds, deletes, sum(leaf.amount for leaf in rewards),
                         tuple(g.term_of[id(leaf)] for leaf in rewards))
        effect = [] if self.flat is None else [
            self._place(e.atom.predicate, e.atom.args) for e in sub_effects
            if isinstance(e, AtomEffect)]
        getters: dict[tuple[str, ...], Callable[[tuple[str, ...]], tuple[str, ...]]] = {}
        for _, terms in self.atoms:
            if terms not in getters:
                getters[terms] = _row_getter(terms, place)
        substitute = [(predicate, getters[terms]) for predicate, terms in self.atoms]
        self.keys = [[(predicate, get(row)) for predicate, get in substitute]
                     for row in self.rows]
        if self.flat is None:
            for row in self.rows:
                g.effect_atoms(action.effect, self.binding(row), effect_keys)
        else:
            for keys in self.keys:
                effect_keys.update([keys[i] for i in effect])

    def binding(self, row: tuple[str, ...]) -> dict[str, str]:
        return dict(zip(self.names, row, strict=True))

    def _place(self, predicate: str, terms: tuple[str, ...]) -> int:
        return self.atoms.setdefault((predicate, terms), len(self.atoms))

    def precondition(self, compiler: ConditionCompiler, row: tuple[str, ...], keys: list[Key]
                     ) -> Compiled:
        if self.literals is None:
            return compiler.compile(self.action.precondition, self.binding(row))
        for positive, get in self.equalities:
            left, right = get(row)
            if (left == right) != positive:
                return False
        return compiler.conjunction([(positive, keys[i]) for positive, i in self.literals])

    def ground(self, g: _Grounder, compiler: ConditionCompiler,
               shared: dict[tuple[int, bool | None, int], EffectPart], keep_inapplicable: bool,
               out: list[GroundAction]) -> None:
        """Append the schema's ground actions to ``out``, in the order of its rows."""
        action, flat = self.action, self.flat
        template: LiftedEffect | None = None
        leaves: dict[int, int] = {}
        for row, keys in zip(self.rows, self.keys, strict=True):
            pre = self.precondition(compiler, row, keys)
            if pre is False and not keep_inapplicable:
                continue
            if flat is not None:
                if template is None:
                    where = f"action ({' '.join((action.name, *row))})"  # as any other
                    template = LiftedEffect(g, flat, compiler, where, shared, self.atoms,
                                             self.plan)
                out.append(GroundAction(action.name, row, pre, template.outcomes(keys),
                                        partial(template.parts, keys)))
                continue
            if not leaves:
                leaves = {id(leaf): i for i, leaf in enumerate(effect_parts(action.effect))}
            where = f"action ({' '.join((action.name, *row))})"
            parts = g.parts(action.effect, self.binding(row), where)
            joint_outcomes = joint(parts, where)
            compiled = (None if joint_outcomes is None
                        else compile_outcomes(joint_outcomes, compiler, compiler.bit_of))
            ground_parts = []
            for guards, leaf, part_outcomes in parts:
                guard = compiler.conjoin([compiler.compile(c, b) for c, b in guards])
                if guard is not False:
                    ground_parts.append(EffectPart(guard, compile_outcomes(
                        part_outcomes, compiler, compiler.bit_of), leaves[leaf]))
            out.append(GroundAction(action.name, row, pre, compiled, tuple(ground_parts)))


