"""Effect expansion: a lifted effect becomes its outcome distribution (joint, or per
independent part), before and after its atoms become bits.

:class:`LiftedEffect` expands an effect without ``when`` and ``forall`` once per action schema;
the grounder's ``expand`` (see :mod:`.grounder`) the others per binding.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Protocol

from strips_apprentice.grounding.conditions import ConditionCompiler, Key
from strips_apprentice.grounding.task import MAX_JOINT_OUTCOMES, Change, EffectPart, Outcome
from strips_apprentice.model import (
    AndEffect,
    Atom,
    AtomEffect,
    Condition,
    Effect,
    ProbabilisticEffect,
    RewardEffect,
)
from strips_apprentice.model.effects import effect_parts

ONE = Fraction(1)


def times(p: Fraction, q: Fraction) -> Fraction:
    """``p * q``, without the cost of a Fraction product where one of them is one (the
    deterministic effects, nearly all of them)."""
    return q if p is ONE else p if q is ONE else p * q


def with_guards(change: RawChange, guards: tuple[tuple[Condition, dict[str, str]], ...]
             ) -> RawChange:
    return RawChange((*guards, *change.conditions), change.adds, change.deletes, change.reward,
                     change.terms)


def joint(parts: Sequence[RawPart], where: str) -> list[RawOutcome] | None:
    """The parts' product with the guards moved onto the changes (the joint outcome
    distribution, the same in every state), or None past :data:`MAX_OUTCOMES` outcomes."""
    out: list[RawOutcome] = [(ONE, [])]
    for guards, _, outcomes in parts:
        guarded = [(q, [with_guards(c, guards) for c in b]) for q, b in outcomes] if guards \
            else outcomes
        out = [(times(p, q), a + b) for p, a in out for q, b in guarded]
        if len(out) > MAX_JOINT_OUTCOMES:
            return None
    return out



@dataclass(slots=True, eq=False)
class RawChange:
    """A change before compilation: its guards are (condition, binding) pairs, all to hold."""

    conditions: tuple[tuple[Condition, dict[str, str]], ...]
    adds: set[Atom]
    deletes: set[Atom]
    reward: float
    terms: tuple[int, ...] = ()


RawOutcome = tuple[Fraction, list[RawChange]]
RawPart = tuple[tuple[tuple[Condition, dict[str, str]], ...], int, list[RawOutcome]]
"""(guards, id of the lifted leaf effect, the leaf's outcomes)"""


class Expander(Protocol):
    """What :class:`LiftedEffect` needs of the grounder: its expansion and its reward terms."""

    term_of: dict[int, int]

    def expand(self, effect: Effect, binding: dict[str, str], where: str) -> list[RawOutcome]:
        ...



def unguarded_leaves(sub_effects: list[Effect], effect: Effect) -> list[Effect] | None:
    """The leaves of an effect without ``when`` and ``forall`` (its parts are the same for
    every binding), or None for any other effect."""
    if all(isinstance(e, _FLAT) for e in sub_effects):
        return effect_parts(effect)
    return None


_FLAT = (AndEffect, AtomEffect, RewardEffect, ProbabilisticEffect)  # a tuple: faster than a |


Plan = tuple[float, list[int], list[int], float, tuple[int, ...]]
"""A lifted outcome: probability, the atoms it adds and deletes (as places in a row's keys, see
:class:`_Schema`), its reward and reward terms."""


class LiftedEffect:
    """An effect without ``when`` and ``forall``, expanded once for its action schema: its
    outcomes and its parts' outcomes are the same lifted distributions for every binding, only
    their atoms are looked up per binding (in the row's keys, see :class:`_Schema`). The
    deterministic parts of one atom or one reward equal in value are shared between the ground
    actions of one task."""

    def __init__(self, grounder: Expander, leaves: list[Effect], compiler: ConditionCompiler,
                 where: str, shared: dict[tuple[int, bool | None, int], EffectPart],
                 places: dict[tuple[str, tuple[str, ...]], int], plan: Plan | None) -> None:
        """``plan``: the one outcome of a deterministic effect (else None: expanded here)."""
        self.compiler = compiler
        self.bit_of = compiler.bit_of_key
        self.shared = shared
        self.term_of = grounder.term_of
        self.places = places
        self.lifted_leaves = leaves
        self.expanded: list[list[RawOutcome]] | None = None
        if plan is not None:
            self.joint: list[Plan] | None = [plan]
        else:
            self.expanded = [grounder.expand(leaf, {}, where) for leaf in leaves]
            outcomes = joint([((), i, o) for i, o in enumerate(self.expanded)], where)
            self.joint = None if outcomes is None else [self._plan(o) for o in outcomes]
        self._leaves: list[tuple[int, Effect, list[Plan], int]] | None = None

    @property
    def leaves(self) -> list[tuple[int, Effect, list[Plan], int]]:
        """Per leaf: its number, the leaf, its outcomes' plans and the place of its atom (-1
        for a reward); built on the first :meth:`parts` (the factored learners' need)."""
        if self._leaves is None:
            plans = ([[self._leaf_plan(leaf)] for leaf in self.lifted_leaves]
                     if self.expanded is None else
                     [[self._plan(o) for o in outcomes] for outcomes in self.expanded])
            self._leaves = [
                (i, leaf, leaf_plans, self.places[(leaf.atom.predicate, leaf.atom.args)]
                 if isinstance(leaf, AtomEffect) else -1)
                for i, (leaf, leaf_plans) in enumerate(zip(self.lifted_leaves, plans,
                                                           strict=True))]
        return self._leaves

    def _leaf_plan(self, leaf: Effect) -> Plan:
        if isinstance(leaf, RewardEffect):
            return (1.0, [], [], leaf.amount, (self.term_of[id(leaf)],))
        assert isinstance(leaf, AtomEffect)
        place = self.places[(leaf.atom.predicate, leaf.atom.args)]
        return (1.0, [place], [], 0.0, ()) if leaf.positive else (1.0, [], [place], 0.0, ())

    def _plan(self, outcome: RawOutcome) -> Plan:
        probability, changes = outcome
        places = self.places
        adds = [places[(a.predicate, a.args)] for c in changes for a in c.adds]
        deletes = [places[(a.predicate, a.args)] for c in changes for a in c.deletes]
        return (float(probability), adds, deletes, sum(c.reward for c in changes),
                tuple(t for c in changes for t in c.terms))

    def outcome(self, plan: Plan, keys: list[Key]) -> Outcome:
        bit_of, mask = self.bit_of, self.compiler.mask
        probability, adds, deletes, reward, terms = plan
        add_bits = frozenset([bit_of[keys[i]] for i in adds])
        delete_bits = frozenset([bit_of[keys[i]] for i in deletes])
        return Outcome(probability, (Change(None, mask(add_bits), mask(delete_bits), reward,
                                            add_bits, delete_bits, terms),))

    def outcomes(self, keys: list[Key]) -> tuple[Outcome, ...] | None:
        """The joint outcomes of the row whose keys are ``keys`` (None past
        :data:`MAX_JOINT_OUTCOMES`)."""
        return None if self.joint is None else tuple([self.outcome(p, keys) for p in self.joint])

    def parts(self, keys: list[Key]) -> tuple[EffectPart, ...]:
        out = []
        for lifted, leaf, plans, place in self.leaves:
            key: tuple[int, bool | None, int] | None = None
            if isinstance(leaf, AtomEffect):
                key = (lifted, leaf.positive, self.bit_of[keys[place]])
            elif isinstance(leaf, RewardEffect):
                key = (lifted, None, self.term_of[id(leaf)])
            part = None if key is None else self.shared.get(key)
            if part is None:
                part = EffectPart(True, tuple([self.outcome(p, keys) for p in plans]), lifted)
                if key is not None:
                    self.shared[key] = part
            out.append(part)
        return tuple(out)


def compile_outcomes(outcomes: Sequence[RawOutcome], compiler: ConditionCompiler,
                      bit_of: Mapping[Atom, int]) -> tuple[Outcome, ...]:
    result: list[Outcome] = []
    for probability, changes in outcomes:
        base_add: set[int] = set()
        base_del: set[int] = set()
        base_reward = 0.0
        base_terms: list[int] = []
        conditional: list[Change] = []
        for change in changes:
            add_bits = frozenset([bit_of[a] for a in change.adds])
            del_bits = frozenset([bit_of[a] for a in change.deletes])
            guard = (True if not change.conditions else
                     compiler.conjoin([compiler.compile(c, b) for c, b in change.conditions]))
            if guard is False:
                continue
            if guard is True:
                base_add |= add_bits
                base_del |= del_bits
                base_reward += change.reward
                base_terms.extend(change.terms)
            else:
                conditional.append(Change(guard, compiler.mask(add_bits), compiler.mask(del_bits),
                                          change.reward, add_bits, del_bits, change.terms))
        adds, deletes = frozenset(base_add), frozenset(base_del)
        base = Change(None, compiler.mask(adds), compiler.mask(deletes), base_reward, adds,
                      deletes, tuple(base_terms))
        result.append(Outcome(float(probability), (base, *conditional)))
    return tuple(result)
